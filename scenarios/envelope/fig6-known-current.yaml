# yaml-language-server: $schema=../../schemas/envelope.schema.json
# Operating envelope of the known-current controller (the paper's Fig. 6 set-up): for each current
# direction, the largest constant current speed for which every criterion still passes. The
# paper's theorem needs no speed bound when the current is known (unlimited thrust). Judged on
# entry and eps only: with no current at all the known-current controller never regulates the
# heading for directions 120-270 deg (heading_tol_deg fails at 0 m/s), which is not a speed bound.
#   dpctl envelope scenarios/envelope/fig6-known-current.yaml --out envelope-known
envelope:
  name: fig6-known-current
  description: "Fig. 6 set-up, known current: largest passing speed"
  base: ../paper/fig6.yaml
  targets: [enter_within_s, eps_m]
  axis:
    path: current.direction_deg
    range: {start: 0, stop: 330, step: 30}
  limit:
    path: current.speed_mps
    range: [0.0, 0.4]
    tolerance: 0.0025
    prescan: 5
