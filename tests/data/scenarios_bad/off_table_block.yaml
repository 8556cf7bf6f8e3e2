# expect-field: blocks[0].pose
# expect-value: 'x': 0.99
# expect-problem: off the table
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.99, y: 0.5, yaw: 0.0}}
