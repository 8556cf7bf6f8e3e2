"""Pose estimation on synthetic depth images of boxes on a table (analytic ray casting, known poses)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from perception.camera import CameraModel
from perception.errors import PerceptionError
from perception.pose import (
    FACE_GROUPS,
    PoseEstimator,
    default_rest_rotation,
    default_rest_shapes,
    rest_shape_from_rotation,
    yaw_error,
)

TABLE_Z = 0.87
CAM_POS = np.array([-0.40, 0.59, 1.40])
CAM_ROT = np.array([[0.0, -0.4995, 0.8663], [-1.0, 0.0, 0.0], [0.0, -0.8663, -0.4995]])
DIMS = {
    "X1-Y1-Z2": (0.031, 0.031, 0.057),
    "X1-Y2-Z1": (0.031, 0.063, 0.038),
    "X1-Y2-Z2": (0.031, 0.063, 0.057),
    "X1-Y4-Z2": (0.031, 0.127, 0.057),
    "X2-Y2-Z2": (0.063, 0.063, 0.057),
}
NAMES = list(DIMS)


@dataclass
class FakeDetection:
    box: tuple[float, float, float, float]
    cls: str
    score: float
    class_probs: np.ndarray
    face_probs: np.ndarray


def camera() -> CameraModel:
    full = CameraModel.from_fov(1920, 1080, 1.7633, CameraModel.pose(CAM_POS, CAM_ROT))
    return full.crop(640, 380, 1760, 900)


def box_pose(cls: str, x: float, y: float, yaw: float, rest: str) -> tuple[np.ndarray, np.ndarray]:
    """Block origin (3,) and world <- block rotation (3, 3), resting on the table."""
    dims = DIMS[cls]
    R_rest = default_rest_rotation(rest)
    shape = rest_shape_from_rotation(rest, dims, R_rest)
    c, s = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    off = Rz @ np.asarray(shape.origin_offset)
    return np.array([x, y, TABLE_Z]) + off, Rz @ R_rest


def render_depth(cam: CameraModel, blocks, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Z-depth image (H, W) of the table plane and oriented boxes, by ray casting; Gaussian noise."""
    uv = cam.pixel_grid().reshape(-1, 2)
    rc = cam.rays(uv)  # optical frame, z = 1
    R, t = cam.T_world_cam[:3, :3], cam.T_world_cam[:3, 3]
    d = rc @ R.T  # world direction per unit z-depth
    lam = (TABLE_Z - t[2]) / d[:, 2]
    lam[lam <= 0] = np.inf
    for cls, origin, Rb in blocks:
        X, Y, Z = DIMS[cls]
        o = (t - origin) @ Rb  # camera centre in the block frame
        db = d @ Rb
        lo = np.array([-X / 2, -Y / 2, 0.0])
        hi = np.array([X / 2, Y / 2, Z])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - o) / db
            t2 = (hi - o) / db
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmin > 0)
        lam = np.where(hit & (tmin < lam), tmin, lam)
    depth = lam.reshape(cam.height, cam.width)
    depth = depth + rng.normal(0.0, sigma, depth.shape)
    depth[~np.isfinite(depth)] = np.nan
    return depth


def detection_for(cam: CameraModel, cls: str, origin: np.ndarray, Rb: np.ndarray, rest_group: str) -> FakeDetection:
    X, Y, Z = DIMS[cls]
    corners = np.array([[sx * X / 2, sy * Y / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0, Z)])
    uv, _ = cam.project(corners @ Rb.T + origin)
    box = (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max())
    probs = np.full(len(NAMES), 0.01)
    probs[NAMES.index(cls)] = 0.9
    faces = np.full(3, 0.05)
    faces[FACE_GROUPS.index(rest_group)] = 0.9
    return FakeDetection(box, cls, 0.9, probs, faces)


@pytest.fixture(scope="module")
def estimator() -> PoseEstimator:
    return PoseEstimator(default_rest_shapes(DIMS))


@pytest.mark.parametrize(
    ("cls", "x", "y", "yaw", "rest"),
    [
        ("X1-Y2-Z2", 0.45, 0.55, 0.6, "upright"),
        ("X1-Y4-Z2", 0.70, 0.40, -1.1, "upright"),
        ("X2-Y2-Z2", 0.30, 0.65, 0.3, "upright"),
        ("X1-Y2-Z1", 0.85, 0.30, 2.0, "upright"),
        ("X1-Y2-Z2", 0.55, 0.35, 0.9, "side_x_pos"),
        ("X1-Y4-Z2", 0.25, 0.50, -0.4, "upside_down"),
    ],
)
def test_known_pose_recovered(estimator: PoseEstimator, cls: str, x: float, y: float, yaw: float, rest: str) -> None:
    rng = np.random.default_rng(7)
    cam = camera()
    origin, Rb = box_pose(cls, x, y, yaw, rest)
    depth = render_depth(cam, [(cls, origin, Rb)], 0.007, rng)
    det = detection_for(cam, cls, origin, Rb, "side" if rest.startswith("side") else rest)
    out = estimator.estimate([det], cam.point_cloud(depth), cam, TABLE_Z, NAMES)
    assert len(out) == 1 and out[0].ok, out
    r = out[0]
    assert r.cls == cls
    assert r.resting == rest
    shape = rest_shape_from_rotation(rest, DIMS[cls], default_rest_rotation(rest))
    period = math.pi / 2 if abs(shape.footprint[0] - shape.footprint[1]) < 1e-3 else math.pi
    assert np.linalg.norm(r.center[:2] - [x, y]) < 0.003
    assert math.degrees(yaw_error(r.yaw, yaw, period)) < 2.0
    if rest != "side_x_pos":  # a side-lying block's origin depends on which way its studs point
        assert np.linalg.norm(r.position - origin) < 0.003


def test_class_corrected_by_height(estimator: PoseEstimator) -> None:
    """The detector says X1-Y2-Z2, the depth shows a 38 mm block: the class becomes X1-Y2-Z1."""
    rng = np.random.default_rng(3)
    cam = camera()
    origin, Rb = box_pose("X1-Y2-Z1", 0.5, 0.5, 0.2, "upright")
    depth = render_depth(cam, [("X1-Y2-Z1", origin, Rb)], 0.007, rng)
    det = detection_for(cam, "X1-Y2-Z1", origin, Rb, "upright")
    probs = np.full(len(NAMES), 0.01)
    probs[NAMES.index("X1-Y2-Z2")] = 0.6
    probs[NAMES.index("X1-Y2-Z1")] = 0.3
    det = FakeDetection(det.box, "X1-Y2-Z2", 0.6, probs, det.face_probs)
    (r,) = estimator.estimate([det], cam.point_cloud(depth), cam, TABLE_Z, NAMES)
    assert r.cls == "X1-Y2-Z1"
    assert r.detector_cls == "X1-Y2-Z2"


def test_touching_blocks_separated_and_duplicates_merged(estimator: PoseEstimator) -> None:
    rng = np.random.default_rng(5)
    cam = camera()
    a = box_pose("X1-Y2-Z2", 0.50, 0.50, 0.0, "upright")
    b = box_pose("X1-Y2-Z2", 0.50, 0.5315, 0.0, "upright")  # side by side, 0.5 mm apart
    depth = render_depth(cam, [("X1-Y2-Z2", *a), ("X1-Y2-Z2", *b)], 0.007, rng)
    da = detection_for(cam, "X1-Y2-Z2", *a, "upright")
    db = detection_for(cam, "X1-Y2-Z2", *b, "upright")
    dup = FakeDetection(tuple(np.asarray(da.box) + 1.0), da.cls, 0.5, da.class_probs, da.face_probs)
    out = [r for r in estimator.estimate([da, db, dup], cam.point_cloud(depth), cam, TABLE_Z, NAMES) if r.ok]
    assert len(out) == 2
    ys = sorted(r.center[1] for r in out)
    assert abs(ys[0] - 0.50) < 0.004 and abs(ys[1] - 0.5315) < 0.004


def test_empty_box_gives_no_pose(estimator: PoseEstimator) -> None:
    rng = np.random.default_rng(1)
    cam = camera()
    depth = render_depth(cam, [], 0.007, rng)
    det = FakeDetection((500.0, 200.0, 530.0, 230.0), "X1-Y2-Z2", 0.9, np.full(len(NAMES), 0.2), np.ones(3) / 3)
    (r,) = estimator.estimate([det], cam.point_cloud(depth), cam, TABLE_Z, NAMES)
    assert not r.ok and r.status.value == "too_few_points"


def test_misuse_raises() -> None:
    with pytest.raises(PerceptionError, match="class_shapes"):
        PoseEstimator({})
    with pytest.raises(PerceptionError, match="dims"):
        default_rest_shapes({"bad": (0.03, -0.01, 0.05)})
    with pytest.raises(PerceptionError, match="resting pose"):
        default_rest_rotation("sideways")
    est = PoseEstimator(default_rest_shapes(DIMS))
    with pytest.raises(PerceptionError, match="cloud"):
        est.estimate([], np.zeros((10, 10)), camera(), TABLE_Z)


@dataclass
class StudDetection(FakeDetection):
    up_dir: np.ndarray | None = None


def test_stud_direction_decides_which_way_a_lying_block_faces(estimator: PoseEstimator) -> None:
    """A plain box lying on a side looks the same both ways round; the predicted image direction of
    its studs picks the side, and the origin (bottom-face centre) follows it."""
    rng = np.random.default_rng(11)
    cam = camera()
    origin, Rb = box_pose("X1-Y2-Z2", 0.55, 0.45, 0.4, "side_x_pos")
    depth = render_depth(cam, [("X1-Y2-Z2", origin, Rb)], 0.007, rng)
    det = detection_for(cam, "X1-Y2-Z2", origin, Rb, "side")
    centre = np.array([0.55, 0.45, TABLE_Z])  # box_pose puts the footprint's centre here
    p0 = centre + np.array([0.0, 0.0, 0.031 / 2])
    uv, _ = cam.project(np.array([p0, p0 + 0.02 * Rb[:, 2]]))
    up = (uv[1] - uv[0]) / np.linalg.norm(uv[1] - uv[0])
    cloud = cam.point_cloud(depth)
    for sign in (1.0, -1.0):
        d = StudDetection(det.box, det.cls, det.score, det.class_probs, det.face_probs, sign * up)
        (r,) = estimator.estimate([d], cloud, cam, TABLE_Z, NAMES)
        assert r.ok and r.resting.startswith("side_x")
        assert np.linalg.norm(r.center[:2] - centre[:2]) < 0.003
        if sign > 0:
            assert np.linalg.norm(r.position - origin) < 0.003, (r.resting, r.position, origin)
        else:  # the mirror image: the origin on the other side of the box centre
            mirror = 2 * centre - origin
            assert np.linalg.norm(r.position[:2] - mirror[:2]) < 0.003, (r.resting, r.position, mirror)


@pytest.mark.parametrize("scan", [12, 0])
def test_yaw_scan_recovers_from_a_wrong_long_axis(monkeypatch: pytest.MonkeyPatch, scan: int) -> None:
    """When the measured long axis is far off (as for a partly hidden block), the yaw scan puts a start
    near the block's yaw. With a search budget too short to turn that far (3 rounds of at most 6 deg),
    the fit without the scan stays wrong (the case that must fail)."""
    from perception.pose import PoseConfig

    est = PoseEstimator(default_rest_shapes(DIMS), PoseConfig(yaw_scan=scan, refine_iters=3))
    real = PoseEstimator._footprint

    def skewed(self, pts, camera):
        centre, axes, ext, zc = real(self, pts, camera)
        c, s = math.cos(math.radians(90)), math.sin(math.radians(90))
        return centre, np.array([[c, -s], [s, c]]) @ axes, ext, zc

    monkeypatch.setattr(PoseEstimator, "_footprint", skewed)
    rng = np.random.default_rng(13)
    cam = camera()
    origin, Rb = box_pose("X1-Y4-Z2", 0.5, 0.45, 0.3, "upright")
    depth = render_depth(cam, [("X1-Y4-Z2", origin, Rb)], 0.007, rng)
    det = detection_for(cam, "X1-Y4-Z2", origin, Rb, "upright")
    (r,) = est.estimate([det], cam.point_cloud(depth), cam, TABLE_Z, NAMES)
    good = math.degrees(yaw_error(r.yaw, 0.3, math.pi)) < 2.0 and np.linalg.norm(r.center[:2] - [0.5, 0.45]) < 0.003
    assert good == (scan > 0), (scan, r.yaw, r.center)


# --- the silhouette fit's internals -----------------------------------------------------------------


def _fit_setup(yaw_true: float = 0.4) -> tuple:
    """A 2-piece model (a box and a narrower top block) on the table, the camera tuple of the fit, a
    pixel sub-grid around it and its mask at the true pose (x, y, yaw) = (0.5, 0.5, yaw_true)."""
    from perception.pose.silhouette import _Silhouette

    cam = camera()
    T = np.asarray(cam.T_world_cam)
    cam_t = (T[:3, :3], T[:3, 3], float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy))
    box = np.array([[sx * 0.0155, sy * 0.0315, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.008, 0.0375)])
    top = np.array([[sx * 0.010, sy * 0.025, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0375, 0.057)])
    pieces = [box + [0, 0, TABLE_Z], top + [0, 0, TABLE_Z]]
    truth = np.array([0.5, 0.5, yaw_true])
    uv, _ = cam.project(np.array([[0.5, 0.5, TABLE_Z]]))
    u, v = np.meshgrid(np.arange(-45, 46, 3) + uv[0, 0], np.arange(-45, 46, 3) + uv[0, 1])
    pix = np.stack([u.ravel(), v.ravel()], axis=1)
    cov_true = _reference_coverage(cam, pieces, pix, truth, 3.0)
    obs = (cov_true > 0.5).astype(float)
    return _Silhouette(pieces, pix, obs, cam_t, ramp=3.0), cam, pieces, pix, obs, truth


def _reference_coverage(cam: CameraModel, pieces, pix: np.ndarray, pose: np.ndarray, ramp: float) -> np.ndarray:
    """Soft coverage of the pixels by the model at ``pose``, straight from the definition: OpenCV's hull
    of every piece's projected vertices, signed distance to its nearest edge line, linear ramp, union."""
    import cv2

    c, s = math.cos(pose[2]), math.sin(pose[2])
    cov = np.zeros(len(pix))
    for v in pieces:
        w = np.column_stack([c * v[:, 0] - s * v[:, 1] + pose[0], s * v[:, 0] + c * v[:, 1] + pose[1], v[:, 2]])
        uv, _ = cam.project(w)
        hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2).astype(float)
        centre = hull.mean(axis=0)
        sd = np.full(len(pix), np.inf)
        for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
            e = b - a
            nrm = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            if (centre - a) @ nrm < 0:
                nrm = -nrm
            sd = np.minimum(sd, (pix - a) @ nrm)
        cov = np.maximum(cov, np.clip(sd / ramp + 0.5, 0.0, 1.0))
    return cov


def _reference_cost(cam, pieces, pix, obs, pose, ramp: float = 3.0) -> float:
    cov = _reference_coverage(cam, pieces, pix, pose, ramp)
    inter = np.minimum(cov, obs).sum()
    return -inter / (inter + (cov.sum() - inter) + (obs.sum() - inter))


def test_silhouette_cost_matches_the_definition() -> None:
    """The batched soft-IoU cost equals a direct evaluation (per pose, per piece, per edge) to float32
    precision, for poses around the truth and far from it."""
    sil, cam, pieces, pix, obs, truth = _fit_setup()
    rng = np.random.default_rng(3)
    P = truth + rng.normal(0.0, 1.0, (12, 3)) * [0.006, 0.006, 0.4]
    cost, order, z = sil.cost(P)
    ref = np.array([_reference_cost(cam, pieces, pix, obs, p) for p in P])
    assert np.abs(cost - ref).max() < 2e-5, np.abs(cost - ref).max()
    assert cost.min() >= -1.0 and cost.max() <= 0.0
    # the projected vertices are the camera's
    w = pieces[0][0] + [truth[0], truth[1], 0.0]
    uv, _ = cam.project(w[None])
    z0 = sil.project(np.array([[truth[0], truth[1], 0.0]]))[0, 0] + sil.origin[0] + 1j * sil.origin[1]
    assert abs(z0 - (uv[0, 0] + 1j * uv[0, 1])) < 1e-6


def test_reused_hull_order_checked() -> None:
    """A hull order is kept for a pose moved a little (and then gives the exact cost); for a pose turned
    by 90 deg it no longer outlines the model, which ``still_hull`` reports (the case that must fail),
    and the cost found with it is wrong."""
    sil, *_ = _fit_setup()
    P = np.array([[0.5, 0.5, 0.4]])
    _, order, _ = sil.cost(P)
    near = P + [0.0005, -0.0005, 0.01]
    c_reused, _, z_near = sil.cost(near, order)
    c_fresh, _, _ = sil.cost(near)
    assert sil.still_hull(z_near, order).all()
    assert abs(c_reused[0] - c_fresh[0]) < 1e-9
    far = P + [0.0, 0.0, math.pi / 2]
    c_stale, _, z_far = sil.cost(far, order)
    c_exact, _, _ = sil.cost(far)
    assert not sil.still_hull(z_far, order).any()
    assert abs(c_stale[0] - c_exact[0]) > 1e-3


def test_pattern_search_converges_and_reports_exact_costs() -> None:
    """From starts a few mm and degrees off, the search finds the true pose (the mask is the model's own
    silhouette), never ends worse than it started and returns the exact cost at its result."""
    from perception.pose.pattern_search import _pattern_search

    sil, _, _, _, _, truth = _fit_setup()
    P0 = truth + np.array([[0.006, -0.004, 0.15], [-0.005, 0.003, -0.1], [0.0, 0.0, 0.0]])
    start, _, _ = sil.cost(P0)
    P, cost = _pattern_search(P0, sil, 40)
    exact, _, _ = sil.cost(P)
    assert np.abs(cost - exact).max() < 1e-9
    assert (cost <= start + 1e-12).all()
    assert np.abs(P[:, :2] - truth[:2]).max() < 0.001
    assert np.abs(P[:, 2] - truth[2]).max() < math.radians(1.5)
    # with no rounds it stays where it started (the case that must fail to converge)
    P_none, _ = _pattern_search(P0[:1], sil, 0)
    assert np.allclose(P_none, P0[:1])


def test_percentile_matches_numpy() -> None:
    """The partial-sort percentile and median give numpy's values exactly."""
    from perception.pose.order_statistics import _median, _percentile

    rng = np.random.default_rng(2)
    for n in (1, 2, 5, 64, 1001):
        a = rng.normal(size=(n, 2))
        for q in (0.0, 3.0, 50.0, 93.0, 97.0, 100.0):
            assert np.array_equal(_percentile(a, q), np.percentile(a, q, axis=0))
        assert np.array_equal(_median(a), np.median(a, axis=0)) and np.array_equal(_median(a[:, 1]), np.median(a[:, 1]))
        lo, hi = _percentile(a, (3.0, 97.0))
        assert np.array_equal(lo, np.percentile(a, 3.0, axis=0)) and np.array_equal(hi, np.percentile(a, 97.0, axis=0))


def test_pixel_ownership_nearest_box_centre(estimator: PoseEstimator) -> None:
    """Each pixel of overlapping boxes belongs to the detection whose box centre is nearest (normalised by
    box size); a tie goes to the earlier detection: the same as painting the boxes in order."""
    H, W = 120, 160
    boxes = [(20.0, 20.0, 80.0, 70.0), (60.0, 40.0, 120.0, 100.0), (20.0, 20.0, 80.0, 70.0)]
    boxes.append((150.0, 110.0, 200.0, 150.0))
    dets = [FakeDetection(b, "X1-Y2-Z2", 0.9, np.ones(len(NAMES)), np.ones(3)) for b in boxes]
    regions = estimator._regions(dets, H, W)
    best = np.full((H, W), np.inf)
    owner = np.full((H, W), -1)
    for i, r in enumerate(regions):
        if r is None:
            continue
        u0, v0, u1, v1 = r[:4]
        d = estimator._box_distance(r, u0, v0, u1, v1)
        take = d < best[v0:v1, u0:u1]
        best[v0:v1, u0:u1][take] = d[take]
        owner[v0:v1, u0:u1][take] = i
    for i, r in enumerate(regions):
        u0, v0, u1, v1 = r[:4]
        mine = estimator._owned(i, regions)
        assert np.array_equal(mine, owner[v0:v1, u0:u1] == i), i
    assert not estimator._owned(2, regions).any()  # the duplicate of box 0 loses every tie
    assert regions[3][2] == W and regions[3][3] == H  # clipped to the image


def test_empty_model_covers_nothing() -> None:
    """A model with no piece above the mask's floor covers no pixel: cost 0 and the search stays put."""
    from perception.pose.pattern_search import _pattern_search
    from perception.pose.silhouette import _Silhouette

    cam = camera()
    T = np.asarray(cam.T_world_cam)
    sil = _Silhouette([], np.zeros((5, 2)), np.ones(5), (T[:3, :3], T[:3, 3], cam.fx, cam.fy, cam.cx, cam.cy))
    P0 = np.array([[0.5, 0.5, 0.3]])
    assert np.array_equal(sil.cost(P0)[0], [0.0])
    P, cost = _pattern_search(P0, sil, 10)
    assert np.array_equal(P, P0) and np.array_equal(cost, [0.0])


def _hidden_end_scene(cls: str, hide: bool) -> tuple:
    """An upright block (yaw 0.3) whose +y quarter is behind a patch without depth (``hide``), and a
    detection of its visible part that favours X1-Y2-Z2 over X1-Y4-Z2 (0.55 to 0.35)."""
    rng = np.random.default_rng(21)
    cam = camera()
    origin, Rb = box_pose(cls, 0.55, 0.5, 0.3, "upright")
    depth = render_depth(cam, [(cls, origin, Rb)], 0.004, rng)
    X, Y, Z = DIMS[cls]

    def image_box(y0: float, y1: float) -> np.ndarray:
        corners = np.array([[sx * X / 2, y, z] for sx in (-1, 1) for y in (y0, y1) for z in (0, Z)])
        uv, _ = cam.project(corners @ Rb.T + origin)
        return np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()])

    visible = (-Y / 2, Y / 2 - 0.031) if hide else (-Y / 2, Y / 2)
    if hide:
        u0, v0, u1, v1 = image_box(Y / 2 - 0.031, Y / 2).round().astype(int)
        # the patch: the image box of the hidden quarter
        depth[v0 - 2 : v1 + 3, u0 - 2 : u1 + 3] = np.nan
    box = tuple(float(b) for b in image_box(*visible))
    probs = np.full(len(NAMES), 0.025)
    probs[NAMES.index("X1-Y2-Z2")] = 0.55
    probs[NAMES.index("X1-Y4-Z2")] = 0.35
    faces = np.array([0.9, 0.05, 0.05])
    return cam, depth, FakeDetection(box, "X1-Y2-Z2", 0.8, probs, faces), np.array([0.55, 0.5])


def test_a_block_running_into_an_occluder_may_be_longer_than_it_looks() -> None:
    """Three quarters of a 1x4 in view, the rest behind a patch without depth, and a detector that says
    1x2: with ``size_nats`` the larger hypothesis is fitted too and wins; without it the 1x2 stays.
    A 1x2 in full view with the same detection is not made longer."""
    from perception.pose import PoseConfig

    shapes = default_rest_shapes(DIMS, rests=("upright",))
    cam, depth, det, xy = _hidden_end_scene("X1-Y4-Z2", hide=True)
    on = PoseEstimator(shapes, PoseConfig(size_nats=1.5))
    off = PoseEstimator(shapes, PoseConfig(size_nats=0.0))
    (r,) = on.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth)
    assert r.ok and r.cls == "X1-Y4-Z2" and np.linalg.norm(r.center[:2] - xy) < 0.005, (r.cls, r.center)
    (r0,) = off.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth)
    assert r0.ok and r0.cls != "X1-Y4-Z2"
    cam, depth, det, xy = _hidden_end_scene("X1-Y2-Z2", hide=False)
    (r,) = on.estimate([det], None, cam, TABLE_Z, NAMES, depth=depth)
    assert r.ok and r.cls == "X1-Y2-Z2" and np.linalg.norm(r.center[:2] - xy) < 0.003


def test_a_block_in_front_counts_as_an_occluder(monkeypatch: pytest.MonkeyPatch) -> None:
    """A low 1x4 (38 mm) whose +y quarter is hidden behind a 2x2 (57 mm) standing in front of it (nearer
    the camera), a detection of each, the 1x4's favouring 1x2: with ``front_margin`` the 2x2 counts as
    an occluder and the 1x4 is found; with 0 it does not."""
    from perception.pose import PoseConfig

    monkeypatch.setitem(DIMS, "X1-Y4-Z1", (0.031, 0.127, 0.038))
    names = ["X1-Y2-Z1", "X1-Y4-Z1", "X2-Y2-Z2"]
    dims = {n: DIMS[n] for n in names}
    rng = np.random.default_rng(5)
    cam = camera()
    o4, R4 = box_pose("X1-Y4-Z1", 0.60, 0.50, 0.0, "upright")
    # the 2x2 touching the 1x4's near side (smaller x), over its last 32 mm in +y
    o2, R2 = box_pose("X2-Y2-Z2", 0.60 - 0.0155 - 0.0315 - 0.001, 0.5635 - 0.032 + 0.0315, 0.0, "upright")
    depth = render_depth(cam, [("X1-Y4-Z1", o4, R4), ("X2-Y2-Z2", o2, R2)], 0.003, rng)
    f = detection_for(cam, "X2-Y2-Z2", o2, R2, "upright")
    front = FakeDetection(f.box, "X2-Y2-Z2", 0.9, np.array([0.05, 0.05, 0.9]), f.face_probs)
    X, Y, Z = DIMS["X1-Y4-Z1"]
    corners = np.array([[sx * X / 2, y, z] for sx in (-1, 1) for y in (-Y / 2, Y / 2 - 0.032) for z in (0, Z)])
    uv, _ = cam.project(corners @ R4.T + o4)
    box = (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max())  # the visible part's
    det = FakeDetection(box, "X1-Y2-Z1", 0.8, np.array([0.55, 0.35, 0.1]), np.array([0.9, 0.05, 0.05]))
    shapes = default_rest_shapes(dims, rests=("upright",))
    results = {}
    for margin in (0.02, 0.0):
        est = PoseEstimator(shapes, PoseConfig(front_margin=margin))
        out = est.estimate([front, det], None, cam, TABLE_Z, names, depth=depth)
        results[margin] = {r.cls: r for r in out if r.ok}
    assert {"X2-Y2-Z2", "X1-Y4-Z1"} <= set(results[0.02]), sorted(results[0.02])
    r = results[0.02]["X1-Y4-Z1"]
    assert np.linalg.norm(r.center[:2] - [0.60, 0.50]) < 0.005, r.center
    assert "X1-Y4-Z1" not in results[0.0] and "X1-Y2-Z1" in results[0.0], sorted(results[0.0])


@pytest.mark.parametrize("turn", [0, 1, 2, 3])
def test_an_asymmetric_square_block_is_fitted_from_every_quarter_turn(turn: int) -> None:
    """A square block with its studs on one half (a 2x2 fillet) looks different after every quarter
    turn. Whichever way the measured (square, so arbitrary) long axis points, the fit starts from all
    four turns and ends on the right one (within 10 deg; on this rasterised mask the silhouette's best
    yaw is 5 deg off). Without the quarter-turn starts, turns 1 and 3 end a quarter turn off."""
    import cv2

    from perception.pose import PoseConfig, RestShape

    body = np.array([[sx * 0.0315, sy * 0.0315, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, 0.0375)])
    studs = np.array([[sx * 0.028, y, z] for sx in (-1, 1) for y in (0.002, 0.028) for z in (0.0375, 0.057)])
    shape = RestShape("upright", (0.063, 0.063), 0.057, (0.0, 0.0, 0.0), (body, studs))
    est = PoseEstimator({"X2-Y2-Z2-FILLET": (shape,)}, PoseConfig(yaw_scan=0))
    cam = camera()
    yaw_true, xy = 0.5, np.array([0.5, 0.5])
    c, s = math.cos(yaw_true), math.sin(yaw_true)
    mask = np.zeros((cam.height, cam.width), np.uint8)
    for piece in (body, studs):  # the pixels above the table margin (8 mm), as the fit sees them
        world = piece[:, :2] @ np.array([[c, s], [-s, c]]) + xy
        uv, _ = cam.project(np.column_stack([world, np.maximum(piece[:, 2], 0.008) + TABLE_Z]))
        cv2.fillConvexPoly(mask, cv2.convexHull(np.round(uv * 16).astype(np.int32)), 1, shift=4)
    vv, uu = np.nonzero(mask)
    u0, v0, u1, v1 = uu.min() - 6, vv.min() - 6, uu.max() + 7, vv.max() + 7
    win = mask[v0:v1, u0:u1].astype(bool)
    long_yaw = yaw_true + turn * math.pi / 2 + math.radians(1.0)  # the measured axis: any of four
    _, fxy, fyaw, iou, _ = est._refine(
        win, np.zeros_like(win), (u0, v0), xy, long_yaw, [shape], cam, TABLE_Z
    )  # fmt: skip
    assert math.degrees(yaw_error(fyaw, yaw_true, 2 * math.pi)) < 10.0, (turn, math.degrees(fyaw))
    assert np.linalg.norm(fxy - xy) < 0.002 and iou > 0.85


def test_a_footprint_lying_on_another_is_overlapped(estimator: PoseEstimator) -> None:
    """Two blocks on the table cannot share it: a 1x2 fitted inside a 1x4's footprint is overlapped by it;
    a 1x2 touching it side by side (2 mm into it, a fit's error) is not, nor one far away."""
    from perception.pose import PoseResult, PoseStatus

    def result(cls: str, x: float, y: float, yaw: float) -> PoseResult:
        return PoseResult(PoseStatus.OK, cls, cls, 0.9, center=np.array([x, y, TABLE_Z]), yaw=yaw, resting="upright")

    long = result("X1-Y4-Z2", 0.5, 0.5, 0.3)
    c, s = math.cos(0.3), math.sin(0.3)
    inside = result("X1-Y2-Z2", 0.5 + 0.03 * -s, 0.5 + 0.03 * c, 0.3)  # along the 1x4's long (y) axis
    beside = result("X1-Y2-Z2", 0.5 + 0.029 * c, 0.5 + 0.029 * s, 0.3)  # 31 mm wide each: 2 mm overlap
    far = result("X1-Y2-Z2", 0.8, 0.2, 0.0)
    assert estimator.overlapped(inside, [long], 0.25)
    assert not estimator.overlapped(beside, [long], 0.25)
    assert not estimator.overlapped(far, [long], 0.25)
    assert not estimator.overlapped(long, [long], 0.25)  # a result does not overlap itself
    poly = estimator.footprint_polygon(long)
    assert np.allclose(np.linalg.norm(poly[1] - poly[0]), 0.031) and np.allclose(
        np.linalg.norm(poly[2] - poly[1]), 0.127
    )
