# expect-field: blocks[0].pose.x
# expect-value: True
# expect-problem: expected a number
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: true, y: 0.5}}
