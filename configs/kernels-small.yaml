# The small grid of configs/kernels.yaml (issue 19): its structure (both suites, local and global, under the
# squared, truncated c = 0.3 m and likelihood kernels; bnb and the three strongest methods) on 10 instances per
# suite (query seed 0: all 10 are among the benchmark's 30) and 3 seeds: 1,200 runs instead of 16,560, for a
# first reading of which kernel makes global localisation best posed. configs/kernels.yaml is the full grid.
#   slambench run configs/kernels-small.yaml        -> results/kernels-small/
name: kernels-small
seeds: 3
budget: 3900
population: 30
objective: field
maps:
  - {name: artificial, queries: 10, query_seed: 0}
  - {name: real, queries: 10, query_seed: 0}
problems: [local, global]
kernels:
  - squared
  - {name: truncated, c: 0.3}
  - likelihood
algorithms:
  - {name: bnb, seeds: [0]}
  - hybrid
  - multistart-icp
  - de
success: {translation_m: 0.2, rotation_deg: 2.0}
