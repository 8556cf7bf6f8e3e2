# expect-field: targets.X2-Y2-Z2
# expect-value: 'y': 0.17
# expect-problem: the target is on the ledge
version: 1
targets:
  X2-Y2-Z2: {x: 0.5, y: 0.17}
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
