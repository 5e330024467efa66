# yaml-language-server: $schema=../../schemas/sweep.schema.json
# Sampled control (beyond the paper): the controller runs at 2 .. 100 Hz with zero-order hold
# instead of in continuous time, against current speeds up to and beyond the controller's bound
# vmax = 0.1 m/s (unknown current, Fig. 7 base). 8 x 6 = 48 scenarios of 40 s.
sweep:
  name: sampled-control
  description: "controller rate x current speed, unknown current (fig7 base)"
  base: ../paper/fig7.yaml
  combine: grid
  vary:
    controller.sample_rate_hz: {values: [2, 3, 5, 7, 10, 20, 50, 100]}
    current.speed_mps: {values: [0.02, 0.04, 0.06, 0.08, 0.1, 0.12]}
  criteria: {eps_m: 0.25, heading_tol_deg: null, min_dwell_s: 0.05}
  report:
    heatmaps: [{x: controller.sample_rate_hz, y: current.speed_mps,
                metric: eps_after_entry_m, aggregate: max}]
    lines: [{axis: controller.sample_rate_hz, metric: t_entry_s}]
    worst: 5
