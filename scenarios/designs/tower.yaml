# A tower of four 2x2 bricks, studs on studs.
version: 1
name: tower
description: Four X2-Y2-Z2 bricks stacked straight up.
origin: {x: 0.70, y: 0.58, yaw: 0}   # world position (m) of the grid's corner; yaw in degrees
bricks:
  - {id: t0, class: X2-Y2-Z2, at: [0, 0, 0]}
  - {id: t1, class: X2-Y2-Z2, at: [0, 0, 1]}
  - {id: t2, class: X2-Y2-Z2, at: [0, 0, 2]}
  - {id: t3, class: X2-Y2-Z2, at: [0, 0, 3]}
