# expect-field: tolerances.position
# expect-value: -0.001
# expect-problem: must be > 0
version: 1
tolerances:
  position: -0.001
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
