# icp tuned on 10 training instances of tuning.yaml; defaults: 13/40 successes, ERT 502 evaluations
# best of 17 completed trials (3 pruned): 17/40 successes, ERT 127 evaluations
- name: icp
  label: icp-tuned
  params: {variant: standard, tolerance: 1.6307822287754714e-05}
