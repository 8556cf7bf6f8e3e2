# A wall eight studs long and three layers high in running bond: every joint of a layer is covered by a
# brick of the layer above.
version: 1
name: wall
description: Seven bricks in running bond, three layers, eight studs long.
origin: {x: 0.64, y: 0.60, yaw: 0}
bricks:
  - {id: a0, class: X1-Y4-Z2, at: [0, 0, 0], yaw: 90}
  - {id: a1, class: X1-Y4-Z2, at: [4, 0, 0], yaw: 90}
  - {id: b0, class: X1-Y2-Z2, at: [0, 0, 1], yaw: 90}
  - {id: b1, class: X1-Y4-Z2, at: [2, 0, 1], yaw: 90}
  - {id: b2, class: X1-Y2-Z2, at: [6, 0, 1], yaw: 90}
  - {id: c0, class: X1-Y4-Z2, at: [0, 0, 2], yaw: 90}
  - {id: c1, class: X1-Y4-Z2, at: [4, 0, 2], yaw: 90}
