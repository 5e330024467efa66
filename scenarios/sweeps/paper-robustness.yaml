# yaml-language-server: $schema=../../schemas/sweep.schema.json
# Robustness of the Fig. 7 set-up (docs/model.md section 9): 36 current directions x 3 current
# speeds x known/unknown current x 5 start poses = 1,080 scenarios of 40 s at 1 kHz.
# Run:    dpctl sweep scenarios/sweeps/paper-robustness.yaml --out sweep-out/
# Report: dpctl report sweep-out/
# With an unknown current the controller is given only vmax = 0.1 m/s (fig7.yaml), so the
# 0.15 m/s rows exceed its bound: the paper's guarantees are void there, and failures expected.
sweep:
  name: paper-robustness
  description: "Fig. 7 set-up: current direction x speed x known/unknown x start pose"
  base: ../paper/fig7.yaml
  combine: grid
  vary:
    current.direction_deg: {range: {start: 0, stop: 350, step: 10}}
    current.speed_mps: {values: [0.05, 0.1, 0.15]}
    controller.knows_current: {values: [true, false]}
    initial:
      values:
        - {x: -1.0, y: -0.5, psi_deg: 0}
        - {x: 1.5, y: 1.0, psi_deg: 90}
        - {x: 0.5, y: -2.0, psi_deg: 180}
        - {x: -2.0, y: 1.5, psi_deg: -45}
        - {x: 2.5, y: 0.0, psi_deg: 30}
  report:
    heatmaps:
      - {x: current.direction_deg, y: current.speed_mps, metric: eps_after_entry_m}
      - {x: current.direction_deg, y: current.speed_mps, metric: pass}
      - {x: current.direction_deg, y: controller.knows_current, metric: t_entry_s}
    lines:
      - {axis: current.direction_deg, metric: eps_after_entry_m}
      - {axis: current.direction_deg, metric: t_entry_s}
