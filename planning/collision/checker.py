"""The collision checker the planners call: robot self-collision, robot vs obstacles, objects held by the tool.

A :class:`CollisionChecker` joins a :class:`~planning.collision.world.CollisionWorld` with a
:class:`planning.robot.RobotModel`'s collision geometry and answers, for a joint configuration ``q`` (rad,
shape ``(n,)``): in collision or not, which pairs collide, the minimum distance, and whether a densely
interpolated path is free, or whether it is proven free everywhere between its waypoints
(:meth:`CollisionChecker.certify_path`). It keeps the :class:`~planning.collision.model.CollisionModel` up to date with
the world, the attached objects and the allowed pairs, and hands the queries to its backend (see
:mod:`planning.collision.backend`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from planning.collision.backend import BACKENDS, CollisionBackend
from planning.collision.backend_coal import CoalBackend
from planning.collision.certified_path import CERT_MAX_QUERIES, certify_segment, certify_sweep
from planning.collision.model import Attachment, CollisionModel, build_collision_model
from planning.collision.motion_bound import pair_motion_bounds
from planning.collision.path_check import PathCheck, densify
from planning.collision.world import AttachedShape, CollisionWorld, validated_pose, validated_size
from planning.errors import PlanningError
from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = ["CollisionChecker"]


def _make_backend(name: str, robot: RobotModel, padding: float, broadphase: bool, certify: bool) -> CollisionBackend:
    if name == "fcl":
        # python-fcl is imported only when a checker asks for it
        from planning.collision.backend_fcl import FclBackend

        return FclBackend(robot, padding)
    return CoalBackend(robot, padding, broadphase=broadphase, certify=certify)


class CollisionChecker:
    """Collision queries for a robot among obstacles, with attached objects.

    Args:
        robot: the arm (its ``geom_model`` must be loaded).
        world: obstacles; later changes to it are picked up on the next query.
        backend: "coal" (pinocchio + coal, broad phase) or "fcl" (python-fcl).
        padding: safety margin (m) on pairs involving an obstacle, >= 0.
        broadphase: cull pairs by world AABBs before the narrow phase (coal backend only; exact, 3-5x faster).
        certify: answer robot self pairs separated by at most two revolute joints from lazily filled,
            per-robot tables of joint-angle cells proven collision-free (coal backend only; exact: a cell not
            proven free falls back to the pair's own check; see
            :class:`~planning.collision.certificates.PairCertificate`).
    """

    def __init__(
        self,
        robot: RobotModel,
        world: CollisionWorld | None = None,
        backend: str = "coal",
        padding: float = 0.0,
        *,
        broadphase: bool = True,
        certify: bool = True,
    ) -> None:
        if backend not in BACKENDS:
            raise PlanningError(f"unknown collision backend '{backend}'; known: {BACKENDS}")
        if robot.geom_model is None:
            raise PlanningError("the robot model was loaded without collision geometry (load_geometry=False)")
        if not (np.isfinite(padding) and padding >= 0):
            raise PlanningError(f"padding must be >= 0 m, got {padding}")
        self.robot = robot
        self.world = world if world is not None else CollisionWorld()
        self.backend = backend
        self.padding = float(padding)
        self.broadphase = bool(broadphase)
        self.certify = bool(certify)
        self.checks = 0
        self.check_time = 0.0
        self._attached: dict[str, Attachment] = {}
        self._allowed: set[frozenset[str]] = set()
        self._world_version = -1
        self._dirty = True
        self._robot_geoms = list(robot.geom_model.geometryObjects)
        self._robot_owner = [robot.model.frames[g.parentFrame].name for g in self._robot_geoms]
        self._robot_links = set(self._robot_owner)
        self._disabled = {frozenset(p) for p in robot.srdf.disabled_pairs}
        self._queries = _make_backend(backend, robot, self.padding, self.broadphase, self.certify)

    # --- configuration --------------------------------------------------------------------------
    def attach(
        self,
        name: str,
        shapes: Iterable[tuple[str, Sequence[float], np.ndarray] | AttachedShape],
        frame: str | None = None,
        allowed: Iterable[str] | None = None,
    ) -> None:
        """Attach an object (e.g. the held block) to a robot frame; it moves with it.

        Args:
            name: object name (reported in colliding pairs; usable in ``allow``).
            shapes: ``(kind, size, pose_in_frame (4, 4))`` tuples (kinds as in ``CollisionWorld``; for
                "convex" pass an ``AttachedShape`` with vertices) or ``AttachedShape``s.
            frame: robot frame the poses are given in; default the robot's tool frame.
            allowed: robot link names the object may touch; default every link fixed to the same joint
                as ``frame`` (the gripper and its fingers, which hold it).
        """
        if not name or name in self._attached or name in self.world or name in self._robot_links:
            raise PlanningError(f"attached object name '{name}' is empty or already used")
        fid = self.robot.frame_id(frame) if frame is not None else self.robot.tool_frame_id
        parsed: list[AttachedShape] = []
        for s in shapes:
            if isinstance(s, AttachedShape):
                parsed.append(s)
                continue
            kind, size, pose = s
            if kind == "convex":
                raise PlanningError(f"{name}: pass convex shapes as AttachedShape(kind, (), pose, vertices)")
            parsed.append(
                AttachedShape(kind=kind, size=validated_size(kind, size, name), pose=validated_pose(pose, name))
            )
        if not parsed:
            raise PlanningError(f"attached object '{name}' has no shapes")
        joint = self.robot.model.frames[fid].parentJoint
        if allowed is None:
            allow = {o for g, o in zip(self._robot_geoms, self._robot_owner, strict=True) if g.parentJoint == joint}
        else:
            allow = set(allowed)
            unknown = allow - self._robot_links
            if unknown:
                raise PlanningError(f"{name}: allowed links {sorted(unknown)} are not robot collision links")
        self._attached[name] = Attachment(shapes=parsed, frame_id=fid, allowed_links=allow)
        self._dirty = True

    def detach(self, name: str) -> None:
        """Drop the attached object ``name``; raises PlanningError when none is attached under that name."""
        if name not in self._attached:
            raise PlanningError(f"no attached object '{name}'; attached: {sorted(self._attached)}")
        del self._attached[name]
        self._dirty = True

    def attached(self) -> list[str]:
        """Names of the attached objects, in the order they were attached."""
        return list(self._attached)

    def allow(self, a: str, b: str) -> None:
        """Ignore collisions between ``a`` and ``b`` (robot link, obstacle or attached-object names)."""
        known = self._robot_links | set(self.world.names()) | set(self._attached)
        for x in (a, b):
            if x not in known:
                raise PlanningError(f"allow: unknown name '{x}'; known: {sorted(known)}")
        self._allowed.add(frozenset((a, b)))
        self._dirty = True

    # --- model building -------------------------------------------------------------------------
    def _rebuild(self) -> None:
        model = build_collision_model(
            self.robot, self.world, self._attached, self._robot_owner, self._allowed, self._disabled
        )
        self._queries.build(model)
        self._model: CollisionModel = model
        self._certs = self._queries.certificates
        self._bounds: np.ndarray | None = None  # pair motion bounds, computed on the first certify_path
        self._world_version = self.world.version
        self._dirty = False
        log.debug(
            "collision model: %d geometries, %d pairs (%d certified) (%s)",
            len(model.owners),
            len(model.pairs),
            len(self._certs),
            self.backend,
        )

    def _ensure(self) -> None:
        if self._dirty or self.world.version != self._world_version:
            self._rebuild()

    def collision_model(self) -> CollisionModel:
        """The model the checker queries now: every geometry (robot, obstacles, held objects) and its pairs."""
        self._ensure()
        return self._model

    # --- queries ----------------------------------------------------------------------------------
    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.n,) or not np.all(np.isfinite(q)):
            raise PlanningError(f"configuration must be a finite array of shape ({self.robot.n},), got {q!r}")
        return q

    def _collides(self, q: np.ndarray) -> bool:
        """Fast path: q already validated, model up to date."""
        self.checks += 1
        return self._queries.collides(q)

    def in_collision(self, q) -> bool:
        """True when any checked pair collides (or is closer than ``padding`` to an obstacle)."""
        q = self._q(q)
        self._ensure()
        t = time.perf_counter()
        out = self._collides(q)
        self.check_time += time.perf_counter() - t
        return out

    def is_valid(self, q) -> bool:
        """Within the joint limits and collision-free."""
        q = self._q(q)
        if not self.robot.within_limits(q):
            return False
        self._ensure()
        return not self._collides(q)

    def validity_function(self, check_limits: bool = True) -> Callable[[np.ndarray], bool]:
        """A fast ``f(q: np.ndarray) -> bool`` for planners (no shape checks).

        Args:
            check_limits: also reject states outside the joint limits (a sampler bounded by the limits,
                like OMPL's, can skip this).
        """
        self._ensure()
        lower, upper = self.robot.lower - 1e-9, self.robot.upper + 1e-9
        collides = self._collides
        if not check_limits:

            def free(q: np.ndarray) -> bool:
                return not collides(q)

            return free

        def valid(q: np.ndarray) -> bool:
            if np.any(q < lower) or np.any(q > upper):
                return False
            return not collides(q)

        return valid

    def colliding_pairs(self, q) -> list[tuple[str, str]]:
        """All colliding pairs at ``q`` as (name, name): robot link, obstacle or attached-object names."""
        q = self._q(q)
        self._ensure()
        self.checks += 1
        owners = self._model.owners
        return sorted({(owners[i], owners[j]) for i, j in self._queries.colliding_pairs(q)})

    def min_distance(self, q, world_only: bool = False) -> float:
        """Smallest distance (m) over the checked pairs (0 or negative when in collision; inf if none).

        Args:
            q: (n,) configuration.
            world_only: only pairs that involve an obstacle (ignore self and robot-vs-attached pairs).
        """
        q = self._q(q)
        self._ensure()
        world_pair = self._model.world_pair
        sel = [k for k in range(len(self._model.pairs)) if world_pair[k] or not world_only]
        if not sel:
            return float("inf")
        return self._queries.min_distance(q, sel)

    def check_path(self, path: np.ndarray, resolution: float = 0.01) -> PathCheck:
        """Dense re-check: interpolate linearly with steps of at most ``resolution`` rad (L-inf norm,
        i.e. no joint moves more than ``resolution`` between checked states) and check every state.

        Args:
            path: (k, n) waypoints.
            resolution: step bound (rad).
        """
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.robot.n or not np.all(np.isfinite(path)):
            raise PlanningError(f"path must be a finite (k, {self.robot.n}) array, got shape {path.shape}")
        states, seg = densify(path, resolution)
        valid = self.validity_function()
        for k, q in enumerate(states):
            if not valid(q):
                pairs = self.colliding_pairs(q) if self.robot.within_limits(q) else []
                return PathCheck(ok=False, first_bad_index=int(seg[k]), first_bad_q=q.copy(), checks=k + 1, pairs=pairs)
        return PathCheck(ok=True, first_bad_index=-1, first_bad_q=None, checks=len(states))

    def _invalid(self, q: np.ndarray, segment: int, checks: int) -> PathCheck | None:
        """The failed check of a path whose state ``q`` (on ``segment``) is outside the limits or in collision;
        None when it is valid."""
        if self.is_valid(q):
            return None
        bad = self.colliding_pairs(q) if self.robot.within_limits(q) else []
        return PathCheck(ok=False, first_bad_index=segment, first_bad_q=q.copy(), checks=checks, pairs=bad)

    def _owner_pairs(self, indices: Iterable[int]) -> list[tuple[str, str]]:
        """The checked pairs ``indices`` (into the model's pairs) by owner name, sorted, duplicates removed."""
        owners, pairs = self._model.owners, self._model.pairs
        return sorted({(owners[pairs[k][0]], owners[pairs[k][1]]) for k in indices})

    def _ensure_bounds(self) -> None:
        """The model up to date, with its pair motion bounds and margins (computed once per model)."""
        self._ensure()
        if self._bounds is None:
            self._bounds = pair_motion_bounds(self.robot, self._model)
            self._margins = np.where(self._model.world_pair, self.padding, 0.0)

    def certify_path(self, path: np.ndarray, max_queries: int = CERT_MAX_QUERIES) -> PathCheck:
        """Prove every state of the piecewise-linear path free, between its waypoints too (see
        :mod:`planning.collision.certified_path`): waypoints within the limits and collision-free, and each
        segment certified by conservative advancement on the pairs' distances.

        Args:
            path: (k, n) waypoints.
            max_queries: measured states per segment before a segment is given up as not certified.

        Returns:
            ``ok`` only when the whole path is proven free; otherwise the first segment that is not, the state
            where its proof stopped and the pairs too close there. ``checks`` counts the states measured.
        """
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.robot.n or not np.all(np.isfinite(path)):
            raise PlanningError(f"path must be a finite (k, {self.robot.n}) array, got shape {path.shape}")
        self._ensure_bounds()
        checks = 0
        t0 = time.perf_counter()
        try:
            for i, q in enumerate(path):
                checks += 1
                if (invalid := self._invalid(q, max(i - 1, 0), checks)) is not None:
                    return invalid
                if i == 0:
                    continue
                a = path[i - 1]
                cert = certify_segment(
                    self._queries.pair_distance_bounds,
                    self._queries.pair_distances,
                    self._bounds,
                    self._margins,
                    a,
                    q,
                    max_queries=max_queries,
                )
                checks += cert.queries
                self.checks += cert.queries
                if not cert.ok:
                    return PathCheck(
                        ok=False,
                        first_bad_index=i - 1,
                        first_bad_q=a + cert.t * (q - a),
                        checks=checks,
                        pairs=self._owner_pairs(cert.pairs),
                    )
        finally:
            self.check_time += time.perf_counter() - t0
        return PathCheck(ok=True, first_bad_index=-1, first_bad_q=None, checks=checks)

    def certify_curve(
        self, knots: np.ndarray, deviation: np.ndarray, max_queries: int = 2 * CERT_MAX_QUERIES
    ) -> PathCheck:
        """Prove free a curve through ``knots`` that stays within ``deviation`` of the polyline between them
        (a spline, such as the path a TOPP-RA trajectory follows), in one sweep
        (:func:`~planning.collision.certified_path.certify_sweep`).

        Args:
            knots: (k, n) the curve's knots, in its order, k >= 2.
            deviation: (k - 1, n) largest distance per joint of the curve from each piece of the polyline (rad).
            max_queries: measured states in all before giving up.

        Returns:
            As :meth:`certify_path`; ``first_bad_index`` is the piece where the proof stopped.
        """
        knots = np.asarray(knots, dtype=float)
        n = self.robot.n
        if knots.ndim != 2 or knots.shape[0] < 2 or knots.shape[1] != n or not np.all(np.isfinite(knots)):
            raise PlanningError(f"knots must be a finite (k >= 2, {n}) array, got shape {knots.shape}")
        deviation = np.asarray(deviation, dtype=float)
        if deviation.shape != (knots.shape[0] - 1, n) or not np.all(deviation >= 0):
            raise PlanningError(f"deviation must be a ({knots.shape[0] - 1}, {n}) array >= 0, got {deviation.shape}")
        self._ensure_bounds()
        for i in (0, knots.shape[0] - 1):
            if (invalid := self._invalid(knots[i], max(i - 1, 0), 1)) is not None:
                return invalid
        # every knot within the limits (the proof below covers collisions between and at them, not the limits)
        outside = np.flatnonzero(np.any((knots < self.robot.lower - 1e-9) | (knots > self.robot.upper + 1e-9), axis=1))
        if len(outside):
            k = int(outside[0])
            return PathCheck(ok=False, first_bad_index=max(k - 1, 0), first_bad_q=knots[k].copy(), checks=1)
        t0 = time.perf_counter()
        cert = certify_sweep(
            self._queries.pair_distance_bounds,
            self._queries.pair_distances,
            self._bounds,
            self._margins,
            knots,
            deviation,
            max_queries=max_queries,
        )
        self.check_time += time.perf_counter() - t0
        self.checks += cert.queries
        if cert.ok:
            return PathCheck(ok=True, first_bad_index=-1, first_bad_q=None, checks=cert.queries)
        i = min(int(cert.t), knots.shape[0] - 2)
        return PathCheck(
            ok=False,
            first_bad_index=i,
            first_bad_q=knots[i] + (cert.t - i) * (knots[i + 1] - knots[i]),
            checks=cert.queries,
            pairs=self._owner_pairs(cert.pairs),
        )

    @property
    def num_pairs(self) -> int:
        """Number of checked pairs of geometries."""
        self._ensure()
        return len(self._model.pairs)

    def certified_pairs(self) -> list[tuple[str, str]]:
        """Robot self pairs answered from the per-robot tables of proven-free joint-angle cells (see ``certify``)."""
        self._ensure()
        return self._owner_pairs(k for k, _ in self._certs)

    def pair_names(self) -> list[tuple[str, str]]:
        """The checked pairs by owner name (duplicates removed)."""
        self._ensure()
        return self._owner_pairs(range(len(self._model.pairs)))
