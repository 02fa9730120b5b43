# The paper's experiment on the authors' original maps and scans, with the authors' search boxes
# (../shared/paper-data/README.md). `make reproduce-original` runs it when that folder exists.
# Paths are relative to this file.
name: paper-original
seeds: 10
generations: 130
population: 30
objective: field
maps:
  - name: paper-artificial
    map: ../../shared/paper-data/roboMap.txt
    scan: ../../shared/paper-data/singleScan3.txt
    box: {x: [-12, 80], y: [-70, 34], alpha: [-3.14, 3.14]}
    local_box: {x: [17.77, 18.37], y: [-1.15, -0.55], alpha: [1.58, 2.63]}
    prior: truth  # the authors' box is built around the truth: no method that takes an estimate runs here
  - name: paper-real
    map: ../../shared/paper-data/robo_kis_map.txt
    scan: ../../shared/paper-data/kis_single_scan0.txt
    box: {x: [-12, 12], y: [-17, 11], alpha: [-3.14, 3.14]}
    local_box: {x: [2.59, 3.19], y: [-0.93, -0.33], alpha: [0.23, 1.28]}
    prior: truth
problems: [local, global]
algorithms: [icp, sga, pso, qiga, gaqpr]
