# expect-field: camera.region
# expect-value: [0, 0, 3000, 100]
# expect-problem: 0 <= u0 < u1 <= 1920
version: 1
camera:
  region: [0, 0, 3000, 100]
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
