# expect-field: robot.velocity
# expect-value: 5.0
# expect-problem: must be <= 3.14159
version: 1
robot:
  velocity: 5.0
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
