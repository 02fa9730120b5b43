# gaqpr tuned on 10 training instances of tuning.yaml; defaults: 20/40 successes, ERT 4.28e+03 evaluations
# best of 18 completed trials (2 pruned): 25/40 successes, ERT 2.52e+03 evaluations
- name: gaqpr
  label: gaqpr-tuned
  params: {table: qea2002, pc: 0.15277582155444014}
