# yaml-language-server: $schema=../../schemas/scenario.schema.json
# The paper's Fig. 9 (Panagou & Kyriakopoulos, Sec. 6), per docs/model.md section 9.
name: fig9
description: "Fig. 9: unknown current, 160 deg with a zero-mean uniform +-45 deg deviation redrawn every 0.5 s"
vehicle:
  # the paper's parameters (Sec. 6, SI units)
  m11: 5.5404
  m22: 9.6572
  m33: 0.0574
  Xu: -2.3015
  Xuu: -8.2845
  Yv: -8.0149
  Yvv: -23.689
  Nr: -0.0048
  Nrr: -0.0089
current:
  speed_mps: 0.1
  direction_deg: 160
  variation:
    kind: uniform_deviation
    half_width_deg: 45
    hold_s: 0.5
    seed: 1
controller:
  knows_current: false
  vmax_mps: 0.1
  r0_m: 0.15
  gains: {k1: 0.2, k2: 4, k3: 2, k4: 4, k5: 4, ku: 5, kr: 5}
initial:
  x: -1.0
  y: -0.5
  psi_deg: 0
simulation:
  duration_s: 40
  dt_s: 0.001
  log_rate_hz: 100
criteria:
  enter_within_s: 20
  eps_m: 0.2
  heading_tol_deg: 5
  min_dwell_s: 0.05
