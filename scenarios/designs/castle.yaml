# A castle: a ring of walls six by four studs, two layers with staggered joints, and a one-stud tower on
# each corner.
version: 1
name: castle
description: Ring walls in two staggered layers with four corner towers (14 bricks).
origin: {x: 0.66, y: 0.54, yaw: 0}
bricks:
  # layer 0: long walls front and back, short walls at the sides
  - {id: s0, class: X1-Y4-Z2, at: [0, 0, 0], yaw: 90}
  - {id: s1, class: X1-Y2-Z2, at: [4, 0, 0], yaw: 90}
  - {id: n0, class: X1-Y2-Z2, at: [0, 3, 0], yaw: 90}
  - {id: n1, class: X1-Y4-Z2, at: [2, 3, 0], yaw: 90}
  - {id: w0, class: X1-Y2-Z2, at: [0, 1, 0]}
  - {id: e0, class: X1-Y2-Z2, at: [5, 1, 0]}
  # layer 1: every joint of layer 0 covered
  - {id: w1, class: X1-Y4-Z2, at: [0, 0, 1]}
  - {id: e1, class: X1-Y4-Z2, at: [5, 0, 1]}
  - {id: s2, class: X1-Y4-Z2, at: [1, 0, 1], yaw: 90}
  - {id: n2, class: X1-Y4-Z2, at: [1, 3, 1], yaw: 90}
  # corner towers
  - {id: tsw, class: X1-Y1-Z2, at: [0, 0, 2]}
  - {id: tse, class: X1-Y1-Z2, at: [5, 0, 2]}
  - {id: tnw, class: X1-Y1-Z2, at: [0, 3, 2]}
  - {id: tne, class: X1-Y1-Z2, at: [5, 3, 2]}
