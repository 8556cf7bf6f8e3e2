"""Shape descriptions: coal geometry round trips, bounding spheres enclose the shape, misuse raises."""

from __future__ import annotations

import coal
import numpy as np
import pytest

from planning.collision.shapes import ShapeDescription, bounding_sphere, coal_geometry, describe_coal_geometry
from planning.errors import PlanningError

TETRA = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.3]])
TETRA_FACES = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])


@pytest.mark.parametrize(
    "shape",
    [
        ShapeDescription(kind="box", size=(0.1, 0.2, 0.3), vertices=None, faces=None),
        ShapeDescription(kind="cylinder", size=(0.05, 0.4), vertices=None, faces=None),
        ShapeDescription(kind="sphere", size=(0.07,), vertices=None, faces=None),
    ],
)
def test_primitive_round_trip(shape: ShapeDescription) -> None:
    back = describe_coal_geometry(coal_geometry(shape), "p")
    assert back.kind == shape.kind
    assert np.allclose(back.size, shape.size, atol=1e-12)


def test_mesh_round_trip_keeps_vertices_and_faces() -> None:
    shape = ShapeDescription(kind="mesh", size=(), vertices=TETRA, faces=TETRA_FACES)
    back = describe_coal_geometry(coal_geometry(shape), "m")
    assert back.kind == "mesh"
    assert np.allclose(back.vertices, TETRA) and np.array_equal(back.faces, TETRA_FACES)


def test_convex_becomes_its_hull() -> None:
    inner = np.array([[0.02, 0.02, 0.02]])  # inside the tetrahedron: not a hull point
    shape = ShapeDescription(kind="convex", size=(), vertices=np.vstack([TETRA, inner]), faces=None)
    back = describe_coal_geometry(coal_geometry(shape), "c")
    assert back.kind == "convex"
    hull_points = {tuple(np.round(p, 12)) for p in back.vertices}
    assert {tuple(p) for p in TETRA} <= hull_points
    assert tuple(inner[0]) not in hull_points


def test_capsule_is_described() -> None:
    back = describe_coal_geometry(coal.Capsule(0.03, 0.2), "cap")
    assert back.kind == "capsule" and np.allclose(back.size, (0.03, 0.2))


def _surface_points(shape: ShapeDescription) -> np.ndarray:
    """Points (k, 3) on the shape's extremes in its own frame (corners, rims, caps, vertices)."""
    s = shape.size
    if shape.kind == "box":
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * np.asarray(s) / 2
    if shape.kind in ("cylinder", "capsule"):
        a = np.linspace(0.0, 2 * np.pi, 13)
        rim = np.column_stack([s[0] * np.cos(a), s[0] * np.sin(a), np.zeros_like(a)])
        ends = [rim + [0.0, 0.0, z] for z in (-s[1] / 2, s[1] / 2)]
        if shape.kind == "capsule":
            ends.append(np.array([[0.0, 0.0, s[1] / 2 + s[0]], [0.0, 0.0, -s[1] / 2 - s[0]]]))
        return np.vstack(ends)
    if shape.kind == "sphere":
        return np.vstack([np.eye(3), -np.eye(3)]) * s[0]
    return np.asarray(shape.vertices)


@pytest.mark.parametrize(
    "shape",
    [
        ShapeDescription(kind="box", size=(0.1, 0.2, 0.3), vertices=None, faces=None),
        ShapeDescription(kind="cylinder", size=(0.05, 0.4), vertices=None, faces=None),
        ShapeDescription(kind="capsule", size=(0.05, 0.4), vertices=None, faces=None),
        ShapeDescription(kind="sphere", size=(0.07,), vertices=None, faces=None),
        ShapeDescription(kind="mesh", size=(), vertices=TETRA, faces=TETRA_FACES),
        ShapeDescription(kind="convex", size=(), vertices=TETRA, faces=None),
    ],
)
def test_bounding_sphere_encloses_the_shape(shape: ShapeDescription) -> None:
    centre, radius = bounding_sphere(shape)
    assert centre.shape == (3,) and radius > 0
    d = np.linalg.norm(_surface_points(shape) - centre, axis=1)
    assert np.all(d <= radius + 1e-12)
    if shape.kind in ("box", "cylinder", "sphere"):  # tight: a surface point lies on the sphere
        assert np.max(d) == pytest.approx(radius, abs=1e-9)


def test_unsupported_geometry_raises_with_its_name() -> None:
    with pytest.raises(PlanningError, match="Halfspace in wall"):
        describe_coal_geometry(coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0), "wall")
