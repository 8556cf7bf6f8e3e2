"""Procedural, watertight visual meshes of the Megablock classes (no copied meshes).

A block is its convex side profile (:meth:`BlockClass.side_profile`) extruded along X, minus
the hollow underside (the profile offset inwards by ``SHELL`` and opened at the bottom), plus
hollow studs (a tube with a small bevel on its top edge), built with manifold3d's robust CSG.
Meshes are exported as OBJ into a cache (``$MEGAPICK_CACHE`` or ``~/.cache/megapick``) whose
file names carry ``GEOMETRY_VERSION``, so changing the geometry regenerates the files.

``trimesh`` (with the part of scipy it pulls in, 0.6-1.1 s to import) is imported only where a mesh
is built or a file written: a process that finds the files in the cache, such as the video's renderer,
never loads it.
"""

from __future__ import annotations

import functools
import logging
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import manifold3d as mf
import numpy as np

from megapick.errors import AssetError
from megapick.model.catalog import SHELL, STUD_HEIGHT, STUD_INNER_D, STUD_OUTER_D, BlockClass

if TYPE_CHECKING:
    import trimesh

logger = logging.getLogger(__name__)

#: Bump when the generated geometry changes: cached files of another version are never reused.
GEOMETRY_VERSION = 4
STUD_SEGMENTS = 32
STUD_BEVEL = 0.0006  # m, 45 degree bevel of the stud's outer top edge
PROFILE_SEGMENTS = 16


def _extrude_x(poly_yz: np.ndarray, x0: float, x1: float) -> mf.Manifold:
    """Extrude a (y, z) polygon (CCW) along x over [x0, x1]."""
    section = mf.CrossSection([np.asarray(poly_yz, dtype=float)])
    return _extrude_section(section, x0, x1)


def _extrude_section(section: mf.CrossSection, x0: float, x1: float) -> mf.Manifold:
    solid = section.extrude(x1 - x0)  # local (u, v, w) = (y, z, x - x0)
    # x <- w + x0, y <- u, z <- v  (a cyclic permutation: a proper rotation)
    m = np.array([[0.0, 0.0, 1.0, x0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return solid.transform(m)


def _stud(x: float, y: float, z0: float) -> mf.Manifold:
    """A hollow stud standing on z = z0: the tube's radial profile revolved (no boolean, so it is fast)."""
    ro, ri = STUD_OUTER_D / 2, STUD_INNER_D / 2
    sink = 0.0005  # the tube starts inside the top plate so the union is clean
    h = STUD_HEIGHT + sink
    profile = np.array([[ri, 0.0], [ro, 0.0], [ro, h - STUD_BEVEL], [ro - STUD_BEVEL, h], [ri, h]])
    return mf.CrossSection([profile]).revolve(STUD_SEGMENTS).translate((x, y, z0 - sink))


def _build(cls: BlockClass) -> mf.Manifold:
    X, Y, _ = cls.size
    s = SHELL
    profile = cls.side_profile(PROFILE_SEGMENTS)
    body = _extrude_x(profile, -X / 2, X / 2)
    inner = mf.CrossSection([profile]).offset(-s, mf.JoinType.Miter)
    opening = mf.CrossSection.square((Y - 2 * s, 2 * s + 0.002)).translate((-Y / 2 + s, -s - 0.001))
    cavity = _extrude_section(inner + opening, -X / 2 + s, X / 2 - s)
    solid = body - cavity
    top = cls.top_profile(PROFILE_SEGMENTS)
    studs = [_stud(sx, sy, float(np.interp(sy, top[:, 0], top[:, 1]))) for sx, sy in cls.studs]
    # one union of the body and its studs (manifold3d 4 dropped `Manifold.compose`)
    return mf.Manifold.batch_boolean([solid, *studs], mf.OpType.Add)


@functools.cache
def mesh_arrays(cls: BlockClass) -> tuple[np.ndarray, np.ndarray]:
    """The class's watertight mesh in the block frame (m): read-only (n, 3) vertices and (m, 3) faces.

    Raises:
        AssetError: the CSG failed.
    """
    solid = _build(cls)
    if solid.status() != mf.Error.NoError:
        raise AssetError(f"block class {cls.name!r}: mesh CSG failed ({solid.status()})")
    m = solid.to_mesh64()
    verts = np.asarray(m.vert_properties, dtype=float)[:, :3]
    faces = np.asarray(m.tri_verts, dtype=np.int64)
    verts.setflags(write=False)
    faces.setflags(write=False)
    return verts, faces


def block_mesh(cls: BlockClass) -> trimesh.Trimesh:
    """The watertight visual mesh of a class, in the block frame (m).

    Returns:
        a new ``trimesh.Trimesh`` (the caller may modify it).
    """
    import trimesh

    verts, faces = mesh_arrays(cls)
    return trimesh.Trimesh(vertices=verts.copy(), faces=faces.copy(), process=False)


def cache_dir() -> Path:
    """The mesh cache folder: ``$MEGAPICK_CACHE`` or ``~/.cache/megapick`` (created)."""
    root = os.environ.get("MEGAPICK_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "megapick"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _obj_text(mesh: trimesh.Trimesh, name: str) -> str:
    """OBJ text: the shared (watertight) vertices, and normals smoothed inside creases (stud walls), sharp at edges."""
    shaded = mesh.smooth_shaded  # vertices split at sharp edges; each copy keeps the exact coordinates
    index = {tuple(v): i for i, v in enumerate(mesh.vertices.tolist())}
    to_orig = np.array([index[tuple(v)] for v in shaded.vertices.tolist()]) + 1
    vn = shaded.vertex_normals
    lines = [f"# megapick procedural block {name}, geometry version {GEOMETRY_VERSION}", f"o {name}"]
    lines += [f"v {a:.7f} {b:.7f} {c:.7f}" for a, b, c in mesh.vertices]
    lines += [f"vn {a:.5f} {b:.5f} {c:.5f}" for a, b, c in vn]
    lines += [f"f {to_orig[a]}//{a + 1} {to_orig[b]}//{b + 1} {to_orig[c]}//{c + 1}" for a, b, c in shaded.faces]
    return "\n".join(lines) + "\n"


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def mesh_file(cls: BlockClass) -> Path:
    """Path of the class's visual mesh as OBJ (block frame, m), written to the cache when missing.

    Raises:
        AssetError: the cache folder is not writable.
    """
    path = cache_dir() / f"block_{cls.name}_v{GEOMETRY_VERSION}.obj"
    if not path.is_file():
        try:
            _write_atomic(path, _obj_text(block_mesh(cls), cls.name))
        except OSError as e:
            raise AssetError(f"cannot write the mesh of {cls.name!r} to {path}: {e}") from e
        logger.debug("wrote %s", path)
    return path


def hull_files(cls: BlockClass) -> tuple[Path | None, ...]:
    """One OBJ per collision piece that is a hull (None for boxes and cylinders), in the piece frame.

    pybullet 3.2.7's ``createCollisionShapeArray`` takes no vertex lists, so hull pieces travel as files.
    """
    out: list[Path | None] = []
    for i, piece in enumerate(cls.collision_pieces):
        if piece.kind != "hull":
            out.append(None)
            continue
        path = cache_dir() / f"hull_{cls.name}_{i}_v{GEOMETRY_VERSION}.obj"
        if not path.is_file():
            import trimesh

            hull = trimesh.convex.convex_hull(np.asarray(piece.vertices))
            lines = [f"v {a:.7f} {b:.7f} {c:.7f}" for a, b, c in hull.vertices]
            lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in hull.faces]
            try:
                _write_atomic(path, "\n".join(lines) + "\n")
            except OSError as e:
                raise AssetError(f"cannot write a collision hull of {cls.name!r} to {path}: {e}") from e
        out.append(path)
    return tuple(out)
