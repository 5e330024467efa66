# yaml-language-server: $schema=../../schemas/sweep.schema.json
# A small version of paper-robustness.yaml for CI gating (.ci/run): 8 current directions x
# known/unknown current x 2 start poses = 32 scenarios of 40 s, all at 0.1 m/s (within the
# unknown-current controller's bound vmax = 0.1 m/s, where the paper's guarantees hold).
# dpctl sweep scenarios/sweeps/ci-small.yaml --out "$tmp/sweep" --require-pass-rate 1.0
sweep:
  name: ci-small
  description: "CI gate: Fig. 7 set-up over 8 directions x known/unknown x 2 start poses"
  base: ../paper/fig7.yaml
  combine: grid
  vary:
    current.direction_deg: {range: {start: 0, stop: 315, step: 45}}
    controller.knows_current: {values: [true, false]}
    initial:
      values:
        - {x: -1.0, y: -0.5, psi_deg: 0}
        - {x: 1.5, y: 1.0, psi_deg: 90}
  report:
    heatmaps:
      - {x: current.direction_deg, y: controller.knows_current, metric: eps_after_entry_m}
    lines:
      - {axis: current.direction_deg, metric: eps_after_entry_m}
