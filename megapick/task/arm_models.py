"""The arm's planning models, one per finger opening (the fingers are locked joints of each model)."""

from __future__ import annotations

from megapick import ROBOT_SRDF, ROBOT_URDF, TCP_FRAME
from megapick.model.workcell import ROBOT_ACCELERATION
from megapick.task.grasps import MAX_OPENING
from planning.robot import RobotModel

FINGER_JOINTS_LOCKED = ("left_finger_joint", "right_finger_joint")
OPENING_STEP = 0.0005  # m: models are cached per this step of the opening


class ArmModels:
    """The arm's planning models with the fingers at a given opening (cached per 0.5 mm).

    Attributes:
        base: the model with the fingers closed (opening 0), for kinematics that do not depend on them.
    """

    def __init__(self) -> None:
        self._cache: dict[int, RobotModel] = {}
        self.base = self.with_opening(0.0)

    def with_opening(self, opening: float) -> RobotModel:
        """A ``RobotModel`` (tool frame tcp) whose fingers are locked at ``opening`` (m, both fingers together;
        clipped to [0, 0.075] and rounded to 0.5 mm)."""
        key = int(round(max(0.0, min(opening, MAX_OPENING)) / OPENING_STEP))
        if key not in self._cache:
            half = key * OPENING_STEP / 2
            self._cache[key] = RobotModel(
                ROBOT_URDF,
                ROBOT_SRDF,
                tool_frame=TCP_FRAME,
                locked=dict.fromkeys(FINGER_JOINTS_LOCKED, half),
                acceleration=ROBOT_ACCELERATION,
            )
        return self._cache[key]
