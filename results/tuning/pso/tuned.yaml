# pso tuned on 10 training instances of tuning.yaml; defaults: 20/40 successes, ERT 4.4e+03 evaluations
# best of 15 completed trials (5 pruned): 27/40 successes, ERT 2.4e+03 evaluations
- name: pso
  label: pso-tuned
  params: {c1: 1.3067047860137238, c2: 1.2000297627890948}
