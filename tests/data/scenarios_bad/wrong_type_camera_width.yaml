# expect-field: camera.width
# expect-value: 1920.5
# expect-problem: expected an integer
version: 1
camera:
  width: 1920.5
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
