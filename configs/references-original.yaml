# configs/references.yaml on the authors' original maps and scans, with their global boxes; the local boxes are
# centred on starts drawn by rule, not the authors' (centred on the truth): docs/instances.md#priors
# (../shared/paper-data/README.md; `make references-original` runs it when that folder exists).
# Paths are relative to this file.
name: references-original
seeds: 10
budget: 3900
population: 30
objective: field
maps:
  - name: paper-artificial
    map: ../../shared/paper-data/roboMap.txt
    scan: ../../shared/paper-data/singleScan3.txt
    box: {x: [-12, 80], y: [-70, 34], alpha: [-3.14, 3.14]}
  - name: paper-real
    map: ../../shared/paper-data/robo_kis_map.txt
    scan: ../../shared/paper-data/kis_single_scan0.txt
    box: {x: [-12, 12], y: [-17, 11], alpha: [-3.14, 3.14]}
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
