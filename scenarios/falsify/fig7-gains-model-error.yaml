# yaml-language-server: $schema=../../schemas/falsify.schema.json
# Fig. 7's unknown-current controller with its gains and its model off: k1, k4 and the surge and
# yaw gains within +-50 % of the paper's, the controller's m11, m22, m33 and drag within +-30 %
# of the plant's, against a constant current at the bound (any direction). Which combination
# breaks eps = 0.25 m or the entry within 20 s first?
#   dpctl falsify scenarios/falsify/fig7-gains-model-error.yaml --out falsify-gains
falsify:
  name: fig7-gains-model-error
  description: "Fig. 7: gains within +-50 %, controller model within +-30 %, current at the bound"
  base: ../paper/fig7.yaml
  criteria: {eps_m: 0.25}
  targets: [enter_within_s, eps_m]
  adversary:
    parameters:
      current.direction_deg: [0, 360]
      controller.gains.k1: [0.1, 0.3]
      controller.gains.k4: [2.0, 6.0]
      controller.gains.ku: [2.5, 7.5]
      controller.gains.kr: [2.5, 7.5]
      controller.model_error_pct.m11: [-30, 30]
      controller.model_error_pct.m22: [-30, 30]
      controller.model_error_pct.m33: [-30, 30]
      controller.model_error_pct.Xu: [-30, 30]
      controller.model_error_pct.Nr: [-30, 30]
  search:
    method: cmaes
    budget: 500
    seed: 1
