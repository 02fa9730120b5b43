# The benchmark in the field's currency (issue 24): the instances of configs/benchmark.yaml (30 of each built-in
# map, local and global) and every method of it, under one stopping rule for all: 1 s of search CPU per run
# (`time_budget_s` alone: no evaluation budget, no generations). 1 s is a robot's latency for a global
# relocalisation and ten times a local one's; each method stops within one of its steps of it (karto: one match)
# or earlier by its own rule (icp converging, csm's and bnb's searches complete). Stochastic methods on 2 seeds,
# deterministic ones (bnb, csm, karto) once: 35 runs per instance and problem, 4200 in all, about 35 min on 2 cores.
#   make benchmark-time   -> results/benchmark-time/
name: benchmark-time
seeds: 2
time_budget_s: 1.0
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
  - {name: csm, seeds: [0]}
  - mcl
  - plicp
  - open3d-ransac
  - {name: karto, seeds: [0]}
  - amcl
  - gicp
  - vgicp
success: {translation_m: 0.2, rotation_deg: 2.0}
