"""planning: an importable motion-planning library (robot model, IK, collision, OMPL, timing).

It never imports ``megapick`` or pybullet: callers hand it a URDF (+ SRDF) and plain
descriptions of the obstacles, and get timed, verified trajectories back.
"""

from planning.errors import PlanningError
from planning.robot import RobotModel, SrdfInfo

__all__ = ["PlanningError", "RobotModel", "SrdfInfo"]
