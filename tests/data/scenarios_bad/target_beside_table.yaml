# expect-field: targets.X2-Y2-Z2
# expect-value: 'x': 1.6
# expect-problem: the target is off the table
version: 1
targets:
  X2-Y2-Z2: {x: 1.6, y: 0.35}
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
