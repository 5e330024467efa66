name: lr
description: "fig4, short"
current:
  speed_mps: 0.1
  direction_deg: -30
controller:
  knows_current: true
  r0_m: 0.15
initial:
  x: -1.0
  y: -0.5
  psi_deg: 0
simulation:
  duration_s: 2
  dt_s: 0.001
  log_rate_hz: 5.0e-324
criteria:
  min_dwell_s: 0.0
