# yaml-language-server: $schema=../../../schemas/scenario.schema.json
# A counterexample to eps = 0.25 m for Fig. 7's unknown-current controller with the current at
# its bound vmax = 0.1 m/s turning at most 30 deg/s (40 pieces of 1 s, each turning <= 30 deg):
# found by `dpctl falsify` with random search, seed 2, after 876 simulations (the adversary of
# scenarios/falsify/fig7-adversarial-current.yaml with max_turn_rate_degps: 30). eps after entry
# 0.3585 m. Replay: dpctl run scenarios/falsify/counterexamples/fig7-turn30-counterexample.yaml
name: fig7-turn30-counterexample
description: 'counterexample of falsification fig7-turn30: evaluation 875 of random
  (seed 2), margin -0.434166'
vehicle:
  m11: 5.5404
  m22: 9.6572
  m33: 0.0574
  m23: 0.0
  Xu: -2.3015
  Xuu: -8.2845
  Yv: -8.0149
  Yvv: -23.689
  Yr: 0.0
  Nr: -0.0048
  Nrr: -0.0089
  Nv: 0.0
current:
  speed_mps: 0.1
  direction_deg: 341.50158126843564
  variation:
    kind: schedule
    half_width_deg: 45.0
    hold_s: 0.5
    seed: 1
    gauss_markov: null
    schedule:
      interpolation: hold
      rows:
      - - 0.0
        - 0.1
        - 341.50158126843564
      - - 1.0
        - 0.1
        - 364.052685342641
      - - 2.0
        - 0.1
        - 384.2633198306547
      - - 3.0
        - 0.1
        - 398.499290363012
      - - 4.0
        - 0.1
        - 390.83349379342985
      - - 5.0
        - 0.1
        - 362.26668410051326
      - - 6.0
        - 0.1
        - 332.80264489756655
      - - 7.0
        - 0.1
        - 307.13040577470525
      - - 8.0
        - 0.1
        - 287.4960349427338
      - - 9.0
        - 0.1
        - 298.24038118373585
      - - 10.0
        - 0.1
        - 306.81876489628706
      - - 11.0
        - 0.1
        - 322.99462146615264
      - - 12.0
        - 0.1
        - 302.82692640875996
      - - 13.0
        - 0.1
        - 325.8703892934278
      - - 14.0
        - 0.1
        - 307.53481648944125
      - - 15.0
        - 0.1
        - 320.1779847561739
      - - 16.0
        - 0.1
        - 309.5145364028399
      - - 17.0
        - 0.1
        - 291.3436530433319
      - - 18.0
        - 0.1
        - 312.4525164783565
      - - 19.0
        - 0.1
        - 334.81817588060443
      - - 20.0
        - 0.1
        - 356.3320916699028
      - - 21.0
        - 0.1
        - 356.16815658910264
      - - 22.0
        - 0.1
        - 370.7617105256371
      - - 23.0
        - 0.1
        - 398.94121961758725
      - - 24.0
        - 0.1
        - 422.27201378078183
      - - 25.0
        - 0.1
        - 396.0667568901406
      - - 26.0
        - 0.1
        - 378.2184398452429
      - - 27.0
        - 0.1
        - 351.95110648976424
      - - 28.0
        - 0.1
        - 347.6194089109504
      - - 29.0
        - 0.1
        - 364.81225109133584
      - - 30.0
        - 0.1
        - 388.1365686541567
      - - 31.0
        - 0.1
        - 389.156837937128
      - - 32.0
        - 0.1
        - 370.61662136198805
      - - 33.0
        - 0.1
        - 388.8107736229191
      - - 34.0
        - 0.1
        - 405.36650538857225
      - - 35.0
        - 0.1
        - 413.5992860932425
      - - 36.0
        - 0.1
        - 412.193084391573
      - - 37.0
        - 0.1
        - 400.6952779824707
      - - 38.0
        - 0.1
        - 418.48425176196315
      - - 39.0
        - 0.1
        - 403.1077014135096
      file: null
controller:
  knows_current: false
  vmax_mps: 0.1
  r0_m: 0.15
  gains:
    k1: 0.2
    k2: 4.0
    k3: 2.0
    k4: 4.0
    k5: 4.0
    ku: 5.0
    kr: 5.0
  velocity_feedback: relative
  sigma2_in_A: gamma1
  gamma3_unknown_heading_gain: k4
  model: null
  allow_gain_violations: false
  sample_rate_hz: null
  model_error_pct: null
initial:
  x: -1.0
  y: -0.5
  psi_deg: 0.0
  relative_velocity: null
simulation:
  duration_s: 40.0
  dt_s: 0.001
  log_rate_hz: 100.0
  max_events_per_s: 200
  sanity_radius_m: 100.0
  event_tolerance_s: 1.0e-11
  max_steps: 500000000
  max_log_mb: 500.0
  max_current_samples: 5000000
  max_noise_samples: 5000000
criteria:
  enter_within_s: 20.0
  eps_m: 0.25
  r_eps_m: null
  heading_tol_deg: 5.0
  rms_error_m: null
  min_dwell_s: 0.05
  max_tau_u: null
  max_tau_r: null
actuators: null
sensors: null
