# The benchmark (issue 10): suites of 30 instances on both built-in maps (the rule of
# slambench/maps/suites.py), local and global, the paper's five methods and the reference solvers, 15
# seeds, 3900 evaluations per run. `bnb` is deterministic: it runs once per instance and problem.
# The field's own localisers (issue 17): csm (deterministic: once per instance and problem), mcl on 15 seeds,
# plicp and open3d-ransac on 5 seeds (their runs cost 10 to 40 times a population method's CPU: 1.1 s and
# 0.37 s a run against pso's 0.03 s, measured on 24 runs of these suites).
# The field's own code (issue 25, extra `field`): karto (OpenKarto's matcher; deterministic, once, on the local
# problem only: its global search tiles the box with 0.6 m windows, one whole Karto match each, and costs 7 min
# a run under 3900 matches), amcl (Nav2's AMCL; 0.9 s a local run, 1 to 4 s a global one: 3 seeds), gicp and
# vgicp (small_gicp; 5 seeds).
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
  - {name: csm, seeds: [0]}
  - mcl
  - {name: plicp, seeds: [0, 1, 2, 3, 4]}
  - {name: open3d-ransac, seeds: [0, 1, 2, 3, 4]}
  - {name: karto, seeds: [0], problems: [local]}
  - {name: amcl, seeds: [0, 1, 2]}
  - {name: gicp, seeds: [0, 1, 2, 3, 4]}
  - {name: vgicp, seeds: [0, 1, 2, 3, 4]}
success: {translation_m: 0.2, rotation_deg: 2.0}
