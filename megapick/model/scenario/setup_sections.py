"""The sections that set up the run: ``camera``, ``robot`` (joint limits, gripper force) and ``tolerances``."""

from __future__ import annotations

import math

import numpy as np

from megapick.errors import ScenarioError
from megapick.model import workcell
from megapick.model.scenario.camera_crop import table_region
from megapick.model.scenario.fields import Node, check_float, check_int, join_path, number_list
from megapick.model.scenario.specs import N_JOINTS, CameraSpec, RobotLimits, Tolerances

RENDERERS = ("auto", "egl", "tiny")


def parse_camera(n: Node) -> CameraSpec:
    """The ``camera`` section; ``region: table`` becomes the pixel crop for the camera's resolution and pose.

    Raises:
        ScenarioError: a bad field, a rotation that is not one, or a region outside the image.
    """
    n.check_keys(
        required=(), optional=("width", "height", "hfov", "region", "depth_noise", "renderer", "position", "rotation")
    )
    width = n.int("width", workcell.CAMERA_WIDTH, lo=16, hi=8192)
    height = n.int("height", workcell.CAMERA_HEIGHT, lo=16, hi=8192)
    hfov = n.float("hfov", workcell.CAMERA_HFOV, lo=0.0, hi=3.1, lo_open=True)
    depth_noise = n.float("depth_noise", workcell.CAMERA_DEPTH_NOISE, lo=0.0, hi=0.1)
    renderer = n.choice("renderer", "auto", RENDERERS)
    position = np.asarray(
        number_list(n.source, join_path(n.path, "position"), n.get("position", list(workcell.CAMERA_POSITION)), 3)
    )
    rotation = workcell.camera_rotation()
    if n.has("rotation"):
        raw = n.get("rotation")
        rpath = join_path(n.path, "rotation")
        if not isinstance(raw, list) or len(raw) != 3:
            raise ScenarioError(n.source, rpath, raw, "expected a 3x3 matrix (a list of 3 rows of 3 numbers)")
        rotation = np.array([number_list(n.source, f"{rpath}[{i}]", row, 3) for i, row in enumerate(raw)])
        if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-3 or np.linalg.det(rotation) < 0:
            raise ScenarioError(n.source, rpath, raw, "not a rotation matrix (orthonormal, det +1, within 1e-3)")
        u, _, vt = np.linalg.svd(rotation)
        rotation = u @ vt
    raw_region = n.get("region", "table")
    rpath = join_path(n.path, "region")
    region: tuple[int, int, int, int] | None
    if raw_region == "table":
        region = table_region(width, height, hfov, position, rotation)
    elif raw_region == "full":
        region = None
    elif isinstance(raw_region, list) and len(raw_region) == 4:
        u0, v0, u1, v1 = (check_int(n.source, f"{rpath}[{i}]", c) for i, c in enumerate(raw_region))
        if not (0 <= u0 < u1 <= width and 0 <= v0 < v1 <= height):
            raise ScenarioError(
                n.source,
                rpath,
                raw_region,
                f"[u0, v0, u1, v1] must satisfy 0 <= u0 < u1 <= {width}, 0 <= v0 < v1 <= {height}",
            )
        region = (u0, v0, u1, v1)
    else:
        raise ScenarioError(
            n.source, rpath, raw_region, '"table", "full" or [u0, v0, u1, v1] (pixels of the full image)'
        )
    return CameraSpec(
        width=width,
        height=height,
        hfov=hfov,
        region=region,
        depth_noise=depth_noise,
        position=position,
        rotation=rotation,
        renderer=renderer,
    )


def _parse_limit(n: Node, key: str, default: float, hi: float) -> float | tuple[float, ...]:
    """One joint limit in (0, ``hi``]: a number for every joint, or a list of one per joint."""
    v = n.get(key, default)
    path = join_path(n.path, key)
    if isinstance(v, list):
        if len(v) != N_JOINTS:
            raise ScenarioError(n.source, path, v, f"expected one number or a list of {N_JOINTS} (one per joint)")
        return tuple(check_float(n.source, f"{path}[{i}]", x, 0.0, hi, lo_open=True) for i, x in enumerate(v))
    return check_float(n.source, path, v, 0.0, hi, lo_open=True)


def parse_robot(n: Node) -> RobotLimits:
    """The ``robot`` section: joint velocity, acceleration and jerk limits, and the gripper's force."""
    n.check_keys(
        required=(), optional=("velocity", "acceleration", "jerk", "holding_acceleration_scale", "gripper_force")
    )
    return RobotLimits(
        velocity=_parse_limit(n, "velocity", 3.14, math.pi),  # the UR5's 3.14 rad/s is the ceiling
        acceleration=_parse_limit(n, "acceleration", 5.0, 100.0),
        jerk=_parse_limit(n, "jerk", 50.0, 10000.0),
        holding_acceleration_scale=n.float("holding_acceleration_scale", 1.0, lo=0.0, hi=1.0, lo_open=True),
        gripper_force=n.float("gripper_force", 20.0, lo=0.0, hi=200.0, lo_open=True),
    )


def parse_tolerances(n: Node) -> Tolerances:
    """The ``tolerances`` section: placement position (m) and yaw (rad) tolerances."""
    n.check_keys(required=(), optional=("position", "yaw"))
    return Tolerances(
        position=n.float("position", 0.005, lo=0.0, hi=0.1, lo_open=True),
        yaw=n.float("yaw", 0.0524, lo=0.0, hi=math.pi, lo_open=True),
    )
