"""The simulated ZED2-like RGB-D camera: pybullet rendering, metric depth, noise, segmentation.

``SimCamera`` renders the region of the sensor image named by a ``CameraSpec``: by default
only the crop of the 1920x1080 image that holds the table (plus a margin), at the sensor's
native resolution. A crop is rendered directly with an off-centre OpenGL projection (the
frustum of the crop), so the pixels outside it cost nothing.

Renderer: the EGL plugin (``ER_BULLET_HARDWARE_OPENGL``; software OpenGL on a machine without
a GPU) when it loads, TinyRenderer otherwise. Whether EGL loads is decided once per process
and logged. The plugin has process-wide state, so only one physics client at a time holds it
(the first cell; it passes on when that cell closes); a second cell open at the same time in
the same process renders with TinyRenderer (same geometry, slightly different shading).

Depth: pybullet's depth buffer ``d`` in [0, 1] becomes the z-depth
``z = far * near / (far - (far - near) * d)`` (metres, along the optical axis). The noise
model (``noise=True``) imitates a stereo sensor: Gaussian depth noise with
``sigma(z) = depth_noise * z**2`` (``depth_noise`` is sigma at 1 m: 7 mm for the ZED2),
holes (NaN) at depth discontinuities and a few random dropouts, no data closer than
``MIN_RANGE`` or where nothing was hit, and mild RGB noise.
"""

from __future__ import annotations

import ctypes
import logging
import os
import pkgutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pybullet as p

from megapick.errors import MegapickError
from megapick.model.scenario import CameraSpec
from megapick.model.scenario import table_region as scenario_table_region
from perception.camera import CameraModel

log = logging.getLogger(__name__)

NEAR = 0.05  # m, clipping planes of the render
FAR = 6.0
MIN_RANGE = 0.3  # m: the ZED2 reports nothing closer
EDGE_JUMP = 0.02  # m: a neighbour this much farther/closer makes a depth edge
EDGE_DROP = 0.6  # probability that a depth-edge pixel has no data
DROPOUT = 0.002  # probability that any pixel has no data
RGB_NOISE = 2.0  # grey levels, sigma (luminance noise, equal on R, G, B)
LIGHT_KEYS = (
    "lightDirection",
    "lightColor",
    "lightDistance",
    "lightAmbientCoeff",
    "lightDiffuseCoeff",
    "lightSpecularCoeff",
)
LIGHT_DIRECTION = (0.0, 0.0, 1.0)  # towards the light (world); a tilted light gives EGL shadow-map artefacts

RENDERERS = ("auto", "egl", "tiny")
EGL_MAX_SIZE = (1024, 768)  # px: the EGL plugin's window; larger images come back resampled

_egl_ok: bool | None = None  # decided once per process
_plugins: dict[int, int] = {}  # physics client -> EGL plugin id


# --- renderer ---------------------------------------------------------------------------------
def quiet(fn: Callable[[], Any]) -> Any:
    """Run ``fn`` with the C-level stdout silenced (the EGL plugin prints its GL strings)."""
    libc = ctypes.CDLL(None)
    try:
        fd = os.dup(1)
    except OSError:  # pragma: no cover - no stdout
        return fn()
    try:
        libc.fflush(None)
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            try:
                return fn()
            finally:
                libc.fflush(None)
                os.dup2(fd, 1)
    finally:
        os.close(fd)


def attach_renderer(client: int, requested: str = "auto") -> int:
    """Pick the renderer for a physics client and load the EGL plugin into it if needed.

    Args:
        client: pybullet physics client id.
        requested: ``"auto"`` (EGL when it loads, else TinyRenderer), ``"egl"`` (error if it
            does not load) or ``"tiny"``.

    Returns:
        The pybullet renderer flag for ``getCameraImage``.
    """
    global _egl_ok
    if requested not in RENDERERS:
        raise MegapickError(f"unknown renderer {requested!r}; known: {', '.join(RENDERERS)}")
    if p.getConnectionInfo(client).get("connectionMethod") == p.GUI:
        return p.ER_BULLET_HARDWARE_OPENGL  # the viewer has its own OpenGL context
    if requested == "tiny" or _egl_ok is False and requested == "auto":
        return p.ER_TINY_RENDERER
    if client in _plugins:
        return p.ER_BULLET_HARDWARE_OPENGL
    if _plugins:
        # The EGL plugin keeps process-wide state: with two clients holding it, a client that
        # loads it after another one disconnected renders empty images. One holder at a time.
        if requested == "egl":
            raise MegapickError(f"renderer 'egl' requested but client {next(iter(_plugins))} of this process holds it")
        log.info("EGL is held by client %d: client %d renders with TinyRenderer", next(iter(_plugins)), client)
        return p.ER_TINY_RENDERER
    plugin = -1
    loader = pkgutil.get_loader("eglRenderer")
    if loader is not None and _egl_ok is not False:
        path = loader.get_filename()
        plugin = quiet(lambda: p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=client))
    first = _egl_ok is None
    _egl_ok = plugin >= 0
    if first:
        log.info(
            "camera renderer: %s", "EGL (ER_BULLET_HARDWARE_OPENGL)" if _egl_ok else "TinyRenderer (EGL did not load)"
        )
    if not _egl_ok:
        if requested == "egl":
            raise MegapickError("renderer 'egl' requested but the pybullet EGL plugin did not load")
        return p.ER_TINY_RENDERER
    _plugins[client] = plugin
    return p.ER_BULLET_HARDWARE_OPENGL


def release_client(client: int) -> None:
    """Forget a client's EGL plugin (call before disconnecting; client ids are reused)."""
    _plugins.pop(client, None)  # disconnecting unloads it


def renderer_name(flag: int) -> str:
    return "egl" if flag == p.ER_BULLET_HARDWARE_OPENGL else "tiny"


# --- geometry ---------------------------------------------------------------------------------
def gl_matrices(model: CameraModel, near: float = NEAR, far: float = FAR) -> tuple[list[float], list[float]]:
    """pybullet view and projection matrices (column-major, 16 floats each) that render exactly
    the pixels of ``model`` (an off-centre frustum when the principal point is off-centre)."""
    T_gl = model.T_world_cam @ np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL eye: x right, y up, looks along -z
    V = np.linalg.inv(T_gl)
    w, h = model.width, model.height
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * model.fx / w
    P[0, 2] = 1.0 - 2.0 * (model.cx + 0.5) / w
    P[1, 1] = 2.0 * model.fy / h
    P[1, 2] = 2.0 * (model.cy + 0.5) / h - 1.0
    P[2, 2] = -(far + near) / (far - near)
    P[2, 3] = -2.0 * far * near / (far - near)
    P[3, 2] = -1.0
    return V.T.reshape(-1).tolist(), P.T.reshape(-1).tolist()


def render_tiles(model: CameraModel, renderer: int) -> list[tuple[int, int, int, int, list[float], list[float]]]:
    """Tiles ``(u0, v0, u1, v1, view, projection)`` that together render ``model``'s image exactly.

    The EGL plugin renders into a 1024 x 768 window: larger images come back resampled
    (measured: 0.7-1.3 mm p95 depth error on flat surfaces), so larger images are rendered as
    tiles of at most ``EGL_MAX_SIZE``, each an off-centre crop. TinyRenderer samples pixel
    corners, not centres: its projection is shifted by half a pixel (measured: the table plane
    then back-projects to 0.001 mm median instead of 0.9 mm).
    """
    if renderer == p.ER_BULLET_HARDWARE_OPENGL:
        cols, rows = EGL_MAX_SIZE
    else:
        cols, rows = model.width, model.height
    shift = (-0.5, 0.5) if renderer == p.ER_TINY_RENDERER else (0.0, 0.0)
    render_model = CameraModel(
        model.width, model.height, model.fx, model.fy, model.cx + shift[0], model.cy + shift[1], model.T_world_cam
    )
    nu = -(-model.width // cols)  # equal tile widths
    nv = -(-model.height // rows)
    us = [round(i * model.width / nu) for i in range(nu + 1)]
    vs = [round(j * model.height / nv) for j in range(nv + 1)]
    tiles = []
    for v0, v1 in zip(vs[:-1], vs[1:], strict=True):
        for u0, u1 in zip(us[:-1], us[1:], strict=True):
            view, proj = gl_matrices(render_model.crop(u0, v0, u1, v1))
            tiles.append((u0, v0, u1, v1, view, proj))
    return tiles


def depth_from_buffer(buffer: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """OpenGL depth buffer values in [0, 1] -> z-depth (m); the far plane (no hit) -> NaN."""
    d = np.asarray(buffer, dtype=np.float64)
    z = far * near / (far - (far - near) * d)
    z[d >= 1.0 - 1e-7] = np.nan
    return z.astype(np.float32)


def look_at(eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) world <- optical frame for a camera at ``eye`` looking at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:
        raise MegapickError(f"look_at: view direction {z} is parallel to up {up}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def sensor_model(spec: CameraSpec) -> CameraModel:
    """The full sensor image (``spec.width`` x ``spec.height``) of a camera spec."""
    T = CameraModel.pose(np.asarray(spec.position, float), np.asarray(spec.rotation, float))
    return CameraModel.from_fov(int(spec.width), int(spec.height), float(spec.hfov), T)


def table_region(full: CameraModel) -> tuple[int, int, int, int]:
    """The crop (u0, v0, u1, v1) of a centred sensor image ``full`` showing the table (``scenario.table_region``)."""
    return scenario_table_region(full.width, full.height, full.hfov, full.position, full.T_world_cam[:3, :3])


def default_spec() -> CameraSpec:
    """The ZED2 at the reference pose, 1920x1080, rendering only the table's region."""
    return CameraSpec(region="table")


def resolve_region(spec: CameraSpec, full: CameraModel) -> tuple[int, int, int, int]:
    """The region of the sensor image that a spec asks for: ``"table"``, ``None`` (all) or a tuple."""
    region = spec.region
    if region is None or region == "full":
        return (0, 0, full.width, full.height)
    if region == "table":  # the scenario schema owns the definition of the table's crop
        return scenario_table_region(spec.width, spec.height, spec.hfov, spec.position, spec.rotation)
    if isinstance(region, str):
        raise MegapickError(f"unknown camera region {region!r}: use 'table', 'full' or (u0, v0, u1, v1)")
    try:
        u0, v0, u1, v1 = (int(x) for x in region)
    except (TypeError, ValueError) as exc:
        raise MegapickError(f"camera region must be (u0, v0, u1, v1) pixels, got {region!r}") from exc
    if not (0 <= u0 < u1 <= full.width and 0 <= v0 < v1 <= full.height):
        raise MegapickError(f"camera region {region!r} is not inside the {full.width}x{full.height} sensor image")
    return (u0, v0, u1, v1)


# --- frames -----------------------------------------------------------------------------------
@dataclass
class Frame:
    """One RGB-D frame.

    Attributes:
        rgb: (H, W, 3) uint8.
        depth: (H, W) float32 z-depth (m), noisy when captured with noise; NaN = no data.
        segmentation: (H, W) int32 pybullet body id per pixel, -1 background (ground truth, never noisy).
        camera: the model of this image (intrinsics of the crop, extrinsics).
        render_s: wall time of the render and conversion (s).
        time: simulation time of the capture (s).
        region: (u0, v0, u1, v1) of the sensor image this frame covers.
        renderer: ``"egl"`` or ``"tiny"``.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    camera: CameraModel
    render_s: float
    time: float
    region: tuple[int, int, int, int] = (0, 0, 0, 0)
    renderer: str = ""
    true_depth: np.ndarray | None = field(default=None, repr=False)

    def point_cloud(self) -> np.ndarray:
        """(H, W, 3) world points of the (noisy) depth, NaN where there is no data."""
        return self.camera.point_cloud(self.depth)

    def pixels_of(self, body: int) -> int:
        """Number of pixels showing a body."""
        return int(np.count_nonzero(self.segmentation == body))


class SimCamera:
    """An RGB-D camera rendered by pybullet.

    Args:
        client: pybullet physics client id.
        spec: sensor resolution, field of view, region, pose, noise and renderer.
        rng: random generator of the noise.
        model: render this camera model instead of the spec's region (e.g. an overview camera);
            ``spec`` then only gives the noise level and the renderer.
        clock: returns the simulation time stamped on frames.
    """

    def __init__(
        self,
        client: int,
        spec: CameraSpec | None = None,
        rng: np.random.Generator | None = None,
        *,
        model: CameraModel | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.client = client
        self.spec = spec if spec is not None else default_spec()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.clock = clock
        if model is None:
            self.sensor = sensor_model(self.spec)
            self.region = resolve_region(self.spec, self.sensor)
            self._model = self.sensor.crop(*self.region)
        else:
            self.sensor = model
            self.region = (0, 0, model.width, model.height)
            self._model = model
        self.renderer = attach_renderer(client, self.spec.renderer)
        self._tiles = render_tiles(self._model, self.renderer)
        # the whole image in one render call (EGL resamples it beyond 1024 x 768 px): see render(tiled=False)
        self._whole = render_tiles(self._model, self.renderer if self.renderer == p.ER_TINY_RENDERER else -1)[:1]
        self._frames = 0
        log.debug(
            "camera %dx%d region %s of %dx%d, renderer %s",
            self._model.width,
            self._model.height,
            self.region,
            self.sensor.width,
            self.sensor.height,
            renderer_name(self.renderer),
        )

    @property
    def model(self) -> CameraModel:
        """The camera model of the rendered image (the crop)."""
        return self._model

    @property
    def renderer_name(self) -> str:
        return renderer_name(self.renderer)

    def render(
        self, *, shadow: bool = True, tiled: bool = True, **lighting: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Noise-free ``(rgb (H,W,3) uint8, depth (H,W) float32 m, segmentation (H,W) int32)``.

        Args:
            shadow: cast shadows.
            tiled: render in tiles that EGL renders exactly (see :func:`render_tiles`); ``False``: the whole
                image in one call, as the synthetic datasets are rendered (with EGL, resampled beyond
                1024 x 768 px; the same as tiled with TinyRenderer).
            lighting: pybullet light settings for this frame (``LIGHT_KEYS``: lightDirection,
                lightColor, lightDistance, lightAmbientCoeff, lightDiffuseCoeff,
                lightSpecularCoeff); default: light from ``LIGHT_DIRECTION``.
        """
        unknown = set(lighting) - set(LIGHT_KEYS)
        if unknown:
            raise MegapickError(f"unknown lighting keys {sorted(unknown)}; known: {', '.join(LIGHT_KEYS)}")
        light = {"lightDirection": list(LIGHT_DIRECTION), **{k: v for k, v in lighting.items() if v is not None}}
        m = self._model
        rgba = np.empty((m.height, m.width, 4), dtype=np.uint8)
        buf = np.empty((m.height, m.width), dtype=np.float32)
        seg = np.empty((m.height, m.width), dtype=np.int32)
        for u0, v0, u1, v1, view, proj in self._tiles if tiled else self._whole:
            w, h = u1 - u0, v1 - v0

            def grab(w: int = w, h: int = h, view: list = view, proj: list = proj) -> tuple:
                return p.getCameraImage(
                    w,
                    h,
                    viewMatrix=view,
                    projectionMatrix=proj,
                    renderer=self.renderer,
                    shadow=int(shadow),
                    physicsClientId=self.client,
                    **light,
                )

            # the EGL plugin prints GL strings on its first frames
            _, _, t_rgba, t_buf, t_seg = grab() if self._frames >= 2 else quiet(grab)
            rgba[v0:v1, u0:u1] = np.asarray(t_rgba, dtype=np.uint8).reshape(h, w, 4)
            buf[v0:v1, u0:u1] = np.asarray(t_buf, dtype=np.float32).reshape(h, w)
            seg[v0:v1, u0:u1] = np.asarray(t_seg, dtype=np.int32).reshape(h, w)
        self._frames += 1
        rgb = rgba[..., :3].copy()
        depth = depth_from_buffer(buf)
        seg = np.where(seg < 0, -1, seg & 0xFFFFFF).astype(np.int32)
        return rgb, depth, seg

    def capture(self, noise: bool = True, **lighting: Any) -> Frame:
        """Render one frame; with ``noise`` the depth and colour get the sensor's noise model.

        ``lighting``: as for ``render`` (e.g. randomised light for training data).
        """
        t0 = time.perf_counter()
        rgb, depth, seg = self.render(**lighting)
        true_depth = depth
        if noise:
            depth = self.noisy_depth(depth)
            rgb = self.noisy_rgb(rgb)
        render_s = time.perf_counter() - t0
        return Frame(
            rgb=rgb,
            depth=depth,
            segmentation=seg,
            camera=self._model,
            render_s=render_s,
            time=self.clock() if self.clock is not None else 0.0,
            region=self.region,
            renderer=self.renderer_name,
            true_depth=true_depth,
        )

    # --- noise model ----------------------------------------------------------------------------
    def noisy_depth(self, depth: np.ndarray) -> np.ndarray:
        """Stereo-like depth noise: sigma = depth_noise * z**2, holes at edges, dropouts, min range."""
        z = np.asarray(depth, dtype=np.float32)
        sigma0 = np.float32(self.spec.depth_noise)
        out = z + self.rng.standard_normal(z.shape, dtype=np.float32) * (sigma0 * z * z)
        u = self.rng.random(z.shape, dtype=np.float32)  # one draw decides both kinds of hole
        drop = (u < DROPOUT) | ((u < EDGE_DROP) & depth_edges(z, EDGE_JUMP))
        out[drop | ~(z >= MIN_RANGE)] = np.nan
        return out

    def noisy_rgb(self, rgb: np.ndarray) -> np.ndarray:
        """Grey-level (luminance) Gaussian noise of ``RGB_NOISE`` levels, the same on the three channels."""
        n = self.rng.standard_normal(rgb.shape[:2], dtype=np.float32) * np.float32(RGB_NOISE)
        noisy = rgb.astype(np.float32) + n[..., None]
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def depth_edges(z: np.ndarray, jump: float) -> np.ndarray:
    """(H, W) bool: pixels next to a depth discontinuity larger than ``jump`` (m), grown by one pixel."""
    zz = np.where(np.isfinite(z), z, np.float32(FAR))
    e = np.zeros(z.shape, dtype=bool)
    dx = np.abs(np.diff(zz, axis=1)) > jump
    dy = np.abs(np.diff(zz, axis=0)) > jump
    e[:, 1:] |= dx
    e[:, :-1] |= dx
    e[1:, :] |= dy
    e[:-1, :] |= dy
    grown = e.copy()
    grown[1:, :] |= e[:-1, :]
    grown[:-1, :] |= e[1:, :]
    grown[:, 1:] |= e[:, :-1]
    grown[:, :-1] |= e[:, 1:]
    return grown
