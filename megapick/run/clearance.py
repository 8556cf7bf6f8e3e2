"""How far the executed arm kept from the cell's fixed obstacles (table, ledge, wall), measured after a run.

Every trace sample (a joint state the simulator reached) is measured against the cell's static boxes, as they
stand (no padding), with the planning library's collision geometry of the arm and the gripper (the held block
is not part of it). A block's ``min_clearance_m`` is the smallest of these over its free moves (the approach and
the transfer, the planners' moves): the straight descents, lifts and releases bring the fingers to within a few
millimetres of the table by design.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from megapick.model.workcell import Box
from megapick.task.stages import Stage, StageKind
from planning.collision import CollisionChecker, CollisionWorld
from planning.robot import RobotModel

__all__ = ["FREE_PHASES", "free_move_mask", "free_move_windows", "static_clearance"]

FREE_PHASES = frozenset(s.value for s in Stage if s.kind is StageKind.FREE)


def static_clearance(robot: RobotModel, boxes: Sequence[Box], q: np.ndarray) -> np.ndarray:
    """(k,) smallest distance (m) of the arm and gripper to ``boxes`` at each state of ``q`` (k, n).

    Raises:
        PlanningError: a state of the wrong shape.
    """
    world = CollisionWorld()
    for b in boxes:
        pose = np.eye(4)
        pose[:3, 3] = b.center
        world.add_box(b.name, b.size, pose)
    checker = CollisionChecker(robot, world)
    return np.array([checker.min_distance(x, world_only=True) for x in np.asarray(q, dtype=float)])


def free_move_windows(events: Sequence[tuple[float, str, str]], end: float) -> dict[str, list[tuple[float, float]]]:
    """Per block id, the (start, end) sim times of its free moves, from the run's phase events.

    Args:
        events: ``(t, block_id, phase)`` in time order (a phase lasts until the next event).
        end: sim time at which the last phase ends (s).
    """
    out: dict[str, list[tuple[float, float]]] = {}
    for k, (t, block, phase) in enumerate(events):
        if phase in FREE_PHASES:
            t1 = events[k + 1][0] if k + 1 < len(events) else end
            out.setdefault(block, []).append((float(t), float(t1)))
    return out


def free_move_mask(t: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    """(k,) bool: which sample times ``t`` (k,) fall in one of the (start, end) ``windows`` (ends included)."""
    t = np.asarray(t, dtype=float)
    inside = np.zeros(len(t), dtype=bool)
    for t0, t1 in windows:
        inside |= (t >= t0) & (t <= t1)
    return inside
