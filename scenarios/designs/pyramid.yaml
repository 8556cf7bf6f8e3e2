# A pyramid of 2x2 bricks: three on the table, two on them, one on top, each layer half a brick in.
version: 1
name: pyramid
description: Six X2-Y2-Z2 bricks in three layers.
origin: {x: 0.66, y: 0.58, yaw: 0}
bricks:
  - {id: p0, class: X2-Y2-Z2, at: [0, 0, 0]}
  - {id: p1, class: X2-Y2-Z2, at: [2, 0, 0]}
  - {id: p2, class: X2-Y2-Z2, at: [4, 0, 0]}
  - {id: q0, class: X2-Y2-Z2, at: [1, 0, 1]}
  - {id: q1, class: X2-Y2-Z2, at: [3, 0, 1]}
  - {id: r0, class: X2-Y2-Z2, at: [2, 0, 2]}
