# expect-field: blocks[0].color[0]
# expect-value: 1.2
# expect-problem: in [0, 1]
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}, color: [1.2, 0.0, 0.0]}
