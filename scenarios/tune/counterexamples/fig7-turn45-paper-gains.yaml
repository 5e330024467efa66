# yaml-language-server: $schema=../../../schemas/scenario.schema.json
# A counterexample of the paper's gains (k1 0.2, k2 4, k3 2, k4 4, ku 5, kr 5) against the
# adversary of scenarios/tune/fig7-turn45.yaml: the current at the bound, turning at most 45 deg
# per 1 s piece. Found by `dpctl falsify` (cmaes, seed 1, evaluation 57) on the falsify-start.yaml
# that `dpctl tune scenarios/tune/fig7-turn45.yaml` writes. It FAILS eps = 0.25 m by design:
#   dpctl run scenarios/tune/counterexamples/fig7-turn45-paper-gains.yaml   (exit 1)
name: fig7-turn45-paper-gains-counterexample
description: 'counterexample of falsification fig7-turn45-start: evaluation 57 of
  cmaes (seed 1), margin -0.103545'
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
  direction_deg: 359.73959524383133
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
        - 359.73959524383133
      - - 1.0
        - 0.1
        - 384.3191980963327
      - - 2.0
        - 0.1
        - 390.2502190816312
      - - 3.0
        - 0.1
        - 421.56245474198676
      - - 4.0
        - 0.1
        - 440.62168574175695
      - - 5.0
        - 0.1
        - 412.8953639959891
      - - 6.0
        - 0.1
        - 445.3272883131044
      - - 7.0
        - 0.1
        - 489.12407937796394
      - - 8.0
        - 0.1
        - 516.9289582396378
      - - 9.0
        - 0.1
        - 512.7673013109617
      - - 10.0
        - 0.1
        - 543.7165487425906
      - - 11.0
        - 0.1
        - 528.9590287380738
      - - 12.0
        - 0.1
        - 573.4950344351763
      - - 13.0
        - 0.1
        - 597.7190576051479
      - - 14.0
        - 0.1
        - 597.7056359522657
      - - 15.0
        - 0.1
        - 586.9689160628758
      - - 16.0
        - 0.1
        - 604.2722697024385
      - - 17.0
        - 0.1
        - 634.1376337287695
      - - 18.0
        - 0.1
        - 659.3498948632981
      - - 19.0
        - 0.1
        - 687.1380511443663
      - - 20.0
        - 0.1
        - 732.1376950328573
      - - 21.0
        - 0.1
        - 766.7452075565735
      - - 22.0
        - 0.1
        - 746.4816078667932
      - - 23.0
        - 0.1
        - 783.1548908400068
      - - 24.0
        - 0.1
        - 771.3409843021525
      - - 25.0
        - 0.1
        - 815.1997954580966
      - - 26.0
        - 0.1
        - 831.6677395912194
      - - 27.0
        - 0.1
        - 845.8532214936656
      - - 28.0
        - 0.1
        - 885.4579268785071
      - - 29.0
        - 0.1
        - 910.0719029529267
      - - 30.0
        - 0.1
        - 921.2748215156228
      - - 31.0
        - 0.1
        - 913.7211850556263
      - - 32.0
        - 0.1
        - 955.6852117920532
      - - 33.0
        - 0.1
        - 997.2015965261877
      - - 34.0
        - 0.1
        - 1018.2633535832294
      - - 35.0
        - 0.1
        - 1036.5004102922012
      - - 36.0
        - 0.1
        - 1077.690080812532
      - - 37.0
        - 0.1
        - 1119.3610573387164
      - - 38.0
        - 0.1
        - 1157.7209648247872
      - - 39.0
        - 0.1
        - 1171.9906020378764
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
