# Which objective makes localisation well posed (issue 19): the benchmark's suites (30 instances on both
# built-in maps, query seed 0; the buildings of the datasets issue are to be added here once registered),
# local and global, under three kernels of E (slambench/search/kernels.py): the paper's squared distance,
# the squared distance truncated at 0.3 m, and AMCL's likelihood field (Nav2's defaults, the map's range).
# bnb certifies the optimum of every kernel (the ceiling: how often that optimum is the truth); the three
# strongest methods of the benchmark optimise each kernel (ICP's local stages reweighted by it: IRLS).
# 5 seeds (the benchmark's first five): the ceiling is a property of each instance, and 150 runs a method per
# (map, problem, kernel) measure its success to +-8 points; the squared runs are configs/benchmark.yaml's own
# runs for these methods and seeds (same ids, same numbers).
#   slambench run configs/kernels.yaml        -> results/kernels/
name: kernels
seeds: 5
budget: 3900
population: 30
objective: field
maps:
  - {name: artificial, queries: 30, query_seed: 0}
  - {name: real, queries: 30, query_seed: 0}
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
