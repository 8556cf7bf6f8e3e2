"""Plan and time a move of a 7-joint arm, the Franka Panda of `example-robot-data`, from its URDF and SRDF alone.

Run: python examples/04_panda_plan.py   (needs `pip install example-robot-data`, part of the test extra).
The SRDF names the arm group ("arm": its seven joints; the fingers are locked) and the home state the
IK starts from; the URDF gives the joint and velocity limits. A URDF holds no acceleration or jerk limits,
so those are Franka's published joint limits. Exits non-zero if any check fails.
"""

import importlib.metadata

import numpy as np

from planning import CollisionChecker, CollisionWorld, IKSolver, Limits, RobotModel, make_planner, retime

share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
panda = share / "example-robot-data" / "robots" / "panda_description"
robot = RobotModel(
    panda / "urdf" / "panda.urdf",
    panda / "srdf" / "panda.srdf",
    tool_frame="panda_hand_tcp",
    package_dirs=[share],
    acceleration=[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],  # rad/s^2 (Franka's datasheet)
    jerk=[7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],  # rad/s^3
)
assert robot.n == 7 and robot.home_state == "default", (robot.joint_names, robot.home_state)


def at(x: float, y: float, z: float, down: bool = False) -> np.ndarray:
    """A (4, 4) pose at (x, y, z) m in the robot's base frame; with ``down`` its z axis points down."""
    T = np.diag([1.0, -1.0, -1.0, 1.0]) if down else np.eye(4)
    T[:3, 3] = x, y, z
    return T


# A table under the base (the base sits on it) and a wall between the two goals.
world = CollisionWorld()
world.add_box("table", size=[2.0, 2.0, 0.04], pose=at(0.0, 0.0, -0.021))
world.add_box("wall", size=[0.3, 0.04, 0.35], pose=at(0.5, 0.0, 0.175))
checker = CollisionChecker(robot, world, padding=0.01)  # 1 cm margin: a path is checked every 0.01 rad
checker.allow("panda_link0", "table")

ik = IKSolver(robot)
goals = []
for y in (-0.3, 0.3):
    result = ik.solve(at(0.5, y, 0.15, down=True), q_current=robot.home)
    assert result.ok and checker.is_valid(result.q), (y, result.reason)
    goals.append(result.q)

# Shortcutting stops after 20 failed shortcuts well inside its 5 s budget, so the path does not depend on
# the machine's speed.
planner = make_planner("rrtconnect", robot, checker, time_limit=5.0, simplify_time=5.0, seed=2)
plan = planner.plan(goals[0], goals[1])
assert plan.ok, plan.reason
limits = Limits.from_robot(robot)
# OK only once verified: sampled at 1 kHz within the limits and, with the checker, the timed motion clear
# of the boxes and of the arm itself (states at most 0.01 rad apart).
timed = retime(plan.path, limits, checker=checker)
assert timed.ok and timed.max_violation <= 0.01, (timed.reason, timed.max_violation)
t, q, _, _ = timed.trajectory.sample_uniform(1000.0)
assert np.allclose(q[[0, -1]], goals, atol=1e-6) and all(robot.within_limits(x) for x in q)

print(f"robot: {robot.urdf_path.name}, {robot.n} arm joints {robot.joint_names[0]}..{robot.joint_names[-1]}")
print(f"path: {len(plan.path)} waypoints, {plan.length:.2f} rad, planned in {plan.planning_time * 1e3:.0f} ms")
print(f"trajectory: {timed.duration:.2f} s, {len(t)} samples at 1 kHz, worst excess {timed.max_violation:.2%}")
