# yaml-language-server: $schema=../../schemas/tune.schema.json
# Fig. 7's unknown-current controller (vmax = 0.1 m/s) tuned against the Fig. 7 adversary of
# scenarios/falsify/fig7-adversarial-current.yaml: the current at the bound, its direction free
# in 40 pieces of 1 s, turning at most 45 deg/s. With the paper's gains the falsifier breaks
# eps = 0.25 m within a few dozen simulations. Which gains hold it, and still pass every
# scenario of the paper (scenarios/paper/, each on its own criteria)?
#   dpctl tune scenarios/tune/fig7-turn45-thrust.yaml --out tune-fig7-thrust
# Exit 0: the tuned gains survived the final search; 1: no gains were found that do.
# This variant also limits the thrust (peak |tau_u| <= 20 N, |tau_r| <= 5 N m), which the
# unlimited tuning of fig7-turn45.yaml exceeds (51 N). The margin left is thin: against the
# current falsifier this tuning does not survive its six rounds (exit 1; every round's gains are
# broken by the round's searches). See the README.
tune:
  name: fig7-turn45-thrust
  description: "Fig. 7 gains within thrust limits against a current turning at up to 45 deg/s"
  base: ../paper/fig7.yaml
  criteria: {eps_m: 0.25, max_tau_u: 20, max_tau_r: 5}
  targets: [eps_m, max_tau_u, max_tau_r]
  parameters:
    controller.gains.k1: [0.1, 1.0]
    controller.gains.k2: [1.0, 10.0]
    controller.gains.k3: [1.2, 4.0]
    controller.gains.k4: [1.0, 10.0]
    controller.gains.ku: [2.0, 10.0]
    controller.gains.kr: [2.0, 10.0]
  against:
    adversary:
      current:
        pieces: 40
        speed_mps: [0.1, 0.1]
        direction_deg: [0, 360]
        max_turn_rate_degps: 45
        interpolation: hold
    scenarios: [../paper]
  samples: 8
  rounds: 6
  search: {method: cmaes, budget: 200, seed: 1}
  falsifier: {method: cmaes, budget: 1500, seeds: 5, seed: 1}
