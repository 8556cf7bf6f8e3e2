"""planning: an importable motion-planning library (robot model, IK, collision, OMPL, timing).

It never imports ``megapick`` or pybullet: callers hand it a URDF (+ SRDF) and plain
descriptions of the obstacles, and get timed, verified trajectories back.

Public names are re-exported here lazily (``from planning import IKSolver`` imports
``planning.ik`` on first use), so ``import planning`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "PlanningError": "errors",
    "RobotModel": "robot",
    "SrdfGroup": "srdf",
    "SrdfInfo": "srdf",
    "SymbolicKinematics": "symbolic",
    "IKConfig": "ik",
    "IKResult": "ik",
    "IKSolver": "ik",
    "IKStatus": "ik",
    "ClosedFormIK": "ik_closed_form",
    "straight_line": "cartesian",
    "CartesianResult": "cartesian",
    "CartesianStatus": "cartesian",
    "SeedLinearConfig": "baseline",
    "SeedLinearPlanner": "baseline",
    "BaselineResult": "baseline",
    "BaselineStatus": "baseline",
    "Trajectory": "trajectory",
    "SampledTrajectory": "trajectory",
    "ConcatenatedTrajectory": "trajectory",
    "PiecewiseAccelerationTrajectory": "trajectory",
    "TrajectoryOptimizer": "trajopt",
    "TrajOptConfig": "trajopt",
    "TrajOptResult": "trajopt",
    "TrajOptStatus": "trajopt",
    "CollisionWorld": "collision",
    "CollisionChecker": "collision",
    "PathCheck": "collision",
    "PlannerConfig": "sampling",
    "PlanResult": "sampling",
    "PlanStatus": "sampling",
    "SamplingPlanner": "sampling",
    "make_planner": "registry",
    "planner_names": "registry",
    "Limits": "timing",
    "TimingResult": "timing",
    "TimingStatus": "timing",
    "retime": "timing",
    "point_to_point": "timing",
    "stop": "timing",
    "verify": "timing",
    "MBMSuite": "mbm",
    "MBMProblem": "mbm",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planning' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"planning.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
