# expect-field: blocks[0].pose
# expect-value: 'y': 0.16
# expect-problem: on the ledge
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.5, y: 0.16, yaw: 0.0}}
