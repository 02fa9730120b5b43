# The ceiling of each kernel on the buildings (issue 19, with the datasets of issue 16): the instances of
# configs/buildings.yaml (nine standard logs and Killian, checked truth), local and global, under the paper's
# squared distance, the squared distance truncated at 0.3 m and AMCL's likelihood field. Only bnb runs: the
# ceiling (the share of instances whose certified optimum of the kernel lies at the truth) needs the certified
# optimum of every (instance, problem, kernel), which every run row carries; the optimizers on the buildings
# are configs/buildings.yaml (squared) and, on the benchmark's suites, configs/kernels.yaml.
#   slambench run configs/kernels-buildings.yaml        -> results/kernels-buildings/
name: kernels-buildings
seeds: 1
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
kernels:
  - squared
  - {name: truncated, c: 0.3}
  - likelihood
algorithms:
  - bnb
success: {translation_m: 0.2, rotation_deg: 2.0}
