# The influence of parameters: the paper's five methods and the strongest references tuned with the same effort
# (320 training runs per method and sampler seed, three TPE seeds, trials pruned by groups of instances; the
# defaults the first trial) on ten Killian instances that are not the benchmark's (the 10 the suite rule draws
# after the benchmark's 30: query_skip), then judged, each seed's tuned entry against the defaults by instance, on
# the benchmark's 30 Killian instances and on 3 instances of each of the nine other buildings, which the training
# never saw.
# The benchmark's rule: 3900 evaluations a run, success within 0.2 m and 2 degrees. Each method's parameter space is
# the one its class declares (slambench.algorithms.space; `slambench tune --help`).
#   SLAMBENCH_DATA=DIR (or `slambench data fetch all` once); make tuning   -> results/tuning/
name: tuning
seeds: 3
budget: 3900
population: 30
objective: field
maps:
  - {name: real, queries: 30, query_seed: 0}
problems: [local, global]
algorithms:
  - icp
  - sga
  - pso
  - qiga
  - gaqpr
  - de
  - cmaes
  - multistart-icp
  - mcl
  - {name: csm, seeds: [0]}
success: {translation_m: 0.2, rotation_deg: 2.0}
tuning:
  trials: 60
  training_runs: 320
  steps: 5
  startup_trials: 5
  sweep_points: 4
  sampler_seeds: [0, 1, 2]
  train:
    maps: [{name: real, queries: 10, query_seed: 0, query_skip: 30}]
    seeds: [0, 1]
  test:
    maps:
      - {name: real, queries: 30, query_seed: 0}
      - {name: acapulco, queries: 3, query_seed: 0}
      - {name: aces, queries: 3, query_seed: 0}
      - {name: csail, queries: 3, query_seed: 0}
      - {name: fhw, queries: 3, query_seed: 0}
      - {name: freiburg-079, queries: 3, query_seed: 0}
      - {name: freiburg-101, queries: 3, query_seed: 0}
      - {name: freiburg-campus, queries: 3, query_seed: 0}
      - {name: infinite-corridor, queries: 3, query_seed: 0}
      - {name: intel, queries: 3, query_seed: 0}
