# The robot in motion: sequential localisation on windows of the logs' scan streams with their raw odometry.
# Three windows of 20 m of travel from each of the nine standard corrected logs and Killian Court (the rule of
# slambench.maps.sequences: disjoint windows, each mapped from the log's other passes), both problems:
# `tracking` (the start known within the local box) and `kidnapped` (the start anywhere on the window's map).
# The sequential methods: MCL on the stream (mcl-seq, at Nav2's noise and at a tenth of it), Nav2's AMCL through its bindings (amcl-seq, extra `field`),
# and three relocalise-track composites of single-scan methods, each with its budgets per scan. The random ones
# run three seeds, the deterministic composites one.
#   SLAMBENCH_DATA=DIR (or `slambench data fetch all` once); make sequences   -> results/sequences/
name: sequences
seeds: 3
objective: field
maps:
  - {name: real, sequences: 3, truth: checked}
  - {name: acapulco, sequences: 3}
  - {name: aces, sequences: 3}
  - {name: csail, sequences: 3}
  - {name: fhw, sequences: 3}
  - {name: freiburg-079, sequences: 3}
  - {name: freiburg-101, sequences: 3}
  - {name: freiburg-campus, sequences: 3}
  - {name: infinite-corridor, sequences: 3}
  - {name: intel, sequences: 3}
problems: [tracking, kidnapped]
algorithms:
  - mcl-seq
  # Nav2's motion noise (alphas 0.2) is for odometry read at the laser's rate; the corrected logs keep one scan every
  # 0.5 to 1 m, so that each prediction spreads the particles by 0.2 to 0.45 m: the same filter with alphas 0.02.
  - {name: mcl-seq, label: mcl-seq-a02, params: {alpha1: 0.02, alpha2: 0.02, alpha3: 0.02, alpha4: 0.02}}
  - amcl-seq
  # The certified global optimum of the first scan (bnb, at most 3 s of CPU per search), then point-to-line ICP.
  - {name: relocalise-track, label: bnb-plicp, seeds: [0],
     params: {global: bnb, local: plicp, global_budget: null, global_time_s: 3.0, local_budget: 300}}
  # Cartographer's correlative matcher for both: its full search globally, its local window from the prediction.
  - {name: relocalise-track, label: csm-csm, seeds: [0],
     params: {global: csm, local: csm, global_budget: null, global_time_s: 3.0, local_budget: null, local_time_s: 0.3}}
  # The paper's currency: PSO with 3900 evaluations globally, then ICP with 300 per scan.
  - {name: relocalise-track, label: pso-icp, params: {global: pso, local: icp, global_budget: 3900, local_budget: 300}}
