# yaml-language-server: $schema=../../schemas/falsify.schema.json
# A problem whose counterexamples are rare: Fig. 7's adversary (current at the bound, direction
# free in 40 pieces of 1 s) turning at most 30 deg/s, against eps = 0.3 m. Uniform sampling
# meets a counterexample about once in several thousand draws (benchmarks/bench_falsify.py).
#   dpctl falsify scenarios/falsify/fig7-rare-excursion.yaml --out falsify-rare
falsify:
  name: fig7-rare-excursion
  description: "Fig. 7: current at the bound turning at most 30 deg/s, eps = 0.3 m"
  base: ../paper/fig7.yaml
  criteria: {eps_m: 0.3}
  targets: [eps_m]
  adversary:
    current:
      pieces: 40
      speed_mps: [0.1, 0.1]
      direction_deg: [0, 360]
      max_turn_rate_degps: 30
      interpolation: hold
  search:
    method: cmaes
    budget: 1500
    seed: 1
