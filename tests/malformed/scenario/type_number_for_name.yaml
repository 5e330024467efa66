# defect: a number as the name
name: 2024
current:
  speed_mps: 0.1
  direction_deg: 30
controller:
  knows_current: true
  r0_m: 0.15
  gains: {k1: 0.2, k2: 4, k3: 2, k4: 4, k5: 4, ku: 5, kr: 5}
initial:
  x: -1.0
  y: -0.5
  psi_deg: 0
simulation:
  duration_s: 20
  dt_s: 0.001
criteria:
  enter_within_s: 10
  eps_m: 0.3
