"""The robot drawn with OpenCV for the run video: flat-shaded facets of its boxes and cylinders.

pybullet's renderers are too slow for 30 frames per simulated second of a moving arm on a CPU:
TinyRenderer walks the bounding box of every triangle (a tube's long slivers have large ones) and
spent 15 ms on the arm at half of 1280 x 720; EGL (software OpenGL) costs at least 11 ms a call
whatever the size. The robot's visual shapes are boxes and cylinders, so this module draws them
itself, at full resolution, in about 2 ms a frame (measured on the frames of assignment 1):

- every visual shape becomes convex facets in its link's frame, once (:func:`robot_facets`): a
  box its six faces, a cylinder ``CYLINDER_SIDES`` side quads per ring (rings no longer than
  ``RING_LENGTH``, so that the depth order of neighbouring facets is right) and two caps;
- per frame (:meth:`RobotPainter.paint`) the facets are posed with the links' world poses
  (the simulator's, from its forward kinematics), the ones facing the camera are shaded with
  pybullet's lighting model (ambient + diffuse + specular, light from ``LIGHT_DIRECTION``) and
  filled far to near with anti-aliased edges (a painter's algorithm); for the links the scene
  may hide, each facet's depth (at its centre) also goes into a depth image, and where the scene
  is nearer than the robot (a block in front of a finger, the table's edge in front of the wrist)
  the scene's pixels are put back.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as p

from megapick.errors import MegapickError
from megapick.sim.camera import LIGHT_DIRECTION
from perception.camera import CameraModel

CYLINDER_SIDES = 12
RING_LENGTH = 0.1  # m: a cylinder longer than this is drawn as several rings
#: pybullet's default lighting coefficients (``getCameraImage``): ambient, diffuse, specular, and the shininess
AMBIENT, DIFFUSE, SPECULAR, SHININESS = 0.6, 0.35, 0.05, 16.0
HEADLIGHT = 0.12  # diffuse light from the camera, so that the side of a vertical tube is not flat
OCCLUSION_MARGIN = 0.003  # m: the scene hides the robot only where it is this much nearer
_SHIFT = 4  # fractional bits of the pixel coordinates handed to OpenCV
_NEAR = 0.05  # m: facets with a vertex nearer than this to the camera plane are not drawn
_NEIGHBOURS = np.ones((3, 3), dtype=np.uint8)
_RIM = 2  # px: the anti-aliased edge around a facet


@dataclass(frozen=True)
class RobotFacets:
    """Convex facets of a body's visual shapes, each in the frame of its link.

    Attributes:
        links: pybullet link indices whose poses place the facets (``-1``: the base), (L,).
        vertices: (V, 3) vertices in their link's frame (m).
        vertex_link: (V,) position in ``links`` of each vertex's link (non-decreasing: the vertices are
            grouped by link).
        polygons: (F, K) vertex indices of each facet, in order around it; a facet with fewer than
            K corners repeats its last one.
        normals: (F, 3) outward unit normals in the link frames.
        centres: (F, 3) centroids of the facets in the link frames (m).
        facet_link: (F,) position in ``links`` of each facet's link.
        albedo: (F, 3) colour of each facet, RGB in [0, 1].
    """

    links: tuple[int, ...]
    vertices: np.ndarray
    vertex_link: np.ndarray
    polygons: np.ndarray
    normals: np.ndarray
    centres: np.ndarray
    facet_link: np.ndarray
    albedo: np.ndarray


def _box(size: np.ndarray) -> tuple[np.ndarray, list[list[int]], np.ndarray]:
    """Vertices (8, 3), faces (6 x 4 indices, in order around each face) and normals (6, 3) of a box."""
    h = np.asarray(size, dtype=float) / 2.0
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * h
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    normals = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], dtype=float)
    return v, faces, normals


def _cylinder(length: float, radius: float) -> tuple[np.ndarray, list[list[int]], np.ndarray]:
    """Vertices, faces (rings of side quads, then the two caps) and normals of a cylinder along z."""
    n = CYLINDER_SIDES
    rings = max(1, int(np.ceil(length / RING_LENGTH)))
    a = np.arange(n) * 2.0 * np.pi / n
    circle = np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)
    zs = np.linspace(-length / 2.0, length / 2.0, rings + 1)
    v = np.concatenate([np.column_stack([circle, np.full(n, z)]) for z in zs])
    faces, normals = [], []
    mid = a + np.pi / n
    for r in range(rings):
        lo, hi = r * n, (r + 1) * n
        for i in range(n):
            j = (i + 1) % n
            faces.append([lo + i, lo + j, hi + j, hi + i])
            normals.append([np.cos(mid[i]), np.sin(mid[i]), 0.0])
    faces.append(list(range(n - 1, -1, -1)))  # bottom cap, seen from below
    normals.append([0.0, 0.0, -1.0])
    faces.append(list(range(rings * n, (rings + 1) * n)))
    normals.append([0.0, 0.0, 1.0])
    return v, faces, np.asarray(normals)


def robot_facets(client: int, body: int) -> RobotFacets:
    """The facets of a body's visual shapes (pybullet's ``getVisualShapeData``).

    The local visual frames pybullet reports are relative to each link's URDF frame (not its
    inertial frame); the facets are placed in that frame (:meth:`RobotPainter.link_poses` poses it).

    Raises:
        MegapickError: a visual shape other than a box or a cylinder (which link, which type).
    """
    links: list[int] = []
    verts, vlink, polys, norms, centres, flink, albedo = [], [], [], [], [], [], []
    offset = 0
    for shape in sorted(p.getVisualShapeData(body, physicsClientId=client), key=lambda shape: shape[1]):
        link, kind, dims, pos, orn, rgba = shape[1], shape[2], shape[3], shape[5], shape[6], shape[7]
        if kind == p.GEOM_BOX:
            v, faces, n = _box(np.asarray(dims[:3]))
        elif kind == p.GEOM_CYLINDER:
            v, faces, n = _cylinder(float(dims[0]), float(dims[1]))
        else:
            raise MegapickError(
                f"the video draws boxes and cylinders; link {link} of body {body} has visual geometry type {kind}"
            )
        if link not in links:
            links.append(link)
        slot = links.index(link)
        R = np.asarray(p.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)
        placed = v @ R.T + np.asarray(pos)
        verts.append(placed)
        norms.append(n @ R.T)
        centres.append(np.array([placed[face].mean(axis=0) for face in faces]))
        vlink.append(np.full(len(v), slot))
        for f in faces:
            polys.append([offset + i for i in f])
        flink.append(np.full(len(faces), slot))
        albedo.append(np.tile(np.asarray(rgba[:3], dtype=float), (len(faces), 1)))
        offset += len(v)
    if not polys:
        raise MegapickError(f"body {body} has no visual shapes to draw")
    k = max(len(f) for f in polys)
    polygons = np.array([f + [f[-1]] * (k - len(f)) for f in polys], dtype=np.int64)
    return RobotFacets(
        links=tuple(links),
        vertices=np.concatenate(verts),
        vertex_link=np.concatenate(vlink),
        polygons=polygons,
        normals=np.concatenate(norms),
        centres=np.concatenate(centres),
        facet_link=np.concatenate(flink),
        albedo=np.concatenate(albedo),
    )


def hide_from_pybullet(client: int, body: int) -> None:
    """Make pybullet's renderers skip a body (its visual shapes fully transparent): the painter draws it.

    Read :func:`robot_facets` first: it takes the colours from the visual shapes.
    """
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        p.changeVisualShape(body, link, rgbaColor=[1.0, 1.0, 1.0, 0.0], physicsClientId=client)


class RobotPainter:
    """Draws a body's facets into frames of one camera.

    Args:
        facets: the body's facets (:func:`robot_facets`).
        camera: the camera of the frames (pinhole, the frame's full resolution).
        light: direction towards the light (world, normalised here).
    """

    def __init__(
        self, facets: RobotFacets, camera: CameraModel, light: tuple[float, float, float] = LIGHT_DIRECTION
    ) -> None:
        self.facets = facets
        self.camera = camera
        light_dir = np.asarray(light, dtype=float)
        self.light = light_dir / np.linalg.norm(light_dir)
        self._link_starts = np.searchsorted(facets.vertex_link, np.arange(len(facets.links)))

    def link_poses(self, client: int, body: int) -> np.ndarray:
        """World poses (L, 4, 4) of the URDF frames of ``facets.links``, from pybullet's forward kinematics."""
        T = np.tile(np.eye(4), (len(self.facets.links), 1, 1))
        for i, link in enumerate(self.facets.links):
            if link < 0:  # pybullet gives the base's inertial frame: undo the inertial offset
                com, com_orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
                local, local_orn = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
                pos, orn = p.multiplyTransforms(com, com_orn, *p.invertTransform(local, local_orn))
            else:
                pos, orn = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)[4:6]
            T[i, :3, :3] = np.asarray(p.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)
            T[i, :3, 3] = pos
        return T

    def paint(self, image: np.ndarray, scene_depth: np.ndarray, link_poses: np.ndarray) -> tuple[int, int, int, int]:
        """Draw the robot into ``image`` where it is in front of the scene.

        Args:
            image: (H, W, 3) uint8 RGB frame of the scene, drawn into in place.
            scene_depth: (H, W) float32 z-depth of the scene (m; ``inf`` where nothing is).
            link_poses: (L, 4, 4) world poses of the facets' links (:meth:`link_poses`).

        Returns:
            The region ``(u0, v0, u1, v1)`` drawn into (empty when the robot is out of view).
        """
        f, cam = self.facets, self.camera
        R, t = link_poses[:, :3, :3], link_poses[:, :3, 3]
        world = np.einsum("vij,vj->vi", R[f.vertex_link], f.vertices) + t[f.vertex_link]
        Rc, tc = cam.T_world_cam[:3, :3], cam.T_world_cam[:3, 3]
        pc = (world - tc) @ Rc
        z = pc[:, 2]
        Rf = R[f.facet_link]
        normals = np.einsum("fij,fj->fi", Rf, f.normals)
        centres = np.einsum("fij,fj->fi", Rf, f.centres) + t[f.facet_link]
        to_eye = tc - centres
        to_eye /= np.linalg.norm(to_eye, axis=1, keepdims=True)
        facing = np.einsum("fi,fi->f", normals, to_eye) > 1e-6
        in_front = (z[f.polygons] > _NEAR).all(axis=1)
        show = np.flatnonzero(facing & in_front)
        H, W = image.shape[:2]
        if show.size == 0:
            return (0, 0, 0, 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([cam.fx * pc[:, 0] / z + cam.cx, cam.fy * pc[:, 1] / z + cam.cy], axis=1)
        used = uv[f.polygons[show]].reshape(-1, 2)
        u0 = int(max(0, np.floor(used[:, 0].min()) - 1))
        v0 = int(max(0, np.floor(used[:, 1].min()) - 1))
        u1 = int(min(W, np.ceil(used[:, 0].max()) + 2))
        v1 = int(min(H, np.ceil(used[:, 1].max()) + 2))
        if u1 <= u0 or v1 <= v0:
            return (0, 0, 0, 0)
        n = normals[show]
        v = to_eye[show]
        half = self.light + v
        half /= np.linalg.norm(half, axis=1, keepdims=True)
        diffuse = np.clip(n @ self.light, 0.0, None)
        spec = np.clip(np.einsum("fi,fi->f", n, half), 0.0, None) ** SHININESS
        head = np.clip(np.einsum("fi,fi->f", n, v), 0.0, None)
        shade = f.albedo[show] * (AMBIENT - HEADLIGHT + DIFFUSE * diffuse + HEADLIGHT * head)[:, None]
        rgb = np.clip(255.0 * (shade + SPECULAR * spec[:, None]), 0, 255).astype(np.uint8)
        depth = (centres[show] - tc) @ Rc[:, 2]
        order = np.argsort(-depth, kind="stable")
        pts = np.round((uv - [u0, v0]) * (1 << _SHIFT)).astype(np.int32)
        hideable, box = self._hideable(uv, z, scene_depth)
        region = image[v0:v1, u0:u1]
        if box is not None:  # the depth image only covers the links the scene may hide
            hu0, hv0, hu1, hv1 = box
            scene = image[hv0:hv1, hu0:hu1].copy()
            robot_depth = np.full((hv1 - hv0, hu1 - hu0), np.inf, dtype=np.float32)
            offset = np.array([u0 - hu0, v0 - hv0], dtype=np.int32) * (1 << _SHIFT)
        shown = show[order]
        for poly, colour, d, test in zip(
            pts[f.polygons[shown]],
            rgb[order].tolist(),
            depth[order].tolist(),
            hideable[f.facet_link[shown]].tolist(),
            strict=True,
        ):
            cv2.fillConvexPoly(region, poly, colour, cv2.LINE_AA, _SHIFT)
            if test:
                cv2.fillConvexPoly(robot_depth, poly + offset, d, cv2.LINE_8, _SHIFT)
        if box is not None:
            covered = np.isfinite(robot_depth)
            hidden = covered & (robot_depth > scene_depth[hv0:hv1, hu0:hu1] + OCCLUSION_MARGIN)
            # the anti-aliased rim just outside a hidden facet goes too
            rim = cv2.dilate(hidden.view(np.uint8), _NEIGHBOURS).view(bool) & ~covered
            hidden |= rim
            image[hv0:hv1, hu0:hu1][hidden] = scene[hidden]
        return (u0, v0, u1, v1)

    def _hideable(
        self, uv: np.ndarray, z: np.ndarray, scene_depth: np.ndarray
    ) -> tuple[np.ndarray, tuple[int, int, int, int] | None]:
        """The links the scene may hide somewhere (a scene pixel in the link's box is nearer than the
        link's farthest vertex): only their facets need the depth image.

        Returns:
            ``(hideable, box)``: (L,) bool, and the region (u0, v0, u1, v1) covering those links' boxes
            with a rim of ``_RIM`` px (None when no link is hideable).
        """
        H, W = scene_depth.shape
        starts = self._link_starts
        lo = np.floor(np.fmin.reduceat(uv, starts, axis=0)).astype(int)
        hi = np.ceil(np.fmax.reduceat(uv, starts, axis=0)).astype(int) + 1
        far = np.maximum.reduceat(z, starts) + OCCLUSION_MARGIN
        out = np.zeros(len(starts), dtype=bool)
        for slot in range(len(starts)):
            u0, v0 = max(lo[slot, 0], 0), max(lo[slot, 1], 0)
            u1, v1 = min(hi[slot, 0], W), min(hi[slot, 1], H)
            if u1 > u0 and v1 > v0:
                out[slot] = scene_depth[v0:v1, u0:u1].min() < far[slot]
        if not out.any():
            return out, None
        u0, v0 = np.maximum(lo[out].min(axis=0) - _RIM, 0)
        u1, v1 = np.minimum(hi[out].max(axis=0) + _RIM, [W, H])
        return out, (int(u0), int(v0), int(u1), int(v1))
