"""The block catalog: dimensions against the reference table, meshes, collision pieces, resting poses."""

from __future__ import annotations

import colorsys
import itertools

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from megapick.errors import MegapickError
from megapick.model import block_mesh as blockmesh
from megapick.model.catalog import (
    CATALOG,
    CLASS_NAMES,
    RESTING_NAMES,
    SHELL,
    STABILITY_MARGIN,
    STUD_HEIGHT,
    _all_resting_poses,
    block_pose,
    bounding_box,
    get_class,
)

# ../shared/reference/workcell.md, "Megablock classes": bounding box X x Y x Z (m), studs included; stud count
REFERENCE = {
    "X1-Y1-Z2": ((0.031, 0.031, 0.057), 1),
    "X1-Y2-Z1": ((0.031, 0.063, 0.038), 2),
    "X1-Y2-Z2": ((0.031, 0.063, 0.057), 2),
    "X1-Y2-Z2-CHAMFER": ((0.031, 0.063, 0.057), 1),
    "X1-Y2-Z2-TWINFILLET": ((0.031, 0.063, 0.057), 1),
    "X1-Y3-Z2": ((0.031, 0.095, 0.057), 3),
    "X1-Y3-Z2-FILLET": ((0.031, 0.095, 0.057), 1),
    "X1-Y4-Z1": ((0.031, 0.127, 0.038), 4),
    "X1-Y4-Z2": ((0.031, 0.127, 0.057), 4),
    "X2-Y2-Z2": ((0.063, 0.063, 0.057), 4),
    "X2-Y2-Z2-FILLET": ((0.063, 0.063, 0.057), 2),
}
BBOX_TOL = 0.0005  # m


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MEGAPICK_CACHE", str(tmp_path / "cache"))


def test_catalog_has_the_eleven_reference_classes():
    assert set(CLASS_NAMES) == set(REFERENCE)
    for name, (size, studs) in REFERENCE.items():
        cls = CATALOG[name]
        assert np.allclose(cls.size, size, atol=1e-9)
        assert len(cls.studs) == studs


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_mesh_bounding_box_matches_reference(name):
    cls = CATALOG[name]
    mesh = blockmesh.block_mesh(cls)
    lo, hi = mesh.bounds
    size = np.asarray(REFERENCE[name][0])
    assert np.allclose(hi - lo, size, atol=BBOX_TOL), (hi - lo, size)
    # block frame: origin at the centre of the bottom face
    assert np.allclose(lo, [-size[0] / 2, -size[1] / 2, 0.0], atol=BBOX_TOL)
    blo, bhi = bounding_box(cls)
    assert np.allclose(blo, lo, atol=BBOX_TOL) and np.allclose(bhi, hi, atol=BBOX_TOL)


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_collision_pieces_bounding_box_matches_reference(name):
    cls = CATALOG[name]
    lo, hi = bounding_box(cls, pieces=True)
    size = np.asarray(REFERENCE[name][0])
    assert np.allclose(hi - lo, size, atol=BBOX_TOL), (hi - lo, size)
    assert np.allclose(lo, [-size[0] / 2, -size[1] / 2, 0.0], atol=BBOX_TOL)
    kinds = [p.kind for p in cls.collision_pieces]
    assert set(kinds) <= {"box", "cylinder", "hull"}
    assert kinds.count("cylinder") == len(cls.studs)
    for p in cls.collision_pieces:
        assert p.pose.shape == (4, 4)
        assert np.allclose(p.pose[:3, :3] @ p.pose[:3, :3].T, np.eye(3), atol=1e-9)
        if p.kind == "hull":
            assert p.vertices is not None and p.vertices.shape[1] == 3 and len(p.vertices) >= 4
        else:
            assert p.vertices is None and all(s > 0 for s in p.size)


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_mesh_is_watertight_hollow_and_deterministic(name):
    cls = CATALOG[name]
    mesh = blockmesh.block_mesh(cls)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    # hollow: far less material than the bounding box holds (a solid block would be > 70 %)
    assert mesh.volume < 0.45 * np.prod(cls.size)
    # a point in the middle of the cavity is outside the solid, a point inside the top plate is inside
    H = cls.body_height
    top_z = float(np.interp(0.0, *cls.top_profile().T))
    assert not _inside_mesh(mesh, [[0.0, 0.0, H / 3]])[0]
    x_in_wall = cls.size[0] / 2 - SHELL / 2
    assert _inside_mesh(mesh, [[x_in_wall, 0.0, H / 2], [0.0, 0.0, top_z - SHELL / 2]]).all()
    # deterministic: a fresh build gives identical arrays
    blockmesh.mesh_arrays.cache_clear()
    again = blockmesh.block_mesh(cls)
    assert np.array_equal(again.vertices, mesh.vertices) and np.array_equal(again.faces, mesh.faces)


def _inside_mesh(mesh: trimesh.Trimesh, pts) -> np.ndarray:
    """Point-in-solid by the winding number (sum of the triangles' solid angles / 4 pi)."""
    out = []
    for q in np.asarray(pts, dtype=float):
        a, b, c = (mesh.vertices[mesh.faces[:, i]] - q for i in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
        den += np.einsum("ij,ij->i", c, a) * lb
        out.append(abs(np.sum(2 * np.arctan2(num, den)) / (4 * np.pi)) > 0.5)
    return np.array(out)


def _inside_pieces(cls, pts: np.ndarray, depth: float = 1e-5) -> np.ndarray:
    """Which of pts (k, 3) lie more than ``depth`` m inside any collision piece."""
    inside = np.zeros(len(pts), dtype=bool)
    for piece in cls.collision_pieces:
        eq = ConvexHull(piece.points()).equations  # n . p + d <= 0 inside, n unit
        inside |= np.all(pts @ eq[:, :3].T + eq[:, 3] < -depth, axis=1)
    return inside


@pytest.mark.parametrize("name", ["X1-Y1-Z2", "X1-Y2-Z2", "X1-Y4-Z2", "X2-Y2-Z2", "X1-Y2-Z2-TWINFILLET"])
def test_collision_underside_takes_the_studs_of_the_block_below(name):
    """The studs of an identical block below, seated at the body height, do not enter the collision pieces."""
    cls = CATALOG[name]
    lower = CATALOG["X1-Y2-Z2"] if name == "X1-Y2-Z2-TWINFILLET" else cls
    r = 0.0265 / 2
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    pts = []
    for sx, sy in lower.studs:
        for z in np.linspace(0.0005, STUD_HEIGHT, 6):  # upper-block frame: stud from z 0 to 19.5 mm
            pts += [[sx + rr * np.cos(t), sy + rr * np.sin(t), z] for t in a for rr in (r, r / 2)]
    pts = np.asarray(pts)
    assert len(pts) > 0
    assert not _inside_pieces(cls, pts).any()
    # and the cavity is really closed off above: the same studs raised by 25 mm hit the top plate
    if cls.shape == "plain":
        assert _inside_pieces(cls, pts + [0, 0, 0.025]).any()


def test_get_class_and_unknown_class_fails():
    assert get_class("X1-Y2-Z2-CHAMFER") is CATALOG["X1-Y2-Z2-CHAMFER"]
    with pytest.raises(MegapickError, match="X9-Y9-Z9") as err:
        get_class("X9-Y9-Z9")
    assert "X1-Y1-Z2" in str(err.value)  # lists the known classes


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_resting_poses_put_the_bottom_face_on_the_surface(name):
    cls = CATALOG[name]
    verts = blockmesh.block_mesh(cls).vertices
    poses = cls.resting_poses
    assert poses[0].name == "upright"
    rng = np.random.default_rng(7)
    for pose in poses:
        assert pose.name in RESTING_NAMES
        assert pose.margin >= STABILITY_MARGIN
        x, y, yaw, surface = rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.7), rng.uniform(-np.pi, np.pi), 0.87
        pos, R = block_pose(cls, x, y, yaw, pose.name, surface_z=surface)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
        w = verts @ R.T + pos
        assert abs(w[:, 2].min() - surface) < 1e-6
        # the footprint centre is at (x, y); the footprint has the advertised size before yaw
        local = verts @ pose.rotation.T
        lo, hi = local.min(axis=0), local.max(axis=0)
        assert np.allclose(pose.footprint, (hi - lo)[:2], atol=1e-9)
        wc = pos + R @ (pose.rotation.T @ np.r_[(lo[:2] + hi[:2]) / 2, 0.0])
        assert np.allclose(wc[:2], [x, y], atol=1e-9), (wc, x, y)
        assert np.isclose(pose.height, -lo[2], atol=1e-9)


def test_stability_follows_the_centre_of_mass():
    for cls in CATALOG.values():
        names = {p.name for p in cls.resting_poses}
        assert "upright" in names
        if cls.shape == "plain":
            assert "upside_down" in names
        for pose in _all_resting_poses(cls):
            assert (pose.name in names) == (pose.margin >= STABILITY_MARGIN)
    # facts of the geometry: a low Z1 block's centre of mass is at its side faces' top edge (the studs are
    # half its height), a chamfer's -Y end is only 19 mm tall, a twin fillet's ends 19.5 mm
    assert {p.name for p in CATALOG["X1-Y4-Z1"].resting_poses} == {"upright", "upside_down"}
    assert "side_y_neg" not in {p.name for p in CATALOG["X1-Y2-Z2-CHAMFER"].resting_poses}
    assert "side_y_pos" in {p.name for p in CATALOG["X1-Y2-Z2-CHAMFER"].resting_poses}
    assert not {"side_y_pos", "side_y_neg"} & {p.name for p in CATALOG["X1-Y2-Z2-TWINFILLET"].resting_poses}


def test_unknown_resting_pose_fails_naming_class_and_pose():
    cls = CATALOG["X1-Y2-Z2-CHAMFER"]
    with pytest.raises(MegapickError, match="X1-Y2-Z2-CHAMFER") as err:
        cls.resting_pose("side_y_neg")
    assert "side_y_neg" in str(err.value)
    with pytest.raises(MegapickError, match="on_a_corner"):
        block_pose(cls, 0.5, 0.5, 0.0, "on_a_corner")


def test_centre_of_mass_and_inertia_are_physical():
    for cls in CATALOG.values():
        com, inertia = cls.center_of_mass, cls.inertia
        lo, hi = bounding_box(cls)
        assert np.all(com > lo) and np.all(com < hi)
        assert abs(com[0]) < 1e-6  # every class is symmetric in X
        ev = np.linalg.eigvalsh(inertia)
        assert np.all(ev > 0) and ev[2] <= ev[0] + ev[1] + 1e-12  # triangle inequality of a rigid body
        # no more than a point mass at the bounding box's corner, no less than a tenth of a solid box
        X, Y, Z = cls.size
        assert inertia[2, 2] < cls.mass * ((X / 2) ** 2 + (Y / 2) ** 2)
        assert inertia[2, 2] > 0.1 * cls.mass * (X**2 + Y**2) / 12


def test_grasp_widths():
    for cls in CATALOG.values():
        widths = cls.grasp_widths
        assert widths[0] == pytest.approx(cls.size[0], abs=1e-9)  # across the short side X
        assert all(0.0 < w <= 0.07 for w in widths)  # within the 70 mm gripper stroke
        axes = [g.axis for g in cls.grasps]
        assert ("y" in axes) == (cls.nx == 2 or cls.ny == 1)
    assert CATALOG["X2-Y2-Z2"].grasp_widths == pytest.approx((0.063, 0.063))
    assert CATALOG["X1-Y4-Z2"].grasp_widths == pytest.approx((0.031,))


def test_default_colors_are_distinct_and_saturated():
    colors = [cls.color for cls in CATALOG.values()]
    for c in colors:
        assert len(c) == 4 and all(0.0 <= v <= 1.0 for v in c) and c[3] == 1.0
        assert colorsys.rgb_to_hsv(*c[:3])[1] >= 0.5
    for a, b in itertools.combinations(colors, 2):
        assert np.linalg.norm(np.subtract(a[:3], b[:3])) > 0.25


def test_mesh_file_is_cached_versioned_and_loads_back(tmp_path):
    cls = CATALOG["X1-Y3-Z2-FILLET"]
    path = blockmesh.mesh_file(cls)
    assert path.parent == tmp_path / "cache"
    assert cls.name in path.name and f"v{blockmesh.GEOMETRY_VERSION}" in path.name
    mtime = path.stat().st_mtime_ns
    assert blockmesh.mesh_file(cls) == path and path.stat().st_mtime_ns == mtime  # reused, not rewritten
    loaded = trimesh.load(path, force="mesh")
    loaded.merge_vertices(merge_norm=True)  # trimesh's reader splits vertices by normal; the file shares them
    assert loaded.is_watertight
    assert np.allclose(loaded.bounds, blockmesh.block_mesh(cls).bounds, atol=1e-6)
    assert not list(path.parent.glob("*.tmp"))  # atomic writes leave no temporaries
    hulls = [h for h in blockmesh.hull_files(cls) if h is not None]
    assert hulls and all(h.is_file() for h in hulls)
