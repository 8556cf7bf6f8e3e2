"""Pinhole camera geometry: intrinsics, extrinsics, projection, depth -> world points.

Pure numpy. Conventions:

- Pixel ``(u, v)``: ``u`` is the column (right), ``v`` the row (down); integer
  values are pixel *centres*, so the image spans ``u`` in ``[-0.5, width - 0.5]``.
- Optical frame of the camera: ``z`` forward (along the optical axis), ``x`` right,
  ``y`` down. ``T_world_cam`` (4, 4) maps optical-frame points to world points.
- Depth is the *z-depth* along the optical axis (metres), not the range along the
  ray, as RGB-D sensors such as the ZED2 report it. NaN or a value <= 0 means "no data".

A crop of an image is a camera of its own: same focal lengths, principal point moved
by the crop's offset (``CameraModel.crop``). Scaling a sensor's resolution scales
``fx, fy, cx + 0.5, cy + 0.5`` (``CameraModel.scaled``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.errors import PerceptionError


def _as_points(p: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(p, dtype=float)
    if a.ndim == 1 and a.shape[0] == 3:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise PerceptionError(f"{name} must have shape (k, 3), got {np.shape(p)}")
    return a


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera (no lens distortion) with its pose in the world.

    Attributes:
        width: image width (px).
        height: image height (px).
        fx, fy: focal lengths (px).
        cx, cy: principal point (px, pixel-centre convention: ``(W - 1) / 2`` is centred).
        T_world_cam: (4, 4) world <- optical frame (z forward, x right, y down).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    T_world_cam: np.ndarray

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise PerceptionError(f"image size must be positive, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0 and math.isfinite(self.fx) and math.isfinite(self.fy)):
            raise PerceptionError(f"focal lengths must be positive and finite, got fx={self.fx}, fy={self.fy}")
        T = np.asarray(self.T_world_cam, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PerceptionError(f"T_world_cam must be a finite (4, 4) matrix, got shape {T.shape}")
        R = T[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise PerceptionError(f"T_world_cam rotation is not a rotation matrix: {R.tolist()}")
        T = T.copy()
        T.setflags(write=False)
        object.__setattr__(self, "T_world_cam", T)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # --- construction -------------------------------------------------------------------------
    @classmethod
    def from_fov(
        cls, width: int, height: int, hfov: float, T_world_cam: np.ndarray, *, square_pixels: bool = True
    ) -> CameraModel:
        """A centred camera from its horizontal field of view (rad); square pixels (``fy = fx``)."""
        if not 0.0 < hfov < math.pi:
            raise PerceptionError(f"horizontal field of view must be in (0, pi) rad, got {hfov}")
        fx = (width / 2.0) / math.tan(hfov / 2.0)
        if not square_pixels:
            raise PerceptionError("only square pixels are supported (square_pixels=True)")
        return cls(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0, np.asarray(T_world_cam, dtype=float))

    @staticmethod
    def pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """(4, 4) world <- camera from a position (3,) and a rotation (3, 3), re-orthonormalised (SVD)."""
        R = np.asarray(rotation, dtype=float)
        t = np.asarray(position, dtype=float)
        if R.shape != (3, 3) or t.shape != (3,):
            raise PerceptionError(f"pose needs position (3,) and rotation (3, 3), got {t.shape} and {R.shape}")
        u, _, vt = np.linalg.svd(R)
        Ro = u @ vt
        if np.linalg.det(Ro) < 0:
            raise PerceptionError(f"rotation has a negative determinant (a reflection): {R.tolist()}")
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = Ro, t
        return T

    # --- derived ------------------------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the standard symbol
        """Intrinsic matrix (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def T_cam_world(self) -> np.ndarray:  # noqa: N802 - mirrors T_world_cam
        """(4, 4) optical frame <- world."""
        R, t = self.T_world_cam[:3, :3], self.T_world_cam[:3, 3]
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R.T, -R.T @ t
        return T

    @property
    def position(self) -> np.ndarray:
        """Optical centre in the world (3,)."""
        return self.T_world_cam[:3, 3].copy()

    @property
    def hfov(self) -> float:
        """Horizontal field of view of this (possibly off-centre) image (rad)."""
        return math.atan((self.cx + 0.5) / self.fx) + math.atan((self.width - 0.5 - self.cx) / self.fx)

    def crop(self, u0: int, v0: int, u1: int, v1: int) -> CameraModel:
        """The camera of the sub-image ``image[v0:v1, u0:u1]`` (``u1``, ``v1`` exclusive)."""
        u0, v0, u1, v1 = (int(x) for x in (u0, v0, u1, v1))
        if not (0 <= u0 < u1 <= self.width and 0 <= v0 < v1 <= self.height):
            raise PerceptionError(
                f"crop ({u0}, {v0}, {u1}, {v1}) is not a non-empty region inside the {self.width}x{self.height} image"
            )
        return CameraModel(u1 - u0, v1 - v0, self.fx, self.fy, self.cx - u0, self.cy - v0, self.T_world_cam)

    def scaled(self, factor: float) -> CameraModel:
        """The same view at ``factor`` times the resolution (e.g. 0.5: 1920x1080 -> 960x540)."""
        if not factor > 0:
            raise PerceptionError(f"scale factor must be positive, got {factor}")
        w, h = round(self.width * factor), round(self.height * factor)
        return CameraModel(
            w,
            h,
            self.fx * factor,
            self.fy * factor,
            (self.cx + 0.5) * factor - 0.5,
            (self.cy + 0.5) * factor - 0.5,
            self.T_world_cam,
        )

    # --- geometry -----------------------------------------------------------------------------
    def to_camera(self, p_world: np.ndarray) -> np.ndarray:
        """World points (k, 3) -> optical-frame points (k, 3)."""
        p = _as_points(p_world, "p_world")
        R, t = self.T_world_cam[:3, :3], self.T_world_cam[:3, 3]
        return (p - t) @ R

    def project(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points.

        Args:
            p_world: (k, 3) or (3,) world points (m).

        Returns:
            ``(uv, depth)``: pixels (k, 2) (u right, v down; NaN for points at or behind the
            camera plane) and z-depth (k,) in metres (<= 0 behind the camera).
        """
        pc = self.to_camera(p_world)
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * pc[:, 0] / z + self.cx
            v = self.fy * pc[:, 1] / z + self.cy
        uv = np.stack([u, v], axis=1)
        uv[z <= 0] = np.nan
        return uv, z

    def in_image(self, uv: np.ndarray) -> np.ndarray:
        """(k,) bool: pixel coordinates (k, 2) inside the image."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= -0.5) & (uv[:, 0] < self.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < self.height - 0.5)
            )

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Optical-frame ray directions (k, 3) with z = 1 for pixels (k, 2)."""
        uv = np.asarray(uv, dtype=float)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise PerceptionError(f"uv must have shape (k, 2), got {uv.shape}")
        return np.stack([(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy, np.ones(len(uv))], axis=1)

    def backproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels with z-depth -> world points.

        Args:
            uv: (k, 2) pixel coordinates.
            depth: (k,) z-depth (m); NaN or <= 0 gives NaN points.

        Returns:
            (k, 3) world points (m).
        """
        uv = np.asarray(uv, dtype=float)
        d = np.asarray(depth, dtype=float).reshape(-1)
        if uv.ndim != 2 or uv.shape[1] != 2 or d.shape[0] != uv.shape[0]:
            raise PerceptionError(f"uv (k, 2) and depth (k,) do not match: {uv.shape} and {np.shape(depth)}")
        d = np.where(d > 0, d, np.nan)
        pc = self.rays(uv) * d[:, None]
        R, t = self.T_world_cam[:3, :3], self.T_world_cam[:3, 3]
        return pc @ R.T + t

    def pixel_grid(self) -> np.ndarray:
        """(H, W, 2) pixel coordinates (u, v) of every pixel centre."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        return np.stack([u, v], axis=-1)

    def point_cloud(self, depth: np.ndarray) -> np.ndarray:
        """Depth image -> world points.

        Args:
            depth: (H, W) z-depth (m); NaN or <= 0 where there is no data.

        Returns:
            (H, W, 3) world points (m), NaN where the depth is invalid.
        """
        d = np.asarray(depth, dtype=float)
        if d.shape != (self.height, self.width):
            raise PerceptionError(f"depth must have shape ({self.height}, {self.width}), got {d.shape}")
        d = np.where(d > 0, d, np.nan)
        x = (np.arange(self.width) - self.cx) / self.fx
        y = (np.arange(self.height) - self.cy) / self.fy
        pc = np.empty((self.height, self.width, 3))
        pc[..., 0] = x[None, :] * d
        pc[..., 1] = y[:, None] * d
        pc[..., 2] = d
        R, t = self.T_world_cam[:3, :3], self.T_world_cam[:3, 3]
        return pc @ R.T + t

    def region_of(self, p_world: np.ndarray, margin: int = 0) -> tuple[int, int, int, int]:
        """Smallest pixel region ``(u0, v0, u1, v1)`` (exclusive ends) holding the projections of world
        points (k, 3), grown by ``margin`` px and clipped to the image.

        Raises:
            PerceptionError: if a point is behind the camera or the region misses the image.
        """
        uv, z = self.project(p_world)
        if np.any(z <= 0):
            raise PerceptionError(f"points behind the camera: {np.asarray(p_world)[z <= 0].tolist()}")
        u0 = max(0, math.floor(uv[:, 0].min() + 0.5) - margin)
        v0 = max(0, math.floor(uv[:, 1].min() + 0.5) - margin)
        u1 = min(self.width, math.floor(uv[:, 0].max() + 0.5) + 1 + margin)
        v1 = min(self.height, math.floor(uv[:, 1].max() + 0.5) + 1 + margin)
        if u0 >= u1 or v0 >= v1:
            raise PerceptionError(f"the points project outside the {self.width}x{self.height} image")
        return (u0, v0, u1, v1)
