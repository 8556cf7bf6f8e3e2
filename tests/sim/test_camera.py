"""Camera geometry (perception.camera) and the rendered RGB-D camera (megapick.sim.camera)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p
import pytest

from megapick.errors import MegapickError
from megapick.model import workcell
from megapick.model.scenario import CameraSpec
from megapick.sim.camera import SimCamera, default_spec, depth_edges, resolve_region, sensor_model
from megapick.sim.cell import Cell
from perception.camera import CameraModel
from perception.errors import PerceptionError

SPHERE_CENTER = np.array([0.42, 0.62, 0.95])
SPHERE_RADIUS = 0.012
# points on the free table top (no block, robot or sphere in front of them)
TABLE_POINTS = np.array(
    [[0.15, 0.30, 0.87], [0.30, 0.70, 0.87], [0.55, 0.25, 0.87], [0.85, 0.70, 0.87], [0.95, 0.3, 0.87]]
)


def reference_camera() -> CameraModel:
    T = CameraModel.pose(np.array(workcell.CAMERA_POSITION), np.array(workcell.CAMERA_ROTATION))
    return CameraModel.from_fov(1920, 1080, workcell.CAMERA_HFOV, T)


# --- pure geometry ------------------------------------------------------------------------------
def test_reference_intrinsics_match_the_workcell_facts():
    cam = reference_camera()
    assert cam.fx == pytest.approx(790.0, abs=2.0)  # workcell.md: fx about 790 px
    assert cam.hfov == pytest.approx(workcell.CAMERA_HFOV, abs=1e-9)
    # the optical axis meets the table near (0.52, 0.59, 0.87)
    axis = cam.T_world_cam[:3, 2]
    s = (0.87 - cam.position[2]) / axis[2]
    np.testing.assert_allclose(cam.position + s * axis, [0.52, 0.59, 0.87], atol=0.01)


def test_project_backproject_round_trip():
    cam = reference_camera()
    rng = np.random.default_rng(1)
    pts = rng.uniform([0, 0, 0.87], [1, 0.8, 1.1], size=(200, 3))
    uv, z = cam.project(pts)
    assert np.all(z > 0)
    np.testing.assert_allclose(cam.backproject(uv, z), pts, atol=1e-9)


def test_point_cloud_matches_backproject_and_keeps_nan():
    cam = reference_camera().crop(600, 300, 700, 380)
    rng = np.random.default_rng(2)
    depth = rng.uniform(0.6, 1.5, size=(cam.height, cam.width))
    depth[5, 7] = np.nan
    depth[6, 8] = 0.0
    pc = cam.point_cloud(depth)
    assert pc.shape == (cam.height, cam.width, 3)
    assert np.isnan(pc[5, 7]).all() and np.isnan(pc[6, 8]).all()
    v, u = 40, 33
    np.testing.assert_allclose(pc[v, u], cam.backproject(np.array([[u, v]]), np.array([depth[v, u]]))[0], atol=1e-12)


def test_crop_pixel_is_full_pixel_minus_offset():
    cam = reference_camera()
    crop = cam.crop(650, 340, 1800, 880)
    pts = np.array([[0.3, 0.4, 0.87], [0.9, 0.1, 0.9], [0.05, 0.75, 0.88]])
    uv_full, z_full = cam.project(pts)
    uv_crop, z_crop = crop.project(pts)
    np.testing.assert_allclose(uv_crop, uv_full - [650, 340], atol=1e-9)
    np.testing.assert_allclose(z_crop, z_full)


def test_scaled_camera_halves_pixels():
    cam = reference_camera()
    half = cam.scaled(0.5)
    assert (half.width, half.height) == (960, 540)
    pts = np.array([[0.5, 0.4, 0.87]])
    np.testing.assert_allclose(half.project(pts)[0] + 0.5, (cam.project(pts)[0] + 0.5) / 2, atol=1e-9)


def test_points_behind_the_camera_do_not_project():
    cam = reference_camera()
    uv, z = cam.project(np.array([[-1.0, 0.59, 1.6]]))  # behind the camera (it looks along +x)
    assert z[0] < 0 and np.isnan(uv).all()


def test_misuse_raises_perception_error():
    cam = reference_camera()
    with pytest.raises(PerceptionError, match="crop"):
        cam.crop(100, 100, 2000, 200)
    with pytest.raises(PerceptionError, match="shape"):
        cam.project(np.zeros((4, 2)))
    with pytest.raises(PerceptionError, match="depth"):
        cam.point_cloud(np.zeros((10, 10)))
    with pytest.raises(PerceptionError, match="rotation"):
        CameraModel(10, 10, 5.0, 5.0, 4.5, 4.5, np.diag([1.0, 1.0, 2.0, 1.0]))


def test_default_region_holds_the_table_and_is_a_fraction_of_the_sensor():
    full = reference_camera()
    spec = default_spec()
    u0, v0, u1, v1 = resolve_region(spec, sensor_model(spec))
    crop = full.crop(u0, v0, u1, v1)
    lo, hi = workcell.TABLE.lower, workcell.TABLE.upper
    corners = np.array([[x, y, 0.87 + dz] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for dz in (0.0, 0.057)])
    assert crop.in_image(crop.project(corners)[0]).all()
    assert (u1 - u0) * (v1 - v0) < 0.4 * 1920 * 1080


def test_region_outside_the_sensor_is_an_error():
    spec = dataclasses.replace(CameraSpec(), region=(0, 0, 3000, 100))
    with pytest.raises(MegapickError, match="region"):
        resolve_region(spec, sensor_model(spec))


# --- rendered ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cell():
    c = Cell()
    col = p.createCollisionShape(p.GEOM_SPHERE, radius=SPHERE_RADIUS, physicsClientId=c.client)
    vis = p.createVisualShape(p.GEOM_SPHERE, radius=SPHERE_RADIUS, rgbaColor=[1, 0, 0, 1], physicsClientId=c.client)
    c.sphere = p.createMultiBody(0, col, vis, basePosition=SPHERE_CENTER.tolist(), physicsClientId=c.client)
    yield c
    c.close()


@pytest.fixture(scope="module")
def clean(cell):
    return cell.capture(noise=False)


def test_frame_shapes_and_types(clean, cell):
    m = cell.camera.model
    assert clean.rgb.shape == (m.height, m.width, 3) and clean.rgb.dtype == np.uint8
    assert clean.depth.shape == (m.height, m.width) and clean.depth.dtype == np.float32
    assert clean.segmentation.dtype == np.int32
    assert clean.region == cell.camera.region
    assert clean.renderer in ("egl", "tiny")
    ids = set(np.unique(clean.segmentation).tolist())
    assert {cell.statics["table"], cell.sphere} <= ids
    assert cell.statics["camera"] not in ids  # the camera's own housing is behind its near plane


def test_sphere_projects_where_it_is_rendered(clean, cell):
    mask = clean.segmentation == cell.sphere
    assert mask.sum() > 50
    v, u = np.nonzero(mask)
    centroid = np.array([u.mean(), v.mean()])
    uv, _ = clean.camera.project(SPHERE_CENTER)
    assert np.linalg.norm(centroid - uv[0]) < 1.0  # px
    # the depth at the centre pixel lies on the sphere's surface
    pc = clean.camera.point_cloud(clean.depth)
    pt = pc[round(uv[0, 1]), round(uv[0, 0])]
    assert abs(np.linalg.norm(pt - SPHERE_CENTER) - SPHERE_RADIUS) < 0.002


def depth_at(depth: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """z-depth at sub-pixel positions (k, 2): bilinear in 1/z, which is exact on a plane."""
    u0 = np.floor(uv[:, 0]).astype(int)
    v0 = np.floor(uv[:, 1]).astype(int)
    a, b = uv[:, 0] - u0, uv[:, 1] - v0
    inv = 1.0 / depth.astype(float)
    w = (
        (1 - a) * (1 - b) * inv[v0, u0]
        + a * (1 - b) * inv[v0, u0 + 1]
        + (1 - a) * b * inv[v0 + 1, u0]
        + a * b * inv[v0 + 1, u0 + 1]
    )
    return 1.0 / w


def test_known_table_points_back_project_within_2mm(clean):
    uv, _ = clean.camera.project(TABLE_POINTS)
    assert clean.camera.in_image(uv).all()
    back = clean.camera.backproject(uv, depth_at(clean.depth, uv))
    err = np.linalg.norm(back - TABLE_POINTS, axis=1)
    assert err.max() < 0.002, err


def test_a_wrong_focal_length_misses_the_2mm_bound(clean):
    """The known-point check can fail: a 3 % focal-length error puts the points centimetres off."""
    c = clean.camera
    wrong = CameraModel(c.width, c.height, c.fx * 1.03, c.fy * 1.03, c.cx, c.cy, c.T_world_cam)
    uv, _ = c.project(TABLE_POINTS)
    back = wrong.backproject(uv, depth_at(clean.depth, uv))
    assert np.linalg.norm(back - TABLE_POINTS, axis=1).max() > 0.01


def table_top_depth(cam: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Analytic z-depth (H, W) of the table-top plane per pixel and the mask of rays that hit the top."""
    rays = cam.rays(cam.pixel_grid().reshape(-1, 2)) @ cam.T_world_cam[:3, :3].T  # world directions, z-depth 1
    c = cam.position
    s = (workcell.TABLE_TOP_Z - c[2]) / rays[:, 2]
    hit = c[:2] + s[:, None] * rays[:, :2]
    lo, hi = workcell.TABLE.lower[:2] + 0.005, workcell.TABLE.upper[:2] - 0.005
    inside = (s > 0) & np.all((hit >= lo) & (hit <= hi), axis=1)
    return s.reshape(cam.height, cam.width), inside.reshape(cam.height, cam.width)


def test_rendered_depth_of_the_table_top_matches_the_plane(clean, cell):
    """Every visible table-top pixel: rendered metric depth = ray/plane intersection within 2 mm."""
    expected, inside = table_top_depth(clean.camera)
    visible = inside & (clean.segmentation == cell.statics["table"]) & ~depth_edges(clean.depth.astype(float), 0.005)
    assert visible.sum() > 200_000
    err = np.abs(clean.depth[visible] - expected[visible])
    assert err.max() < 0.002
    assert np.median(err) < 2e-4


def test_depth_noise_grows_with_distance_squared(clean, cell):
    noisy = cell.camera.noisy_depth(clean.depth)
    table = clean.segmentation == cell.statics["table"]
    valid = table & np.isfinite(noisy)
    res = (noisy - clean.depth)[valid]
    z = clean.depth[valid]
    near = np.abs(z - 0.75) < 0.05
    mid = np.abs(z - 1.0) < 0.05
    far = np.abs(z - 1.4) < 0.05
    sigma0 = workcell.CAMERA_DEPTH_NOISE
    assert res[mid].std() == pytest.approx(sigma0, rel=0.15)
    assert res[near].std() == pytest.approx(sigma0 * 0.75**2, rel=0.2)
    assert res[far].std() == pytest.approx(sigma0 * 1.4**2, rel=0.2)
    # holes: at depth edges (around the sphere) far more often than elsewhere
    edges = depth_edges(clean.depth.astype(float), 0.02)
    assert np.isnan(noisy[edges]).mean() > 0.3
    assert np.isnan(noisy[table & ~edges]).mean() < 0.01


def test_noise_is_seeded():
    a, b = Cell(seed=3), Cell(seed=3)
    try:
        fa, fb = a.capture(), b.capture()
        np.testing.assert_array_equal(fa.depth, fb.depth)
        np.testing.assert_array_equal(fa.rgb, fb.rgb)
    finally:
        a.close()
        b.close()


def test_rendered_crop_equals_the_full_image_cut(cell):
    """An off-centre projection renders the same pixels as cutting them out of the full image."""
    spec_full = dataclasses.replace(CameraSpec(), width=960, height=540, region=None)
    region = (300, 180, 860, 450)
    spec_crop = dataclasses.replace(spec_full, region=region)
    full = SimCamera(cell.client, spec_full).capture(noise=False)
    crop = SimCamera(cell.client, spec_crop).capture(noise=False)
    u0, v0, u1, v1 = region
    cut_seg = full.segmentation[v0:v1, u0:u1]
    cut_depth = full.depth[v0:v1, u0:u1]
    assert crop.segmentation.shape == cut_seg.shape
    assert (crop.segmentation == cut_seg).mean() > 0.995
    both = np.isfinite(crop.depth) & np.isfinite(cut_depth)
    assert np.median(np.abs(crop.depth[both] - cut_depth[both])) < 1e-3


def test_tiny_renderer_agrees_with_the_default_renderer(clean):
    spec = dataclasses.replace(CameraSpec(), width=960, height=540, region=None, renderer="tiny")
    c = Cell(camera=spec)
    try:
        f = c.capture(noise=False)
        assert f.renderer == "tiny"
        uv, _ = f.camera.project(TABLE_POINTS)
        back = f.camera.backproject(uv, depth_at(f.depth, uv))
        assert np.linalg.norm(back - TABLE_POINTS, axis=1).max() < 0.002
    finally:
        c.close()
