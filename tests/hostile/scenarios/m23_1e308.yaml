name: m23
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
vehicle:
  m23: 1.0e308
simulation:
  duration_s: 2
  dt_s: 0.001
  log_rate_hz: 100
criteria:
  min_dwell_s: 0.0
