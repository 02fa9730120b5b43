# multistart-icp tuned on 10 training instances of tuning.yaml; defaults: 26/40 successes, ERT 2.39e+03 evaluations
# best of 13 completed trials (7 pruned): 30/40 successes, ERT 2.03e+03 evaluations
- name: multistart-icp
  label: multistart-icp-tuned
  params: {tolerance: 2.2351932053330115e-05, max_iterations: 100}
