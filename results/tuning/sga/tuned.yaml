# sga tuned on 10 training instances of tuning.yaml; defaults: 15/40 successes, ERT 5.55e+03 evaluations
# best of 17 completed trials (3 pruned): 19/40 successes, ERT 4.56e+03 evaluations
- name: sga
  label: sga-tuned
  params: {pc: 0.9714055250392106, pm: 0.0018913892448711505}
