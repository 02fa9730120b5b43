# The buildings benchmark: the nine standard corrected logs of the field (slambench data list;
# Kuemmerle et al. 2009) and Killian Court, 15 instances each or as many as the instance rule gives, every
# instance's log pose checked against the data (truth: checked; refused instances are skipped by the rule
# and counted in the report), local and global, the methods of configs/benchmark.yaml with the same seed
# rules: population methods on 10 seeds, bnb and csm once (deterministic), plicp and open3d-ransac on 5
# (a run costs 10 to 40 times a population method's), 3900 evaluations per run. The field's own code (extra
# `field`): karto once and on the local problem only (its global search costs minutes a run under 3900 matches),
# amcl on 3 seeds, gicp and vgicp on 5, as in configs/benchmark.yaml.
#   SLAMBENCH_DATA=DIR (or `slambench data fetch all` once); make buildings   -> results/buildings/
name: buildings
seeds: 10
budget: 3900
population: 30
objective: field
maps:
  - {name: real, queries: 15, query_seed: 0, truth: checked}
  - {name: acapulco, queries: 15, query_seed: 0}
  - {name: aces, queries: 15, query_seed: 0}
  - {name: csail, queries: 15, query_seed: 0}
  - {name: fhw, queries: 15, query_seed: 0}
  - {name: freiburg-079, queries: 6, query_seed: 0}
  - {name: freiburg-101, queries: 12, query_seed: 0}
  - {name: freiburg-campus, queries: 15, query_seed: 0}
  - {name: infinite-corridor, queries: 15, query_seed: 0}
  - {name: intel, queries: 13, query_seed: 0}
problems: [local, global]
algorithms:
  - icp
  - sga
  - pso
  - qiga
  - gaqpr
  - {name: bnb, seeds: [0]}
  - hybrid
  - multistart-icp
  - cmaes
  - de
  - random
  - {name: csm, seeds: [0]}
  - mcl
  - {name: plicp, seeds: [0, 1, 2, 3, 4]}
  - {name: open3d-ransac, seeds: [0, 1, 2, 3, 4]}
  - {name: karto, seeds: [0], problems: [local]}
  - {name: amcl, seeds: [0, 1, 2]}
  - {name: gicp, seeds: [0, 1, 2, 3, 4]}
  - {name: vgicp, seeds: [0, 1, 2, 3, 4]}
success: {translation_m: 0.2, rotation_deg: 2.0}
