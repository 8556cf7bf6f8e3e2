# expect-field: blocks[0].pose.z
# expect-value: 'z'
# expect-problem: unknown key
version: 1
blocks:
  - class: X1-Y2-Z2
    pose: {x: 0.3, y: 0.5, z: 0.9}
