# yaml-language-server: $schema=../../schemas/envelope.schema.json
# Operating envelope of Fig. 7's unknown-current controller (it knows only vmax = 0.1 m/s): for
# each current direction, the largest constant current speed for which every criterion of the
# scenario still passes, bracketed and bisected to 2.5 mm/s. The paper guarantees speeds <= vmax.
#   dpctl envelope scenarios/envelope/fig7-unknown-current.yaml --out envelope-unknown
envelope:
  name: fig7-unknown-current
  description: "Fig. 7 set-up, unknown current (vmax = 0.1 m/s): largest passing speed"
  base: ../paper/fig7.yaml
  axis:
    path: current.direction_deg
    range: {start: 0, stop: 330, step: 30}
  limit:
    path: current.speed_mps
    range: [0.0, 0.4]
    tolerance: 0.0025
    prescan: 5
