# The buildings benchmark in the field's currency: the instances of configs/buildings.yaml (the nine standard
# corrected logs and Killian Court, checked truth, local and global) and every method of configs/benchmark-time.yaml
# under one stopping rule for all: 1 s of search CPU per run (`time_budget_s` alone), as on the benchmark's maps, so
# that the two grids' verdicts compare. One seed per method: 19 runs per instance and problem, 5,168 in all, which
# is what 2 cores run within the hour at about 0.75 s a run (a second seed would take two hours); the 136
# instances of each problem are the replicates.
#   SLAMBENCH_DATA=DIR (or `slambench data fetch all` once); make buildings-time   -> results/buildings-time/
name: buildings-time
seeds: 1
time_budget_s: 1.0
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
  - bnb
  - hybrid
  - multistart-icp
  - cmaes
  - de
  - random
  - csm
  - mcl
  - plicp
  - open3d-ransac
  - karto
  - amcl
  - gicp
  - vgicp
success: {translation_m: 0.2, rotation_deg: 2.0}
