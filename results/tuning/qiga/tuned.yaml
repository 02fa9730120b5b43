# qiga tuned on 10 training instances of tuning.yaml; defaults: 20/40 successes, ERT 4.06e+03 evaluations
# best of 17 completed trials (3 pruned): 28/40 successes, ERT 2.5e+03 evaluations
- name: qiga
  label: qiga-tuned
  params: {table: qea2002}
