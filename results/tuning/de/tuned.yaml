# de tuned on 10 training instances of tuning.yaml; defaults: 30/40 successes, ERT 1.61e+03 evaluations
# best of 16 completed trials (4 pruned): 36/40 successes, ERT 1.46e+03 evaluations
- name: de
  label: de-tuned
  params: {strategy: rand1exp, mutation_min: 0.44621773822125965, mutation_max: 1.1300167251319964,
    recombination: 0.6535509429024031}
