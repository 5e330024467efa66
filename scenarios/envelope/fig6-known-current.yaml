# Operating envelope of the known-current controller (the paper's Fig. 6 set-up): for each current
# direction, the largest constant current speed for which every criterion still passes. The
# paper's theorem needs no speed bound when the current is known (unlimited thrust).
#   dpctl envelope scenarios/envelope/fig6-known-current.yaml --out envelope-known
envelope:
  name: fig6-known-current
  description: "Fig. 6 set-up, known current: largest passing speed"
  base: ../paper/fig6.yaml
  axis:
    path: current.direction_deg
    range: {start: 0, stop: 330, step: 30}
  limit:
    path: current.speed_mps
    range: [0.0, 0.4]
    tolerance: 0.0025
    prescan: 5
