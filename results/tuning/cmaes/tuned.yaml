# cmaes tuned on 10 training instances of tuning.yaml; defaults: 24/40 successes, ERT 2.82e+03 evaluations
# best of 12 completed trials (8 pruned): 26/40 successes, ERT 2.24e+03 evaluations
- name: cmaes
  label: cmaes-tuned
  params: {sigma0: 0.0344030920597172, popsize_factor: 3.1371655794787445}
