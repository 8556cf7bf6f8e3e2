"""Facts of the default work cell (../shared/reference/workcell.md), in the world frame.

World frame: x along the table's long side, z up; metres, radians. Everything that
places the table, ledge, wall, robot or camera reads these numbers, so the
pybullet cell, the planning collision world and scenario validation agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: centre (3,) and full sizes (3,), metres."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.center) - np.asarray(self.size) / 2

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.center) + np.asarray(self.size) / 2


TABLE_TOP_Z = 0.87
TABLE = Box("table", (0.5, 0.4, 0.85), (1.0, 0.8, 0.04))
LEDGE = Box("ledge", (0.5, 0.08, 0.95), (1.0, 0.15, 0.15))  # x 0..1, y 0.005..0.155, z 0.875..1.025
WALL = Box("wall", (0.5, -0.03, 1.35), (1.0, 0.02, 1.0))  # the plane y = -0.02, z 0.85..1.85 (front face at y=-0.02)
STATIC_BOXES = (TABLE, LEDGE, WALL)


def table_area() -> tuple[tuple[float, float], tuple[float, float]]:
    """The x and y ranges (m, world) where a block can lie: the table top in front of the ledge (the ledge
    stands on the table's first 15.5 cm of y; scenarios keep blocks and targets off it too)."""
    lo, hi = TABLE.lower, TABLE.upper
    return (float(lo[0]), float(hi[0])), (float(LEDGE.upper[1]), float(hi[1]))


ROBOT_BASE_XYZ = (0.5, 0.35, 1.75)  # hung upside down: rotated pi about x
HOME_Q = (-0.32, -0.78, -2.56, -1.63, -1.57, 3.49)
ROBOT_ACCELERATION = 5.0  # rad/s^2 per arm joint: the ROS placeholder for UR arms (the maker publishes none)

# ZED2 left optical frame (z forward, x right, y down), world <- camera
CAMERA_POSITION = (-0.40, 0.59, 1.40)
CAMERA_ROTATION = (
    (0.0, -0.4995, 0.8663),
    (-1.0, 0.0, 0.0),
    (0.0, -0.8663, -0.4995),
)
CAMERA_WIDTH = 1920
CAMERA_HEIGHT = 1080
CAMERA_HFOV = 1.7633  # rad
CAMERA_DEPTH_NOISE = 0.007  # m, sigma
CAMERA_RATE_HZ = 15.0

# Spawn rules used by one group of the course
SPAWN_REGION = ((0.04, 0.96), (0.23, 0.76))  # x range, y range
BASE_KEEP_OUT_CENTER = (0.5, 0.35)
BASE_KEEP_OUT_RADIUS = 0.15
TARGET_AREA = ((0.6, 1.0), (0.5, 0.8))  # x > 0.6 and y > 0.5

DEFAULT_TARGETS = {
    "X1-Y1-Z2": (0.9655, 0.774),
    "X1-Y2-Z1": (0.885, 0.774),
    "X1-Y2-Z2": (0.79, 0.774),
    "X1-Y2-Z2-CHAMFER": (0.69, 0.774),
    "X1-Y2-Z2-TWINFILLET": (0.947, 0.708),
    "X1-Y3-Z2": (0.83, 0.708),
    "X1-Y3-Z2-FILLET": (0.69, 0.708),
    "X1-Y4-Z1": (0.91, 0.65),
    "X1-Y4-Z2": (0.72, 0.65),
    "X2-Y2-Z2": (0.947, 0.575),
    "X2-Y2-Z2-FILLET": (0.85, 0.575),
}


def camera_rotation() -> np.ndarray:
    """World <- camera rotation (3, 3), re-orthonormalised (the reference rounds to 4 digits)."""
    R = np.asarray(CAMERA_ROTATION, dtype=float)
    u, _, vt = np.linalg.svd(R)
    return u @ vt
