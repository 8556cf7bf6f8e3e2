# expect-field: robot.jerk[4]
# expect-value: -1
# expect-problem: must be > 0
version: 1
robot:
  jerk: [50, 50, 50, 50, -1, 50]
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
