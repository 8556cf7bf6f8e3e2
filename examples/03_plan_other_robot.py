"""Plan, time and verify a move of a robot that is not megapick's: the UR5 of `example-robot-data`.

Run: python examples/03_plan_other_robot.py   (needs `pip install example-robot-data`, part of the test extra).
Only the `planning` library is used: the arm's own URDF and SRDF, its STL collision meshes, no gripper
(the tool frame is the flange, `tool0`), and two boxes. Exits non-zero if any check fails.
"""

import importlib.metadata

import numpy as np

from planning import CollisionChecker, CollisionWorld, IKSolver, Limits, RobotModel, make_planner, retime, verify

# The wheel installs its robots under the cmeel prefix of site-packages; the mesh paths in the URDF read
# package://example-robot-data/..., so the folder that holds "example-robot-data" is the package root.
share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
ur5 = share / "example-robot-data" / "robots" / "ur_description"
# Its SRDF names no group and no state: the arm joints, the home posture (the usual UR "ready", rad) and the
# acceleration limit (5 rad/s^2, the ROS placeholder for UR arms; the maker publishes none) are given here.
ready = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
robot = RobotModel(
    ur5 / "urdf" / "ur5_robot.urdf",
    ur5 / "srdf" / "ur5.srdf",
    arm_joints=[
        f"{name}_joint" for name in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    ],
    tool_frame="tool0",
    home=ready,
    package_dirs=[share],
    acceleration=5.0,
)


def at(x: float, y: float, z: float) -> np.ndarray:
    """A (4, 4) pose without rotation at (x, y, z) m, in the robot's base frame."""
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


# The arm stands on a table (its base sits on it: that pair may touch) with a wall in front of it.
world = CollisionWorld()
world.add_box("table", size=[2.0, 2.0, 0.04], pose=at(0.0, 0.0, -0.021))
world.add_box("wall", size=[0.2, 0.04, 0.4], pose=at(0.45, 0.0, 0.2))
checker = CollisionChecker(robot, world)
checker.allow("base_link", "table")

# Two flange poses pointing down, 15 cm above the table on either side of the wall. IK starts from the
# "ready" posture; its random seeds come from IKConfig.seed.
ik = IKSolver(robot)
goals = []
for y in (-0.3, 0.3):
    T = at(0.45, y, 0.15)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    result = ik.solve(T, q_current=ready)
    assert result.ok and checker.is_valid(result.q), (y, result.reason)
    goals.append(result.q)

plan = make_planner("rrtconnect", robot, checker, time_limit=5.0, seed=1).plan(goals[0], goals[1])
assert plan.ok, plan.reason
limits = Limits(velocity=robot.velocity, acceleration=robot.acceleration)
timed = retime(plan.path, limits)
assert timed.ok, timed.reason

# Dense re-check of the timed motion at 1 kHz: velocity and acceleration within 1 % of the limits, every
# sample (and the straight steps between samples) inside the joint limits, clear of the boxes and of
# the arm itself.
t, q, qd, qdd = timed.trajectory.sample_uniform(1000.0)
overshoot = verify(timed.trajectory, limits)
check = checker.check_path(q, resolution=0.01)
assert overshoot <= 0.01, overshoot
assert check.ok, (check.first_bad_q, check.pairs)
assert np.allclose(q[0], goals[0], atol=1e-6) and np.allclose(q[-1], goals[1], atol=1e-6)

print(f"robot: {robot.urdf_path.name}, {robot.n} joints, {checker.num_pairs} collision pairs (meshes)")
print(f"path: {len(plan.path)} waypoints, {plan.length:.2f} rad, planned in {plan.planning_time * 1e3:.0f} ms")
print(f"trajectory: {timed.duration:.2f} s; {check.checks} states at 1 kHz free, worst overshoot {overshoot:.2%}")
