"""Synthetic RGB-D training and evaluation frames of blocks on the table, labelled from the simulator.

Frames are rendered with the project's own camera model and pybullet scene (``megapick.sim.cell.Cell``,
``megapick.sim.camera``) and its blocks (``megapick.sim.block_bodies``), with randomisation per frame:

- 1 to 10 blocks of random classes, positions (non-overlapping footprints, touching allowed),
  yaws and stable resting poses from the catalog (upright about half the time);
- block colours: random for most blocks, the class colour for some (so colour never tells the class);
- table colour and a procedural texture, the arm in a random pose near home (it occludes);
- lighting (direction, colour, ambient/diffuse/specular), plus a photometric jitter of the image;
- the camera pose jittered by a few centimetres and degrees (the crop follows the table);
- depth noise (the sensor's model at a random level), pixel dropout, occluding patches.

Labels come from the segmentation mask: the visible box, class, visible fraction (visible pixels over
the pixels of the block's projected box hull) and a heavily-occluded flag, plus the ground-truth pose
(block origin, footprint centre, yaw, resting pose).

Each frame ``i`` is drawn from ``numpy.random.default_rng([seed, i])``, so a dataset is reproducible
from its seed and any frame can be regenerated alone. Files per frame: ``NNNNNN.png`` (RGB),
``NNNNNN_depth.png`` (uint16 z-depth in 0.1 mm, 0 = no data) and ``NNNNNN.json`` (camera + labels);
``index.json`` records the seed and settings.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from megapick.errors import MegapickError
from megapick.model import workcell
from megapick.model.catalog import CATALOG, CLASS_NAMES, block_pose
from megapick.model.geometry import rot_x, rot_y, rot_z

log = logging.getLogger(__name__)

DEPTH_SCALE = 1e-4  # m per unit of the uint16 depth PNG
HEAVY_OCCLUSION = 0.4  # visible fraction below which an instance is "heavily occluded"


@dataclass(frozen=True)
class DatasetConfig:
    """Randomisation of :func:`generate`.

    Attributes:
        min_blocks, max_blocks: blocks per frame (inclusive; 0 gives empty tables).
        upright_fraction: share of blocks placed upright (the rest: the class's other stable poses).
        class_color_fraction: share of blocks in their class colour (the rest random).
        region: x range, y range (m) of footprint centres.
        camera_jitter_m: camera position jitter, uniform +- (m) per axis.
        camera_jitter_deg: camera rotation jitter, uniform +- (deg) about each axis.
        depth_noise: range of the sensor's depth sigma at 1 m (m).
        patches: maximum number of occluding patches per frame.
        arm_jitter: arm joint jitter around home, uniform +- (rad).
        render_scale: render at this fraction of the sensor resolution (1.0: native).
    """

    min_blocks: int = 1
    max_blocks: int = 10
    upright_fraction: float = 0.5
    class_color_fraction: float = 0.25
    region: tuple[tuple[float, float], tuple[float, float]] = ((0.04, 0.96), (0.19, 0.77))
    camera_jitter_m: float = 0.03
    camera_jitter_deg: float = 2.0
    depth_noise: tuple[float, float] = (0.005, 0.009)
    patches: int = 3
    arm_jitter: float = 0.5
    render_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0 <= self.min_blocks <= self.max_blocks:
            raise MegapickError(f"need 0 <= min_blocks <= max_blocks, got {self.min_blocks}, {self.max_blocks}")
        if self.patches < 0:
            raise MegapickError(f"patches must be >= 0, got {self.patches}")


@dataclass(frozen=True)
class BlockLabel:
    """Ground truth of one block in a frame.

    Attributes:
        cls: class name; body: pybullet body id.
        box: visible box (u0, v0, u1, v1) in pixels of the frame (u1, v1 inclusive pixel centres), or
            None when nothing of it is visible.
        visible_pixels, visible_fraction: visible pixel count and its share of the projected box hull.
        heavily_occluded: visible_fraction < HEAVY_OCCLUSION (or not visible at all).
        position: (3,) block-frame origin, world (m); center: (3,) footprint centre on the table.
        yaw: rad; resting: resting pose name; color: RGBA.
    """

    cls: str
    body: int
    box: tuple[float, float, float, float] | None
    visible_pixels: int
    visible_fraction: float
    heavily_occluded: bool
    position: tuple[float, float, float]
    center: tuple[float, float, float]
    yaw: float
    resting: str
    color: tuple[float, float, float, float]


@dataclass
class Sample:
    """One generated frame with its labels."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 m, NaN = no data
    camera: Any  # perception.camera.CameraModel
    table_z: float
    blocks: list[BlockLabel]
    index: int
    seed: int
    segmentation: np.ndarray | None = None  # (H, W) int32 body ids (kept in memory only)


def silhouette_pieces(cls) -> list[np.ndarray]:
    """Two convex pieces of a block for silhouette fitting (block frame): the hull of the body
    (chamfers and fillets included) and the hull of the studs."""
    from scipy.spatial import ConvexHull

    body, studs = [], []
    for piece in cls.collision_pieces:
        if piece.kind == "cylinder":  # an 8-gon prism is enough for a silhouette (1 mm)
            r, length = piece.size
            a = np.linspace(0.0, 2 * np.pi, 8, endpoint=False) + np.pi / 8
            ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
            local = np.vstack([np.column_stack([ring, np.full(8, z)]) for z in (-length / 2, length / 2)])
            pts = local @ piece.pose[:3, :3].T + piece.pose[:3, 3]
        else:
            pts = piece.points()
        (studs if pts[:, 2].min() >= cls.body_height - 1e-4 else body).append(pts)
    out = []
    for group in (body, studs):
        if group:
            pts = np.vstack(group)
            out.append(pts[ConvexHull(pts).vertices])
    return out


def class_shapes_record() -> dict[str, list[dict[str, Any]]]:
    """The catalog's resting shapes as plain data (for ``perception.pose.RestShape``)."""
    from perception.pose import rest_shape_from_rotation

    out = {}
    for name, cls in CATALOG.items():
        pieces = silhouette_pieces(cls)
        shapes = []
        for pose in cls.resting_poses:
            s = rest_shape_from_rotation(pose.name, cls.size, pose.rotation, pieces)
            shapes.append(
                {
                    "name": s.name,
                    "footprint": [round(v, 6) for v in s.footprint],
                    "height": round(s.height, 6),
                    "origin_offset": [round(v, 6) for v in s.origin_offset],
                    "pieces": [np.round(pc, 5).tolist() for pc in s.pieces],
                }
            )
        out[name] = shapes
    return out


class Generator:
    """Renders randomised frames in one pybullet cell (reused across frames).

    Args:
        seed: dataset seed.
        config: randomisation.
    """

    def __init__(self, seed: int, config: DatasetConfig | None = None) -> None:
        from megapick.sim.camera import default_spec
        from megapick.sim.cell import Cell

        self.seed = int(seed)
        self.config = config or DatasetConfig()
        self.base_spec = default_spec()
        self.cell = Cell(camera=self.base_spec, seed=self.seed)
        self._bodies: list[int] = []
        self._tmp = tempfile.TemporaryDirectory(prefix="megapick-tex-")
        self._textures = self._make_textures(np.random.default_rng([self.seed, 10**9]), 6)

    def close(self) -> None:
        self.cell.close()
        self._tmp.cleanup()

    def __enter__(self) -> Generator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- scene ---------------------------------------------------------------------------------
    def _make_textures(self, rng: np.random.Generator, n: int) -> list[int]:
        ids = []
        for k in range(n):
            size = 256
            base = rng.uniform(60, 230, 3)
            img = np.ones((size, size, 3)) * base
            kind = k % 3
            if kind == 0:  # wood-like stripes
                x = np.linspace(0, rng.uniform(6, 20) * math.pi, size)
                img += rng.uniform(10, 35) * np.sin(x + rng.uniform(0, 3) * np.sin(x[:, None] / 3))[..., None]
            elif kind == 1:  # blotches
                noise = cv2.GaussianBlur(rng.normal(0, 1, (size, size)), (0, 0), rng.uniform(3, 12))
                img += (noise / (noise.std() + 1e-9) * rng.uniform(8, 25))[..., None]
            else:  # fine grain
                img += rng.normal(0, rng.uniform(4, 14), (size, size, 1))
            path = Path(self._tmp.name) / f"tex{k}.png"
            cv2.imwrite(str(path), np.clip(img, 0, 255).astype(np.uint8))
            ids.append(self.cell.load_texture(path))
        return ids

    def _clear(self) -> None:
        for b in self._bodies:
            self.cell.remove_body(b)
        self._bodies = []

    def _place(self, rng: np.random.Generator) -> list[dict[str, Any]]:
        from megapick.sim.block_bodies import spawn_block

        cfg = self.config
        n = int(rng.integers(cfg.min_blocks, cfg.max_blocks + 1))
        rects: list[tuple] = []
        placed = []
        (x0, x1), (y0, y1) = cfg.region
        for _ in range(n):
            name = CLASS_NAMES[int(rng.integers(len(CLASS_NAMES)))]
            cls = CATALOG[name]
            poses = cls.resting_poses
            if rng.random() < cfg.upright_fraction or len(poses) == 1:
                pose = cls.resting_pose("upright")
            else:
                others = [q for q in poses if q.name != "upright"]
                pose = others[int(rng.integers(len(others)))]
            for _try in range(30):
                x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
                yaw = rng.uniform(-math.pi, math.pi)
                rect = (
                    (x * 1000, y * 1000),
                    (pose.footprint[0] * 1000 + 1, pose.footprint[1] * 1000 + 1),
                    math.degrees(yaw),
                )
                if all(cv2.rotatedRectangleIntersection(rect, r)[0] == cv2.INTERSECT_NONE for r in rects):
                    break
            else:
                continue
            rects.append(rect)
            pos, R = block_pose(cls, x, y, yaw, pose.name)
            if rng.random() < cfg.class_color_fraction:
                color = tuple(cls.color)
            else:
                hsv = np.array([[[rng.uniform(0, 180), rng.uniform(0, 255), rng.uniform(40, 255)]]], np.uint8)
                rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0] / 255.0
                color = (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)
            body = spawn_block(self.cell.client, cls, pos, R, color=color)
            self._bodies.append(body)
            placed.append(
                {
                    "cls": name,
                    "body": body,
                    "position": tuple(float(v) for v in pos),
                    "center": (float(x), float(y), workcell.TABLE_TOP_Z),
                    "yaw": float(yaw),
                    "resting": pose.name,
                    "rotation": R,
                    "color": color,
                }
            )
        return placed

    def _style(self, rng: np.random.Generator) -> None:
        col = list(rng.uniform(0.15, 0.95, 3)) + [1.0]
        if rng.random() < 0.6:
            self.cell.restyle_static("table", col, self._textures[int(rng.integers(len(self._textures)))])
        else:
            self.cell.restyle_static("table", col)
        q = np.asarray(workcell.HOME_Q) + rng.uniform(-1, 1, 6) * self.config.arm_jitter
        self.cell.reset_arm(q)

    def _camera(self, rng: np.random.Generator):
        from megapick.sim.camera import SimCamera, sensor_model, table_region

        cfg = self.config
        spec = self.base_spec
        pos = np.asarray(spec.position, float) + rng.uniform(-1, 1, 3) * cfg.camera_jitter_m
        a = np.radians(rng.uniform(-1, 1, 3) * cfg.camera_jitter_deg)
        # the jitter about the optical y axis turns by -a[1]: the frames every dataset, benchmark and shipped
        # weight was made from were drawn so, and a seed must keep giving the same frames
        rot = np.asarray(spec.rotation, float) @ rot_x(a[0]) @ rot_y(-a[1]) @ rot_z(a[2])
        noise = rng.uniform(*cfg.depth_noise)
        width = round(spec.width * cfg.render_scale)
        height = round(spec.height * cfg.render_scale)
        js = dataclasses.replace(
            spec, position=pos, rotation=rot, depth_noise=noise, region=None, width=width, height=height
        )
        js = dataclasses.replace(js, region=table_region(sensor_model(js)))
        return SimCamera(self.cell.client, js, rng)

    # --- frames --------------------------------------------------------------------------------
    def frame(self, index: int) -> Sample:
        """Render frame ``index`` of this dataset (deterministic given the seed and index)."""
        from megapick.sim.camera import LIGHT_DIRECTION

        rng = np.random.default_rng([self.seed, int(index)])
        self._clear()
        placed = self._place(rng)
        self._style(rng)
        cam = self._camera(rng)
        m = cam.model
        light = np.asarray(LIGHT_DIRECTION, float) + rng.uniform(-0.6, 0.6, 3) * np.array([1, 1, 0.3])
        # one render call for the whole image, as every dataset was made (the keyword order is the order of the
        # random draws): a seed keeps its frames
        rgb, depth, seg = cam.render(
            tiled=False,
            lightDirection=list(light / np.linalg.norm(light)),
            lightColor=list(rng.uniform(0.75, 1.0, 3)),
            lightAmbientCoeff=float(rng.uniform(0.3, 0.7)),
            lightDiffuseCoeff=float(rng.uniform(0.3, 0.8)),
            lightSpecularCoeff=float(rng.uniform(0.0, 0.4)),
            shadow=bool(rng.random() < 0.7),
        )
        rgb = _photometric(rgb, rng)
        depth = cam.noisy_depth(depth)
        rgb = cam.noisy_rgb(rgb)
        rgb, depth, seg = _patches(rgb, depth, seg, rng, self.config.patches)
        labels = [_label(b, seg, m) for b in placed]
        return Sample(rgb, depth, m, workcell.TABLE_TOP_Z, labels, int(index), self.seed, seg)


def _photometric(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    img = rgb.astype(np.float32) / 255.0
    gain = rng.uniform(0.8, 1.2) * rng.uniform(0.9, 1.1, 3)
    img = img * gain + rng.uniform(-0.06, 0.06)
    img = np.clip(img, 0, 1) ** rng.uniform(0.8, 1.25)
    h, w = img.shape[:2]
    gx, gy = rng.uniform(-0.15, 0.15, 2)
    ramp = 1.0 + gx * (np.arange(w) / w - 0.5)[None, :] + gy * (np.arange(h) / h - 0.5)[:, None]
    img = img * ramp[..., None]
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _patches(
    rgb: np.ndarray, depth: np.ndarray, seg: np.ndarray, rng: np.random.Generator, max_patches: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Occluding patches: an ellipse or box painted over colour and depth (something in front)."""
    h, w = depth.shape
    for _ in range(int(rng.integers(0, max_patches + 1))):
        mask = np.zeros((h, w), np.uint8)
        cu, cv = int(rng.integers(w)), int(rng.integers(h))
        a, b = int(rng.integers(6, 40)), int(rng.integers(6, 40))
        if rng.random() < 0.5:
            cv2.ellipse(mask, (cu, cv), (a, b), float(rng.uniform(0, 180)), 0, 360, 1, -1)
        else:
            cv2.rectangle(mask, (cu - a, cv - b), (cu + a, cv + b), 1, -1)
        sel = mask.astype(bool)
        rgb[sel] = np.clip(rng.uniform(0, 255, 3) + rng.normal(0, 10, (int(sel.sum()), 3)), 0, 255).astype(np.uint8)
        if rng.random() < 0.5:
            depth[sel] = np.nan
        else:
            depth[sel] = depth[sel] * np.float32(rng.uniform(0.3, 0.8))
        seg[sel] = -2
    return rgb, depth, seg


def _label(b: dict[str, Any], seg: np.ndarray, camera) -> BlockLabel:
    cls = CATALOG[b["cls"]]
    X, Y, Z = cls.size
    corners = np.array([[sx * X / 2, sy * Y / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, Z)])
    world = corners @ np.asarray(b["rotation"]).T + np.asarray(b["position"])
    uv, zc = camera.project(world)
    hull_px = 0
    if np.all(zc > 0):
        hull = cv2.convexHull(np.round(uv * 4).astype(np.int32))
        canvas = np.zeros(seg.shape, np.uint8)
        cv2.fillConvexPoly(canvas, hull, 1, shift=2)
        hull_px = int(canvas.sum())
    ys, xs = np.nonzero(seg == b["body"])
    vis = len(xs)
    frac = min(1.0, vis / hull_px) if hull_px > 0 else 0.0
    box = (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())) if vis else None
    return BlockLabel(
        cls=b["cls"],
        body=int(b["body"]),
        box=box,
        visible_pixels=vis,
        visible_fraction=float(frac),
        heavily_occluded=bool(frac < HEAVY_OCCLUSION),
        position=b["position"],
        center=b["center"],
        yaw=b["yaw"],
        resting=b["resting"],
        color=tuple(float(c) for c in b["color"]),
    )


def stud_direction(label, camera) -> tuple[float, float]:
    """Unit image direction (du, dv) of a lying block's +z axis (its studs), (0, 0) for a block that is
    upright or upside down or whose axis points (nearly) along the viewing ray."""
    if not label.resting.startswith("side"):
        return (0.0, 0.0)
    pose = CATALOG[label.cls].resting_pose(label.resting)
    c, s = np.cos(label.yaw), np.sin(label.yaw)
    z = (np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ pose.rotation)[:, 2]
    p0 = np.asarray(label.center, dtype=float) + np.array([0.0, 0.0, pose.height / 2])
    uv, _ = camera.project(np.array([p0, p0 + 0.02 * z]))
    d = uv[1] - uv[0]
    n = float(np.linalg.norm(d))
    return (float(d[0] / n), float(d[1] / n)) if n > 1.0 else (0.0, 0.0)


# --- files -------------------------------------------------------------------------------------
def camera_record(camera) -> dict[str, Any]:
    return {
        "width": camera.width,
        "height": camera.height,
        "fx": camera.fx,
        "fy": camera.fy,
        "cx": camera.cx,
        "cy": camera.cy,
        "T_world_cam": np.asarray(camera.T_world_cam).tolist(),
    }


def camera_from_record(rec: dict[str, Any]):
    from perception.camera import CameraModel

    return CameraModel(
        rec["width"], rec["height"], rec["fx"], rec["fy"], rec["cx"], rec["cy"], np.asarray(rec["T_world_cam"])
    )


def save_sample(sample: Sample, out: Path) -> None:
    """Write one frame's PNGs and JSON into ``out``."""
    stem = out / f"{sample.index:06d}"
    cv2.imwrite(str(stem) + ".png", cv2.cvtColor(sample.rgb, cv2.COLOR_RGB2BGR))
    d = np.nan_to_num(sample.depth / DEPTH_SCALE, nan=0.0)
    cv2.imwrite(str(stem) + "_depth.png", np.clip(np.rint(d), 0, 65535).astype(np.uint16))
    if sample.segmentation is not None:
        # instance masks: 1 + the block's index in ``blocks``, 0 elsewhere (table, robot, patches)
        inst = np.zeros(sample.segmentation.shape, np.uint8)
        for k, b in enumerate(sample.blocks[:254]):
            inst[sample.segmentation == b.body] = k + 1
        cv2.imwrite(str(stem) + "_seg.png", inst)
    rec = {
        "index": sample.index,
        "seed": sample.seed,
        "table_z": sample.table_z,
        "camera": camera_record(sample.camera),
        "blocks": [dataclasses.asdict(b) for b in sample.blocks],
    }
    (Path(str(stem) + ".json")).write_text(json.dumps(rec))


def load_sample(json_path: Path) -> Sample:
    """Read a frame written by :func:`save_sample`."""
    rec = json.loads(Path(json_path).read_text())
    stem = str(json_path)[: -len(".json")]
    bgr = cv2.imread(stem + ".png", cv2.IMREAD_COLOR)
    draw = cv2.imread(stem + "_depth.png", cv2.IMREAD_UNCHANGED)
    if bgr is None or draw is None:
        raise MegapickError(f"frame {stem}: image files missing or unreadable")
    depth = draw.astype(np.float32) * DEPTH_SCALE
    depth[draw == 0] = np.nan
    inst = cv2.imread(stem + "_seg.png", cv2.IMREAD_UNCHANGED) if Path(stem + "_seg.png").is_file() else None
    blocks = []
    for b in rec["blocks"]:
        b = dict(b)
        b["box"] = tuple(b["box"]) if b["box"] is not None else None
        for k in ("position", "center", "color"):
            b[k] = tuple(b[k])
        blocks.append(BlockLabel(**b))
    seg = None
    if inst is not None:  # back to body ids (-1 elsewhere), as the generator gives it
        ids = np.array([-1] + [b.body for b in blocks] + [-1] * (255 - len(blocks)), np.int32)
        seg = ids[inst]
    return Sample(
        cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
        depth,
        camera_from_record(rec["camera"]),
        rec["table_z"],
        blocks,
        rec["index"],
        rec["seed"],
        seg,
    )


def dataset_files(root: Path) -> list[Path]:
    """The frame JSON files of a dataset folder, in index order."""
    root = Path(root)
    if not root.is_dir():
        raise MegapickError(f"dataset folder not found: {root}")
    files = sorted(f for f in root.glob("[0-9]*.json"))
    if not files:
        raise MegapickError(f"no frames (NNNNNN.json) in {root}")
    return files


def generate(
    n: int,
    out: Path,
    seed: int,
    config: DatasetConfig | None = None,
    start: int = 0,
    on_frame: Callable[[int], None] | None = None,
) -> Path:
    """Generate ``n`` frames (indices ``start .. start + n - 1``) into ``out``.

    Raises:
        MegapickError: ``out`` is inside the git repository and not ignored, or ``n`` < 1.
    """
    if n < 1:
        raise MegapickError(f"--n must be at least 1, got {n}")
    out = Path(out)
    _refuse_tracked(out)
    out.mkdir(parents=True, exist_ok=True)
    config = config or DatasetConfig()
    (out / "index.json").write_text(
        json.dumps({"seed": seed, "start": start, "n": n, "config": dataclasses.asdict(config), "classes": CLASS_NAMES})
    )
    with Generator(seed, config) as gen:
        for i in range(start, start + n):
            save_sample(gen.frame(i), out)
            if on_frame is not None:
                on_frame(i)
    return out


def iter_samples(seed: int, n: int, config: DatasetConfig | None = None, start: int = 0) -> Iterator[Sample]:
    """Generate frames in memory (for tests and benchmarks)."""
    with Generator(seed, config) as gen:
        for i in range(start, start + n):
            yield gen.frame(i)


def _refuse_tracked(out: Path) -> None:
    """Datasets are never committed: refuse a folder inside the repository unless git ignores it."""
    import subprocess

    repo = Path(__file__).resolve().parents[2]
    try:
        out.resolve().relative_to(repo)
    except ValueError:
        return
    r = subprocess.run(
        ["git", "-C", str(repo), "check-ignore", "-q", str(out.resolve())], capture_output=True, check=False
    )
    if r.returncode != 0:
        raise MegapickError(f"dataset folder {out} is inside the repository and not ignored by git: use another folder")


def label_edges(box: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """A label box (inclusive pixel indices) as continuous pixel edges (u0, v0, u1 + 1, v1 + 1)."""
    return (box[0], box[1], box[2] + 1.0, box[3] + 1.0)


def train_frame(sample: Sample, config: Any):
    """A ``perception.detector.TrainFrame`` of a sample at the detector config's input scale."""
    from perception.detector import TrainFrame, height_map, prepare_input
    from perception.pose import FACE_GROUPS, face_group

    height = height_map(sample.depth, sample.camera, sample.table_z) if config.use_depth else None
    x = prepare_input(sample.rgb, height, config).astype(np.float16)
    s = config.input_scale
    keep = [b for b in sample.blocks if b.box is not None and b.cls in config.classes]
    boxes = np.array([label_edges(b.box) for b in keep], np.float32).reshape(-1, 4) * s
    return TrainFrame(
        x=x,
        boxes=boxes,
        classes=np.array([config.classes.index(b.cls) for b in keep], np.int64),
        faces=np.array([FACE_GROUPS.index(face_group(b.resting)) for b in keep], np.int64),
        visible=np.array([b.visible_fraction for b in keep], np.float32),
    )
