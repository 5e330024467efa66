# yaml-language-server: $schema=../../schemas/falsify.schema.json
# The known-current controller (the paper's Fig. 6 set-up) against a slowly varying current it is
# told about: up to 0.15 m/s, direction free in 20 pieces of 2 s turning at most 10 deg/s,
# interpolated linearly, with the start pose anywhere 0.5-2 m from the goal at any heading.
# The paper's guarantee is for a constant known current; this asks how far it carries.
#   dpctl falsify scenarios/falsify/fig6-known-current.yaml --out falsify-fig6
falsify:
  name: fig6-known-current
  description: "Fig. 6: known, slowly turning current up to 0.15 m/s; start anywhere 0.5-2 m out"
  base: ../paper/fig6.yaml
  targets: [enter_within_s, eps_m]
  adversary:
    current:
      piece_s: 2.0
      speed_mps: [0.05, 0.15]
      direction_deg: [0, 360]
      max_turn_rate_degps: 10
      max_speed_rate_mps2: 0.01
      interpolation: linear
    initial:
      annulus: {r_min_m: 0.5, r_max_m: 2.0}
      psi_deg: [-180, 180]
  search:
    method: cmaes
    budget: 500
    seed: 1
