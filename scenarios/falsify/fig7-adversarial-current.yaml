# yaml-language-server: $schema=../../schemas/falsify.schema.json
# Issue 14's adversary on the paper's Fig. 7 (unknown current, bound vmax = 0.1 m/s): the current
# at the bound, its direction free in 40 pieces of 1 s, each piece turning at most 45 deg from
# the last (held for its 1 s, so at most 45 deg/s). Admissible currents only: the speed never
# exceeds the controller's vmax. The criterion to break: eps = 0.25 m.
#   dpctl falsify scenarios/falsify/fig7-adversarial-current.yaml --out falsify-fig7
# Exit 0: no counterexample within the budget; 1: one was found (see OUT/summary.md).
falsify:
  name: fig7-adversarial-current
  description: "Fig. 7: current at the bound, direction turning at most 45 deg/s in 1 s pieces"
  base: ../paper/fig7.yaml
  criteria: {eps_m: 0.25}
  targets: [eps_m]
  adversary:
    current:
      pieces: 40
      speed_mps: [0.1, 0.1]
      direction_deg: [0, 360]
      max_turn_rate_degps: 45
      interpolation: hold
  search:
    method: cmaes
    budget: 1000
    seed: 1
