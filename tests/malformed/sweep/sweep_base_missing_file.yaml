# defect: a base file that does not exist
sweep:
  name: cases
  base: no-such-scenario.yaml
  combine: grid
  vary:
    current.direction_deg: {values: [0, 90]}
    controller.gains.k1: {range: {start: 0.1, stop: 0.3, step: 0.1}}
