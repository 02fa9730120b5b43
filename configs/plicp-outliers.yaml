# plicp with and without Censi's outlier rules (`outliers: censi`: pairs within 2 m, doubles removed, trimmed at
# the 95th order statistic or twice the 70th, a descent ended when fewer than 20% of the points are left), on the
# benchmark's instances and rule (configs/benchmark.yaml: 30 instances of each map, local and global, 3900
# evaluations, plicp's 5 seeds): 1200 runs.
#   slambench run configs/plicp-outliers.yaml && slambench report results/plicp-outliers --side-by-side plicp-censi,plicp
name: plicp-outliers
seeds: 5
budget: 3900
population: 30
objective: field
maps:
  - {name: artificial, queries: 30, query_seed: 0}
  - {name: real, queries: 30, query_seed: 0}
problems: [local, global]
algorithms:
  - plicp
  - {name: plicp, label: plicp-censi, params: {outliers: censi}}
success: {translation_m: 0.2, rotation_deg: 2.0}
