# expect-field: blocks[0].pose.rpy
# expect-value: [0.0, 0.0, 1.0]
# expect-problem: not both
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5, resting: upright, rpy: [0.0, 0.0, 1.0]}}
