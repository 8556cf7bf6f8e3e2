"""Straight tool lines as joint paths: the descents, lifts and back-offs of the sampling planners.

The line is followed by the IK from waypoint to waypoint (``planning.cartesian.straight_line``), with a finer
tool step when the joints move too fast per step; near the reach limit, where the IK cannot follow it, a joint
interpolation whose tool stays on the line replaces it.
"""

from __future__ import annotations

import logging

import numpy as np

from megapick.task.motion_config import MotionConfig
from megapick.task.stages import Stage
from planning.cartesian import straight_line
from planning.collision import CollisionChecker
from planning.ik import IKSolver
from planning.robot import RobotModel

log = logging.getLogger(__name__)

BRANCH_JUMP = 1.0  # rad: a goal configuration farther than this from the start in some joint is another IK branch


class ToolLinePlanner:
    """Plans straight tool lines as collision-checked joint paths.

    Args:
        robot: the arm.
        ik: IK solver of its tcp.
        config: motion settings (``cartesian_step``, ``line_sigma_margin``, ``line_tolerance``,
            ``check_resolution``).
    """

    def __init__(self, robot: RobotModel, ik: IKSolver, config: MotionConfig) -> None:
        self.robot = robot
        self.ik = ik
        self.config = config

    def line(
        self, stage: Stage, q_start: np.ndarray, T_goal: np.ndarray, checker: CollisionChecker
    ) -> tuple[np.ndarray | None, str]:
        """The straight tool line of ``stage`` from ``q_start`` (6,) to the tcp pose ``T_goal`` (4, 4), as a joint
        path (k, 6) checked against ``checker``.

        Returns:
            (the path, "") or (None, the reason, prefixed with the stage's name).
        """
        step, margin = self.config.cartesian_step, self.config.line_sigma_margin
        res = straight_line(self.robot, self.ik, q_start, T_goal, step=step, sigma_min_margin=margin)
        if not res.ok:
            # near a stretched elbow the joints move fast per tool step: a finer step keeps each joint step
            # under the jump limit (a real branch flip still fails)
            res = straight_line(self.robot, self.ik, q_start, T_goal, step=step / 4, sigma_min_margin=margin)
        if res.ok:
            path = np.asarray(res.path, dtype=float)
        else:
            near = self.near_line(q_start, T_goal)
            if near is None:
                return None, f"{stage.value}: straight line failed: {res.reason}"
            log.debug("%s: straight line failed (%s); a joint interpolation stays on the line", stage.value, res.reason)
            path = near
        chk = checker.check_path(path, resolution=self.config.check_resolution)
        if not chk.ok:
            return None, f"{stage.value}: straight line collides: {checker.colliding_pairs(chk.first_bad_q)[:3]}"
        return path, ""

    def near_line(self, q_start: np.ndarray, T_goal: np.ndarray, samples: int = 41) -> np.ndarray | None:
        """Fallback for a straight line the IK cannot follow (near the reach limit): the joint interpolation
        (``samples``, 6) from ``q_start`` (6,) to the goal's IK solution on the same branch, if the tool stays
        within ``config.line_tolerance`` (m) of the straight line, keeps its orientation (within 0.02 rad of the
        goal's tool axis) and ``sigma_min`` stays above ``config.line_sigma_margin``. Returns the path or None."""
        r = self.ik.solve(T_goal, q_current=q_start)
        if not r.ok or r.q is None:
            return None
        q_goal = np.asarray(r.q, dtype=float)
        if np.abs(q_goal - q_start).max() > BRANCH_JUMP:  # another branch, not a short move
            return None
        p0, p1 = self.robot.fk(q_start)[:3, 3], np.asarray(T_goal)[:3, 3]
        d = p1 - p0
        path = np.linspace(q_start, q_goal, samples)
        for q in path:
            T = self.robot.fk(q)
            p = T[:3, 3]
            s = float(np.clip((p - p0) @ d / max(d @ d, 1e-12), 0.0, 1.0))
            if np.linalg.norm(p - (p0 + s * d)) > self.config.line_tolerance:
                return None
            if T[:3, 2] @ np.asarray(T_goal)[:3, 2] < np.cos(0.02):
                return None
            if self.robot.sigma_min(q) < self.config.line_sigma_margin:
                return None
        return path
