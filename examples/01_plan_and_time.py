"""Plan a collision-free, timed move of the project's UR5 with the planning library alone.

Run: python examples/01_plan_and_time.py   (no pybullet, no megapick application code involved
beyond the robot files' paths and the arm's acceleration limit, which a URDF does not hold). Prints what it
planned and exits non-zero if anything failed.
"""

import numpy as np

from megapick import ROBOT_SRDF, ROBOT_URDF
from megapick.model.workcell import ROBOT_ACCELERATION
from planning import CollisionChecker, CollisionWorld, IKSolver, Limits, RobotModel, make_planner, retime

robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, tool_frame="tcp", acceleration=ROBOT_ACCELERATION)
world = CollisionWorld()
world.add_box(
    "table", size=[1.0, 0.8, 0.04], pose=np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.4], [0, 0, 1, 0.85], [0, 0, 0, 1.0]])
)
world.add_box(
    "pillar",
    size=[0.06, 0.06, 0.25],
    pose=np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.55], [0, 0, 1, 0.995], [0, 0, 0, 1.0]]),
)
checker = CollisionChecker(robot, world)

# Two top-down tool poses 10 cm above the table, on either side of the pillar.
ik = IKSolver(robot)
down = np.diag([1.0, -1.0, -1.0])
goals = []
for x in (0.3, 0.7):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = down, [x, 0.55, 0.97]
    result = ik.solve(T, q_current=robot.home)
    assert result.ok, result.reason
    goals.append(result.q)

plan = make_planner("rrtconnect", robot, checker, time_limit=2.0, range=0.5, resolution=0.05, seed=1).plan(
    goals[0], goals[1]
)
assert plan.ok, plan.reason
timed = retime(plan.path, Limits(velocity=robot.velocity, acceleration=robot.acceleration))
assert timed.status.name == "OK", timed.reason
print(f"path: {len(plan.path)} waypoints, {plan.length:.2f} rad, planned in {plan.planning_time * 1e3:.0f} ms")
overshoot = timed.max_violation
print(f"trajectory: {timed.trajectory.duration:.2f} s, worst limit overshoot {overshoot:.2%} (verified at 1 kHz)")
