# expect-field: robot.acceleration
# expect-value: [1.0, 2.0, 3.0]
# expect-problem: a list of 6
version: 1
robot:
  acceleration: [1.0, 2.0, 3.0]
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
