"""Fixtures of the collision package's tests: the UR5 and the world of ``tests/planning/test_collision.py``."""

from __future__ import annotations

from tests.planning.test_collision import robot, world

__all__ = ["robot", "world"]
