"""Regrasp planning: the sequences of put-downs that turn a block from its resting pose to upright.

The regrasp graph of a class (after Wan and Harada's regrasp planners) has a node per (stable resting
pose, grasp) and two kinds of edges: a *transfer* carries the block with one grasp from one pose to
another (the grasp serves both, :mod:`megapick.task.block_grasps`: a 45-degree tilt at the pick and the
other way at the put-down turns the block a quarter turn about a horizontal axis), and a *regrasp* puts
the block down on a free spot of the table and takes it again with another grasp of the same pose. A
shortest path in transfers is a sequence of poses ``start, p1, ..., upright``; every pose between the
two ends is a regrasp.

This module answers the pose level (which sequences exist, with which grasps per step, or why none
does); the task planner gives each put-down a spot, and the motion planner checks each step's grasps
in the cell (IK branch, sigma_min margin, collisions) when the step is planned, from the block's pose
as measured after the previous put-down.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG
from megapick.task.block_grasps import BlockGrasp, block_grasps, grasps_between
from megapick.task.grasps import GraspConfig

GOAL = "upright"


@dataclass(frozen=True)
class RegraspSequence:
    """A sequence of resting poses from the block's pose to upright, one transfer per step.

    Attributes:
        cls: block class.
        poses: the poses in order (``poses[0]`` the block's now, ``poses[-1]`` upright).
        grasps: per step, the names of the grasps that carry the block from ``poses[i]`` to ``poses[i + 1]``.
    """

    cls: str
    poses: tuple[str, ...]
    grasps: tuple[tuple[str, ...], ...]

    @property
    def transfers(self) -> int:
        """The number of carries (steps)."""
        return len(self.poses) - 1

    @property
    def regrasps(self) -> int:
        """The number of intermediate put-downs (each followed by a new grasp)."""
        return max(0, len(self.poses) - 2)

    def describe(self) -> str:
        """The sequence as text, e.g. ``side_x_pos -> side_y_pos -> upright``."""
        return " -> ".join(self.poses)


class RegraspPlanner:
    """Finds the pose sequences that turn a block upright.

    Args:
        config: grasp settings (those of the motion planner, so the grasps are the same).
        extra_transfers: sequences up to this many transfers longer than the shortest are also returned
            (alternatives when a step of the shortest cannot be planned in the cell).
        max_sequences: most sequences returned.
    """

    def __init__(self, config: GraspConfig | None = None, extra_transfers: int = 1, max_sequences: int = 6) -> None:
        if extra_transfers < 0 or max_sequences < 1:
            raise MegapickError(
                "RegraspPlanner needs extra_transfers >= 0 and max_sequences >= 1, "
                f"got {extra_transfers}, {max_sequences}"
            )
        self.config = config or GraspConfig()
        self.extra_transfers = int(extra_transfers)
        self.max_sequences = int(max_sequences)

    def grasps(self, cls_name: str) -> tuple[BlockGrasp, ...]:
        """Every grasp of the class (:func:`megapick.task.block_grasps.block_grasps`)."""
        return block_grasps(cls_name, self.config)

    def neighbours(self, cls_name: str) -> dict[str, list[str]]:
        """The transfer edges of the class's pose graph: pose -> the poses one carry reaches."""
        poses = [p.name for p in CATALOG[cls_name].resting_poses]
        out: dict[str, list[str]] = {p: [] for p in poses}
        for a in poses:
            for b in poses:
                if a != b and grasps_between(cls_name, a, b, self.config):
                    out[a].append(b)
        return out

    def sequences(self, cls_name: str, resting: str) -> list[RegraspSequence]:
        """The pose sequences from ``resting`` to upright, fewest transfers first (then the most grasps per step).

        Args:
            cls_name: block class.
            resting: the block's resting pose now.

        Returns:
            Up to ``max_sequences`` sequences (``[("upright",)]`` with no step for an upright block); empty when
            none exists (see :meth:`why_none`).

        Raises:
            MegapickError: unknown class.
        """
        if cls_name not in CATALOG:
            raise MegapickError(f"unknown block class {cls_name!r}; known: {', '.join(CATALOG)}")
        if resting == GOAL:
            return [RegraspSequence(cls_name, (GOAL,), ())]
        graph = self.neighbours(cls_name)
        if resting not in graph:
            return []
        depth = self._depth(graph, resting)
        if depth is None:
            return []
        limit = depth + self.extra_transfers
        found: list[tuple[str, ...]] = []
        stack: list[tuple[str, ...]] = [(resting,)]
        while stack:
            path = stack.pop()
            if path[-1] == GOAL:
                found.append(path)
                continue
            if len(path) - 1 >= limit:
                continue
            for nxt in reversed(graph[path[-1]]):
                if nxt not in path:
                    stack.append((*path, nxt))
        out = []
        for path in found:
            steps = tuple(
                tuple(g.name for g in grasps_between(cls_name, a, b, self.config))
                for a, b in zip(path[:-1], path[1:], strict=True)
            )
            out.append(RegraspSequence(cls_name, path, steps))
        out.sort(key=lambda s: (s.transfers, -min(len(g) for g in s.grasps), s.poses))
        return out[: self.max_sequences]

    @staticmethod
    def _depth(graph: dict[str, list[str]], start: str) -> int | None:
        seen = {start: 0}
        todo = deque([start])
        while todo:
            a = todo.popleft()
            if a == GOAL:
                return seen[a]
            for b in graph[a]:
                if b not in seen:
                    seen[b] = seen[a] + 1
                    todo.append(b)
        return None

    def why_none(self, cls_name: str, resting: str) -> str:
        """Why no sequence turns a block of ``cls_name`` resting ``resting`` upright (for a failure record)."""
        cls = CATALOG[cls_name]
        stable = [p.name for p in cls.resting_poses]
        if resting not in stable:
            return (
                f"block rests '{resting}', which is none of the stable poses of {cls_name} ({', '.join(stable)}): "
                "no grasp is defined for it"
            )
        graph = self.neighbours(cls_name)
        reach = sorted(self._reachable(graph, resting))
        return (
            f"no sequence of put-downs turns a {cls_name} resting '{resting}' upright: its stable poses are "
            f"{', '.join(stable)}, and the grasps that serve '{resting}' (at most 45 deg from the vertical) "
            f"reach only {', '.join(reach)}; a half turn in one carry would need the tool horizontal at the "
            "table"
        )

    @staticmethod
    def _reachable(graph: dict[str, list[str]], start: str) -> set[str]:
        seen = {start}
        todo = [start]
        while todo:
            for b in graph[todo.pop()]:
                if b not in seen:
                    seen.add(b)
                    todo.append(b)
        return seen
