# The answer key and the modern peers (issue 9): the paper's five methods next to the reference solvers on
# equal budgets (3900 evaluations per run, the paper's 130 generations of 30), on the embedded maps, both
# problems, 10 seeds. `bnb` is deterministic (the certified global minimum of the exact E): one seed.
# configs/references-original.yaml is the same grid on the authors' original maps and scans.
#   slambench run configs/references.yaml        -> results/references/
name: references
seeds: 10
budget: 3900
population: 30
objective: field
maps: [artificial, real]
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
