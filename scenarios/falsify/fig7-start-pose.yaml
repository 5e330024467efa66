# yaml-language-server: $schema=../../schemas/falsify.schema.json
# Fig. 7's unknown-current controller from any start: anywhere 0.5-3 m from the goal at any
# heading, against a constant current at the bound from any direction. Does every start enter
# within 20 s and stay within eps = 0.25 m?
#   dpctl falsify scenarios/falsify/fig7-start-pose.yaml --out falsify-start
falsify:
  name: fig7-start-pose
  description: "Fig. 7: start 0.5-3 m out at any heading, constant current at the bound"
  base: ../paper/fig7.yaml
  criteria: {eps_m: 0.25}
  targets: [enter_within_s, eps_m]
  adversary:
    initial:
      annulus: {r_min_m: 0.5, r_max_m: 3.0}
      psi_deg: [-180, 180]
    parameters:
      current.direction_deg: [0, 360]
  search:
    method: cmaes
    budget: 1500
    seed: 1
