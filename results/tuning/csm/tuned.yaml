# csm tuned on 10 training instances of tuning.yaml; defaults: 5/20 successes, ERT 1.38e+04 evaluations
# best of 18 completed trials (2 pruned): 12/20 successes, ERT 3.29e+03 evaluations
- name: csm
  label: csm-tuned
  params: {resolution_m: 0.1470357195767612, levels: 6, sigma_m: 0.2927824066876448,
    angular_step_deg: 3.387590783480437, refine_evaluations: 96}
  seeds: [0]
