# expect-field: targets.X1-Y2-Z2
# expect-value: 'y': 0.79
# expect-problem: the target is off the table
version: 1
targets:
  X1-Y2-Z2: {x: 0.5, y: 0.79, yaw: 0.0}
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
