# expect-field: blocks[0].pose.resting
# expect-value: 'on_edge'
# expect-problem: not a stable resting pose of X1-Y2-Z2
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5, resting: on_edge}}
