# One block that can be moved and one whose target the robot cannot reach.
#
# Every point of the table top away from the base is reachable with the tool pointing down
# (measured with planning.RobotModel: the top-down reach at z = 0.93 extends 0.71 m horizontally
# from the base axis, and the farthest table corner is 0.67 m away). What the UR5 cannot do is put
# its tool, pointing down, close to its own base axis: the shoulder and wrist offsets (d4 = 0.109 m)
# leave a hole of radius about 0.105 m around the vertical through the base at (0.5, 0.35), where no
# configuration has the tool pointing down, at any tool yaw, at the table's height or higher
# (at 0.11 m solutions exist but are singular, sigma_min 0.009). Blocks are grasped and placed
# from above, so a target at (0.5, 0.35), on the table, directly below the base, cannot be reached.
# Expected outcome: the X1-Y2-Z2 is placed at its class target; the X2-Y2-Z2 is reported failed
# as unreachable (no IK solution for the place pose); the run exits non-zero.
version: 1
name: unreachable
description: One reachable block (X1-Y2-Z2) and one X2-Y2-Z2 whose target lies below the robot base, where the tool cannot point down.
seed: 0
blocks:
  - class: X1-Y2-Z2
    id: reachable
    pose: {x: 0.30, y: 0.55, yaw: 0.0}
  - class: X2-Y2-Z2
    id: unreachable
    pose: {x: 0.25, y: 0.30, yaw: 0.3}
targets:
  X2-Y2-Z2: {x: 0.50, y: 0.35, yaw: 0.0}
