# The benchmark (issue 10): suites of 30 instances on both built-in maps (the rule of
# slambench/maps/suites.py), local and global, the paper's five methods and the reference solvers, 15
# seeds, 3900 evaluations per run. `bnb` is deterministic: it runs once per instance and problem.
# `make benchmark` runs it, plots and reports: results/benchmark/.
name: benchmark
seeds: 15
budget: 3900
population: 30
objective: field
maps:
  - {name: artificial, queries: 30, query_seed: 0}
  - {name: real, queries: 30, query_seed: 0}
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
success: {translation_m: 0.2, rotation_deg: 2.0}
