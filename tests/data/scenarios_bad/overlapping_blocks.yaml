# expect-field: blocks[1].pose
# expect-value: 'x': 0.33
# expect-problem: overlaps blocks[0]
version: 1
blocks:
  - {class: X1-Y4-Z2, pose: {x: 0.30, y: 0.50, yaw: 0.0}}
  # 30 mm apart in x: clear at yaw 0 (31 mm wide) would touch; turned by 90 deg it reaches 63 mm to each side
  - {class: X1-Y4-Z2, pose: {x: 0.33, y: 0.50, yaw: 1.5708}}
