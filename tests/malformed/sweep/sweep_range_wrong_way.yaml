# defect: a range stepping away from stop
sweep:
  name: cases
  base:
    current: {speed_mps: 0.1, direction_deg: 30}
    controller:
      knows_current: true
      gains: {k1: 0.2, k2: 4, k3: 2, k4: 4, k5: 4, ku: 5, kr: 5}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 20, dt_s: 0.001}
  combine: grid
  vary:
    current.direction_deg: {values: [0, 90]}
    controller.gains.k1: {range: {start: 0.1, stop: 0.3, step: -0.1}}
