# mcl tuned on 10 training instances of tuning.yaml; defaults: 17/40 successes, ERT 4.83e+03 evaluations
# best of 19 completed trials (1 pruned): 20/40 successes, ERT 3.52e+03 evaluations
- name: mcl
  label: mcl-tuned
  params: {z_hit: 0.4722349261227083, z_rand: 0.8059018771326272, sigma_hit: 0.12028622576846555,
    likelihood_max_dist: 1.2776743479533847, max_beams: 71, roughening: 0.13236053000049036,
    init: box, estimate: cluster, resample: low-variance}
