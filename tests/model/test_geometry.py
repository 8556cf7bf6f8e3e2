"""The geometry module's solid mass properties: against closed forms, trimesh, and meshes that enclose nothing."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from megapick.model import block_mesh as blockmesh
from megapick.model.catalog import CATALOG, CLASS_NAMES, MASS
from megapick.model.geometry import rot_z, solid_mass_properties


def _box(size, centre=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=size, transform=trimesh.transformations.translation_matrix(centre))


def test_box_matches_closed_form():
    size, centre, mass = (0.03, 0.05, 0.02), (0.1, -0.2, 0.3), 0.25
    mesh = _box(size, centre)
    volume, com, inertia = solid_mass_properties(mesh.vertices, mesh.faces, mass)
    a, b, c = size
    assert volume == pytest.approx(a * b * c, rel=1e-12)
    assert np.allclose(com, centre, atol=1e-12)
    expected = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    assert np.allclose(inertia, expected, rtol=1e-10, atol=1e-16)


def test_rotated_box_inertia_turns_with_it():
    size, mass = (0.06, 0.02, 0.01), 1.0
    R = rot_z(0.7)
    mesh = _box(size)
    _, _, body = solid_mass_properties(mesh.vertices, mesh.faces, mass)
    _, com, turned = solid_mass_properties(mesh.vertices @ R.T, mesh.faces, mass)
    assert np.allclose(com, 0.0, atol=1e-14)
    assert np.allclose(turned, R @ body @ R.T, rtol=1e-10, atol=1e-16)


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_block_meshes_agree_with_trimesh(name):
    """A hollow, non-convex solid: the same figures as trimesh's (to rounding)."""
    verts, faces = blockmesh.mesh_arrays(CATALOG[name])
    mesh = trimesh.Trimesh(vertices=verts.copy(), faces=faces.copy(), process=False)
    mesh.density = MASS / mesh.volume
    volume, com, inertia = solid_mass_properties(verts, faces, MASS)
    assert volume == pytest.approx(mesh.volume, rel=1e-9)
    assert np.allclose(com, mesh.center_mass, atol=1e-12)
    assert np.allclose(inertia, mesh.moment_inertia, rtol=1e-9, atol=1e-14)
    assert np.allclose(CATALOG[name].center_of_mass, com, atol=1e-15)


def test_inside_out_and_open_meshes_are_refused():
    mesh = _box((0.01, 0.01, 0.01))
    with pytest.raises(ValueError, match="encloses no volume"):
        solid_mass_properties(mesh.vertices, mesh.faces[:, ::-1], 1.0)  # inside out
    with pytest.raises(ValueError, match="encloses no volume"):
        solid_mass_properties(mesh.vertices, mesh.faces[:0], 1.0)  # no faces
