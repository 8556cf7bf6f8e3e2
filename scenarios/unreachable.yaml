# One block that can be moved and one whose target the robot cannot reach.
#
# Every point of the table top is reachable with the tool pointing down (measured with
# planning.RobotModel: the top-down reach at z = 0.93 extends 0.71 m horizontally from the base
# axis at (0.5, 0.35), and the farthest table corner is 0.67 m away). So the unreachable target
# lies beside the table, in a drop-off bin at (1.60, 0.35) at table height: 1.10 m horizontally
# and 1.39 m in straight line from the base, more than the 1.29 m of all the arm's links and the
# tool stretched out together, so no configuration of any orientation reaches it.
# Expected outcome: the X1-Y2-Z2 is placed at its class target; the X2-Y2-Z2 is reported failed
# as unreachable; the run exits non-zero.
version: 1
name: unreachable
description: One reachable block (X1-Y2-Z2) and one X2-Y2-Z2 whose target (1.60, 0.35) is out of the arm's reach.
seed: 0
blocks:
  - class: X1-Y2-Z2
    id: reachable
    pose: {x: 0.30, y: 0.55, yaw: 0.0}
  - class: X2-Y2-Z2
    id: unreachable
    pose: {x: 0.25, y: 0.30, yaw: 0.3}
targets:
  X2-Y2-Z2: {x: 1.60, y: 0.35, yaw: 0.0}
