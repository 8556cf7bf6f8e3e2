# expect-field: targets.X9-Y9-Z9
# expect-value: 'X9-Y9-Z9'
# expect-problem: unknown block class
version: 1
targets:
  X9-Y9-Z9: [0.5, 0.5]
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
