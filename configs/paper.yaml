# The paper's experiment (Nowotniak and Kucharski): ICP against four metaheuristics, on an artificial and a
# real map, for local and global localization; 10 runs per cell, 130 generations of 30 individuals.
#   slambench run configs/paper.yaml        -> results/paper/
name: paper
seeds: 10
generations: 130
population: 30
objective: field
# The authors' local boxes are centred on the truth (prior: truth): the paper's five sample the box uniformly, so
# this reproduces them; a method that takes an initial estimate is refused here (docs/instances.md#priors).
maps:
  - {name: artificial, prior: truth}
  - {name: real, prior: truth}
problems: [local, global]
algorithms: [icp, sga, pso, qiga, gaqpr]
success: {translation_m: 0.2, rotation_deg: 2.0}
