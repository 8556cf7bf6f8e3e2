# expect-field: blocks[0].pose.y
# expect-value: nan
# expect-problem: finite
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: .nan}}
