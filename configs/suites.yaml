# The paper's five methods on suites of instances instead of one scan per map (issue 8): 30 query
# scans of the Killian log picked by the rule of slambench/maps/suites.py (each on a regional map built
# from the other passes only) and 30 simulated queries at seeded free-space poses of the artificial
# scene; both problems, 10 seeds, the paper's 130 generations of 30.
#   slambench run configs/suites.yaml        -> results/suites/
name: suites
seeds: 10
generations: 130
population: 30
objective: field
maps:
  - {name: artificial, queries: 30, query_seed: 0}
  - {name: real, queries: 30, query_seed: 0}
problems: [local, global]
algorithms: [icp, sga, pso, qiga, gaqpr]
success: {translation_m: 0.2, rotation_deg: 2.0}
