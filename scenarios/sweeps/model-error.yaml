# yaml-language-server: $schema=../../schemas/sweep.schema.json
# Robustness to parametric uncertainty (beyond the paper): the controller's sway inertia m22
# wrong by -90 % .. +1200 % against the true vehicle, for every current direction, with the
# unknown-current controller of Fig. 7. 10 x 12 = 120 scenarios of 40 s.
sweep:
  name: model-error
  description: "m22 model error x current direction, unknown current (fig7 base)"
  base: ../paper/fig7.yaml
  combine: grid
  vary:
    controller.model_error_pct.m22: {values: [-90, -50, 0, 100, 200, 400, 600, 800, 1000, 1200]}
    current.direction_deg: {range: {start: 0, stop: 330, step: 30}}
  criteria: {eps_m: 0.25, heading_tol_deg: null, min_dwell_s: 0.05}
  report:
    heatmaps: [{x: current.direction_deg, y: controller.model_error_pct.m22,
                metric: eps_after_entry_m, aggregate: max}]
    lines: [{axis: controller.model_error_pct.m22, metric: eps_after_entry_m}]
    worst: 5
