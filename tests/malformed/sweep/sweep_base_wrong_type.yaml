# defect: a number as the base
sweep:
  name: cases
  base: 5
  combine: grid
  vary:
    current.direction_deg: {values: [0, 90]}
    controller.gains.k1: {range: {start: 0.1, stop: 0.3, step: 0.1}}
