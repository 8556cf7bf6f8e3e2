"""Singularity-aware inverse kinematics on the CasADi kinematics of :mod:`planning.symbolic`.

Two CasADi solvers behind one interface (``IKConfig.solver``):

- ``"lm"`` (default): a damped Gauss-Newton (Levenberg-Marquardt) iteration with the damping of
  Sugihara (2011, "Solvability-unconcerned inverse kinematics by the Levenberg-Marquardt method":
  lambda = E + bias, E the weighted squared pose error), the step capped at 0.5 rad and
  projected onto the joint limits. One iteration is a CasADi ``SX`` graph (FK, geometric
  Jacobian, 6x6 solve) and ``Function.fold`` runs a chunk of iterations in one call, so one
  seed costs a few hundred microseconds.
- ``"ipopt"``: IPOPT on a soft pose cost (squared position error plus weighted rotation error,
  tiny regularisation towards the seed) with the joint limits as bounds. Slower per seed
  (measured with ``megapick bench ik --solver ipopt``, see ``docs/ik.md``).

Targets are a full 6-D pose or, with ``free_yaw``, a pose whose rotation about the tool z axis
is free (the tool z must match the target's z: top-down grasps of symmetric blocks).

Seeds are tried in this order: ``q_current`` (if given), then, for an arm with a UR-type geometry
(detected from the model by :mod:`planning.ik_closed_form`), its closed-form solutions nearest
the reference first, each polished by the same solver; then the robot's home and random
configurations drawn once from ``numpy.random.default_rng(IKConfig.seed)`` (the same seeds on
every call, so a solve is deterministic). The closed-form solutions are all the branches of a
full pose, so home and the random seeds run only when they found nothing (other arms, poses
outside the limits or out of reach, degenerate poses). With a free yaw the solutions form a
family: ``q_current`` and home come first, then the closed-form seeds, then the random ones.
:meth:`IKSolver.solve` stops at the first solution whose ``sigma_min`` clears the margin;
:meth:`IKSolver.solve_all` tries every seed and returns the distinct branches (joint distance
above ``IKConfig.distinct`` after wrapping revolute joints modulo 2 pi), ranked by the margin
first and then by closeness to ``q_current`` (or home). Revolute solutions are shifted by
multiples of 2 pi, inside the limits, to lie closest to that reference.

Example:
    >>> ik = IKSolver(robot, IKConfig())
    >>> res = ik.solve(T_target, q_current=q)
    >>> if res.ok: q_goal = res.q
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from enum import Enum

import casadi as ca
import numpy as np

from planning.errors import PlanningError
from planning.ik_closed_form import ClosedFormIK
from planning.robot import RobotModel
from planning.symbolic import SymbolicKinematics

log = logging.getLogger(__name__)

__all__ = ["IKConfig", "IKResult", "IKSolver", "IKStatus", "pose_error", "wrapped_distance"]

_SOLVERS = ("lm", "ipopt")
_UNBOUNDED = 1e6
_TWO_PI = 2 * np.pi
_LIMIT_SLACK = 1e-9  # rad or m: how far outside its limits a joint may lie and still count as inside
_POLISH_ITERATIONS = 2  # LM iterations of the first call from a closed-form seed (already exact to round-off)


class IKStatus(Enum):
    """Outcome of an IK solve."""

    CONVERGED = "converged"  # pose within tolerance, sigma_min above the margin, within limits
    UNREACHABLE = "unreachable"  # no seed reached the pose within tolerance
    SINGULAR = "singular"  # solutions exist, but all have sigma_min below the margin
    LIMITS = "limits"  # the pose is reachable only with joints outside their limits


@dataclass(frozen=True)
class IKConfig:
    """Settings of :class:`IKSolver`.

    Attributes:
        seeds: random seeds tried after ``q_current`` and home.
        tol_pos: position tolerance (m).
        tol_rot: rotation tolerance (rad): rotation angle of the error, or the tool-axis angle with free yaw.
        sigma_min_margin: smallest acceptable sigma_min of the tool Jacobian (m/rad or 1/rad mixed, as
            ``RobotModel.sigma_min``).
        max_iter: iteration limit per seed.
        seed: seed of the random generator that draws the random seeds.
        solver: ``"lm"`` (CasADi Levenberg-Marquardt, default) or ``"ipopt"``.
        rot_weight: weight (m/rad) of the rotation error against the position error.
        distinct: joint distance (rad, 2-norm after wrapping) above which two solutions are distinct branches.
        chunk: LM iterations per CasADi call between convergence checks.
        closed_form: seed with the closed-form solutions when the arm has a UR-type geometry
            (:mod:`planning.ik_closed_form`); other arms take the general seeds either way.
    """

    seeds: int = 16
    tol_pos: float = 1e-4
    tol_rot: float = 1e-3
    sigma_min_margin: float = 0.02
    max_iter: int = 100
    seed: int = 0
    solver: str = "lm"
    rot_weight: float = 0.2
    distinct: float = 0.1
    chunk: int = 10
    closed_form: bool = True

    def __post_init__(self) -> None:
        if self.solver not in _SOLVERS:
            raise PlanningError(f"IKConfig.solver must be one of {_SOLVERS}, got {self.solver!r}")
        for name in ("tol_pos", "tol_rot", "rot_weight", "distinct"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise PlanningError(f"IKConfig.{name} must be positive and finite, got {v}")
        if not (np.isfinite(self.sigma_min_margin) and self.sigma_min_margin >= 0):
            raise PlanningError(f"IKConfig.sigma_min_margin must be >= 0, got {self.sigma_min_margin}")
        for name in ("seeds", "max_iter", "chunk"):
            v = getattr(self, name)
            if int(v) != v or v < (0 if name == "seeds" else 1):
                raise PlanningError(
                    f"IKConfig.{name} must be a {'non-negative' if name == 'seeds' else 'positive'} int, got {v}"
                )


@dataclass(frozen=True)
class IKResult:
    """Result of an IK solve.

    Attributes:
        status: see :class:`IKStatus`.
        q: the chosen configuration ``(n,)`` (rad), or None when no solution reached the tolerance
            (``UNREACHABLE``/``LIMITS``); with ``SINGULAR`` it is the best (largest sigma_min) one.
        pos_error: position error of ``q`` (m); of the best attempt when ``q`` is None.
        rot_error: rotation error of ``q`` (rad); tool-axis angle with free yaw.
        sigma_min: smallest singular value of the Jacobian at ``q`` (nan when ``q`` is None).
        solve_time: wall time of the whole solve (s).
        branches: the distinct solutions found (each ``(n,)``), ranked best first; ``q`` is the first
            when the status is CONVERGED or SINGULAR.
        reason: a human-readable sentence.
        seeds_tried: how many seeds were run.
        iterations: solver iterations over all seeds.
        free_yaw: whether the rotation about the tool z was free.
    """

    status: IKStatus
    q: np.ndarray | None
    pos_error: float
    rot_error: float
    sigma_min: float
    solve_time: float
    branches: list[np.ndarray] = field(default_factory=list)
    reason: str = ""
    seeds_tried: int = 0
    iterations: int = 0
    free_yaw: bool = False

    @property
    def ok(self) -> bool:
        """True when the status is CONVERGED."""
        return self.status is IKStatus.CONVERGED


def wrapped_distance(a: np.ndarray, b: np.ndarray, revolute: np.ndarray) -> float:
    """2-norm of ``a - b`` (rad/m) with revolute coordinates compared modulo 2 pi."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d = np.where(revolute, (d + np.pi) % (2 * np.pi) - np.pi, d)
    return float(np.linalg.norm(d))


def pose_error(T: np.ndarray, T_target: np.ndarray, free_yaw: bool = False) -> tuple[float, float]:
    """Position error (m) and rotation error (rad) of pose ``T`` (4, 4) against ``T_target`` (4, 4).

    With ``free_yaw`` the rotation error is the angle between the two z axes.
    """
    ep = float(np.linalg.norm(T[:3, 3] - T_target[:3, 3]))
    if free_yaw:
        c = float(np.dot(T[:3, 2], T_target[:3, 2]))
        s = float(np.linalg.norm(np.cross(T[:3, 2], T_target[:3, 2])))
        return ep, float(np.arctan2(s, c))
    Rr = T[:3, :3].T @ T_target[:3, :3]
    v = 0.5 * np.array([Rr[2, 1] - Rr[1, 2], Rr[0, 2] - Rr[2, 0], Rr[1, 0] - Rr[0, 1]])
    return ep, float(np.arctan2(np.linalg.norm(v), 0.5 * (np.trace(Rr) - 1.0)))


@dataclass
class _Attempt:
    q: np.ndarray
    pos_error: float
    rot_error: float
    iterations: int
    within_limits: bool = True


@dataclass
class _Search:
    """What the seeds of one solve found: the branches ``(q, pos_error, rot_error, sigma_min)`` and counters."""

    ref: np.ndarray
    found: list[tuple[np.ndarray, float, float, float]] = field(default_factory=list)
    best_fail: _Attempt | None = None
    tried: int = 0
    iterations: int = 0


class IKSolver:
    """Multi-seed, branch-enumerating IK for one frame of a :class:`RobotModel`.

    Args:
        robot: the robot model (its ``lower``/``upper`` limits are the bounds).
        config: solver settings.
        frame: the frame to place; default the robot's tool frame.
        kinematics: an existing :class:`SymbolicKinematics` of ``robot`` to reuse.
    """

    def __init__(
        self,
        robot: RobotModel,
        config: IKConfig | None = None,
        frame: str | None = None,
        kinematics: SymbolicKinematics | None = None,
    ) -> None:
        self.robot = robot
        self.config = config if config is not None else IKConfig()
        self.frame = frame if frame is not None else robot.tool_frame
        self.frame_id = robot.frame_id(self.frame)
        self.kin = kinematics if kinematics is not None else SymbolicKinematics(robot)
        self.n = robot.n
        self.lower = np.asarray(robot.lower, float).copy()
        self.upper = np.asarray(robot.upper, float).copy()
        self.revolute = self.kin.revolute_mask
        self._lower_list, self._upper_list = self.lower.tolist(), self.upper.tolist()
        self._lower_slack = [x - _LIMIT_SLACK for x in self._lower_list]
        self._upper_slack = [x + _LIMIT_SLACK for x in self._upper_list]
        self._revolute_indices = [int(i) for i in np.flatnonzero(self.revolute)]
        self.closed_form = ClosedFormIK.detect(robot, self.frame) if self.config.closed_form else None
        # the random seeds are the same on every call: drawn once
        rng = np.random.default_rng(self.config.seed)
        self._random_seeds = [rng.uniform(self.lower, self.upper) for _ in range(self.config.seeds)]
        self._build()
        log.debug(
            "IK on frame %s with %s, %s closed-form seeds",
            self.frame,
            self.config.solver,
            "with" if self.closed_form is not None else "without",
        )

    # --- CasADi graphs ---------------------------------------------------------------------------
    def _build(self) -> None:
        cfg = self.config
        q = self.kin.q
        n = self.n
        R, p = self.kin.pose(self.frame)
        J = self.kin.jacobian_expr(self.frame)
        # parameters: target position (3), target rotation column-major (9), lower (n), upper (n)
        P = ca.SX.sym("P", 12 + 2 * n)
        pt, Rt = P[0:3], ca.reshape(P[3:12], 3, 3)
        lo, hi = P[12 : 12 + n], P[12 + n : 12 + 2 * n]
        w = cfg.rot_weight
        wvec = ca.DM([1.0, 1.0, 1.0, w, w, w])

        def log_error(v: ca.SX, c: ca.SX) -> ca.SX:
            s = ca.norm_2(v)
            th = ca.atan2(s, c)
            return ca.if_else(s > 1e-12, th / ca.fmax(s, 1e-12), 1.0) * v

        # full pose: rotation error log(Rt R^T) in world axes
        Re = ca.mtimes(Rt, R.T)
        v_full = 0.5 * ca.vertcat(Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1])
        er_full = log_error(v_full, 0.5 * (ca.trace(Re) - 1))
        # free yaw: rotate the tool z onto the target z; angular rows projected off the tool z
        z, zt = R[:, 2], Rt[:, 2]
        er_yaw = log_error(ca.cross(z, zt), ca.dot(z, zt))
        Jang_yaw = ca.mtimes(ca.SX.eye(3) - ca.mtimes(z, z.T), J[3:6, :])

        self._lm: dict[bool, ca.Function] = {}
        self._lm_polish: dict[bool, ca.Function] = {}
        self._ipopt: dict[bool, ca.Function] = {}
        for free_yaw, er, Jang in ((False, er_full, J[3:6, :]), (True, er_yaw, Jang_yaw)):
            e = ca.vertcat(pt - p, er) * wvec
            Jw = ca.vertcat(J[0:3, :], Jang) * ca.repmat(wvec, 1, n)
            E = 0.5 * ca.sumsqr(e)
            H = ca.mtimes(Jw.T, Jw) + (E + 1e-9) * ca.SX.eye(n)
            dq = ca.solve(H, ca.mtimes(Jw.T, e))
            dq = dq * ca.fmin(1.0, 0.5 / ca.fmax(ca.norm_2(dq), 1e-12))
            q_next = ca.fmin(ca.fmax(q + dq, lo), hi)
            step = ca.Function("ik_lm_step", [q, P], [q_next])
            self._lm[free_yaw] = step.fold(cfg.chunk)
            self._lm_polish[free_yaw] = step.fold(_POLISH_ITERATIONS)
            if cfg.solver == "ipopt":
                rot_cost = ca.sumsqr(z - zt) if free_yaw else 0.5 * ca.sumsqr(R - Rt)
                q0 = ca.SX.sym("q0", n)
                cost = ca.sumsqr(p - pt) + w * w * rot_cost + 1e-10 * ca.sumsqr(q - q0)
                nlp = {"x": q, "p": ca.vertcat(P[0:12], q0), "f": cost}
                opts = {
                    "print_time": False,
                    "ipopt.print_level": 0,
                    "ipopt.sb": "yes",
                    "ipopt.tol": 1e-12,
                    "ipopt.max_iter": int(cfg.max_iter),
                }
                self._ipopt[free_yaw] = ca.nlpsol("ik_ipopt_yaw" if free_yaw else "ik_ipopt", "ipopt", nlp, opts)

    # --- one seed --------------------------------------------------------------------------------
    def _errors(self, q: np.ndarray, T_target: np.ndarray, free_yaw: bool) -> tuple[float, float]:
        return pose_error(self.robot.fk(q, self.frame_id), T_target, free_yaw)

    def _converged(self, ep: float, er: float) -> bool:
        return ep <= self.config.tol_pos and er <= self.config.tol_rot

    def _run_seed(
        self, seed: np.ndarray, T_target: np.ndarray, free_yaw: bool, bounded: bool = True, polish: bool = False
    ) -> _Attempt:
        """Solve from one seed (n,). With ``polish`` (a closed-form seed) the first LM call runs only
        ``_POLISH_ITERATIONS`` iterations, then the usual chunks follow if the pose is not reached yet."""
        cfg = self.config
        lo = self.lower if bounded else np.full(self.n, -_UNBOUNDED)
        hi = self.upper if bounded else np.full(self.n, _UNBOUNDED)
        q = np.clip(np.asarray(seed, float), lo, hi)
        if cfg.solver == "ipopt":
            par = np.concatenate([T_target[:3, 3], T_target[:3, :3].ravel(order="F"), q])
            sol = self._ipopt[free_yaw](x0=q, p=par, lbx=lo, ubx=hi)
            q = np.asarray(sol["x"], float).ravel()
            it = int(self._ipopt[free_yaw].stats().get("iter_count", 0))
            ep, er = self._errors(q, T_target, free_yaw)
            return _Attempt(q, ep, er, it)
        par = np.concatenate([T_target[:3, 3], T_target[:3, :3].ravel(order="F"), lo, hi])
        it = 0
        ep = er = np.inf
        best = np.inf
        w = cfg.rot_weight
        while it < cfg.max_iter:
            first_polish = polish and it == 0
            fold = self._lm_polish[free_yaw] if first_polish else self._lm[free_yaw]
            q = fold(q, par).full().ravel()
            it += _POLISH_ITERATIONS if first_polish else cfg.chunk
            ep, er = self._errors(q, T_target, free_yaw)
            if self._converged(ep, er):
                break
            E = ep * ep + (w * er) ** 2
            if best * 0.98 < E:  # stalled in a local minimum (or the pose is out of reach)
                break
            best = E
        return _Attempt(q, ep, er, it)

    # --- seeds and branches ----------------------------------------------------------------------
    def _seeds(self, q_current: np.ndarray | None) -> list[np.ndarray]:
        """The general seeds: ``q_current`` (if given), home, then the random configurations."""
        seeds = [] if q_current is None else [q_current]
        seeds.append(np.clip(self.robot.home, self.lower, self.upper))
        seeds.extend(self._random_seeds)
        return seeds

    def _nearest_inside(self, solutions: np.ndarray, ref: np.ndarray) -> list[np.ndarray]:
        """Solutions ``(k, n)`` shifted by 2 pi k towards ``ref`` (n,), those inside the limits, nearest first."""
        inside = [q for q in (self._shift(s, ref) for s in solutions) if q is not None]
        if len(inside) < 2:
            return inside
        order = np.argsort(np.linalg.norm(np.array(inside) - ref, axis=1), kind="stable")
        return [inside[i] for i in order]

    def _shift(self, q: np.ndarray, ref: np.ndarray) -> np.ndarray | None:
        """Equivalent of ``q`` (revolute joints shifted by 2 pi k) closest to ``ref`` inside the limits, or None.

        Each revolute joint takes, of its values shifted by 2 pi (k - 1), 2 pi k and 2 pi (k + 1) (k the rounded
        turns to ``ref``), the one inside the limits closest to ``ref`` (the first on a tie). Plain floats: for
        six joints this is several times faster than numpy on arrays this small.
        """
        out, r = q.tolist(), ref.tolist()
        lo, hi = self._lower_slack, self._upper_slack
        for i in self._revolute_indices:
            k = round((r[i] - out[i]) / _TWO_PI)
            best = None
            for turns in (k - 1, k, k + 1):
                c = out[i] + _TWO_PI * turns
                if lo[i] <= c <= hi[i] and (best is None or abs(c - r[i]) < abs(best - r[i])):
                    best = c
            if best is None:
                return None
            out[i] = best
        for i, x in enumerate(out):
            if not lo[i] <= x <= hi[i]:
                return None
            out[i] = min(max(x, self._lower_list[i]), self._upper_list[i])
        return np.array(out)

    def _check(self, T_target: np.ndarray, q_current) -> tuple[np.ndarray, np.ndarray | None]:
        T = np.asarray(T_target, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PlanningError(f"IK target must be a finite (4, 4) pose, got shape {T.shape}: {T}")
        R = T[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise PlanningError(f"IK target rotation is not a rotation matrix: {R}")
        qc = None
        if q_current is not None:
            qc = np.asarray(q_current, dtype=float)
            if qc.shape != (self.n,) or not np.all(np.isfinite(qc)):
                raise PlanningError(f"q_current must be a finite ({self.n},) array, got {q_current}")
        return T, qc

    def _try_seed(
        self, search: _Search, seed: np.ndarray, T_target: np.ndarray, free_yaw: bool, polish: bool = False
    ) -> bool:
        """Run one seed and add its solution to ``search`` if it is a new branch; True if it clears the margin."""
        att = self._run_seed(seed, T_target, free_yaw, polish=polish)
        search.tried += 1
        search.iterations += att.iterations
        if not self._converged(att.pos_error, att.rot_error):
            best = search.best_fail
            if best is None or att.pos_error + att.rot_error < best.pos_error + best.rot_error:
                search.best_fail = att
            return False
        q = self._shift(att.q, search.ref)
        if q is None or self._known_branch(search, q):
            return False
        sig = self.robot.sigma_min(q, self.frame_id)
        search.found.append((q, att.pos_error, att.rot_error, sig))
        return sig >= self.config.sigma_min_margin

    def _known_branch(self, search: _Search, q: np.ndarray) -> bool:
        return any(wrapped_distance(q, f[0], self.revolute) <= self.config.distinct for f in search.found)

    def _search(self, T_target: np.ndarray, q_current: np.ndarray | None, free_yaw: bool, stop_early: bool) -> _Search:
        """Run the seeds in order until one clears the margin (``stop_early``) or all have run.

        Full pose: ``q_current``, the closed-form solutions (nearest to the reference first), then home and the
        random seeds. The closed-form solutions are all the pose's branches: when there are some and a branch
        was found, the general seeds cannot add another and are skipped. Otherwise (no closed form for this
        arm, none inside the limits, a degenerate pose) the general seeds run as for any arm.

        Free yaw: the solutions form a family, of which the closed form gives the members at the target's own
        yaw: ``q_current`` and home come first (their solutions keep a yaw close to theirs), then the
        closed-form seeds, then the random ones.
        """
        ref = q_current if q_current is not None else np.clip(self.robot.home, self.lower, self.upper)
        search = _Search(ref=ref)
        first = [] if q_current is None else [q_current]
        if free_yaw:
            first.append(np.clip(self.robot.home, self.lower, self.upper))
        for seed in first:
            if self._try_seed(search, seed, T_target, free_yaw) and stop_early:
                return search
        solutions = self.closed_form.solutions(T_target) if self.closed_form is not None else np.empty((0, self.n))
        for seed in self._nearest_inside(solutions, ref):
            if self._known_branch(search, seed):  # the branch of q_current, or a double root
                continue
            if self._try_seed(search, seed, T_target, free_yaw, polish=True) and stop_early:
                return search
        if len(solutions) and search.found and not free_yaw:
            return search
        for seed in self._random_seeds if free_yaw else self._seeds(None):
            if self._try_seed(search, seed, T_target, free_yaw) and stop_early:
                break
        return search

    def _enumerate(
        self, T_target, q_current, free_yaw: bool, stop_early: bool
    ) -> tuple[list[IKResult], int, int, _Attempt | None]:
        cfg = self.config
        search = self._search(T_target, q_current, free_yaw, stop_early)
        ref, found, tried, iters = search.ref, search.found, search.tried, search.iterations
        margin = cfg.sigma_min_margin
        found.sort(key=lambda f: (f[3] < margin, float(np.linalg.norm(f[0] - ref)) if f[3] >= margin else -f[3]))
        branches = [f[0] for f in found]
        results = []
        for q, ep, er, sig in found:
            status = IKStatus.CONVERGED if sig >= margin else IKStatus.SINGULAR
            reason = (
                f"converged: pose error {ep * 1e3:.3g} mm / {er * 1e3:.3g} mrad, sigma_min {sig:.3g}"
                if status is IKStatus.CONVERGED
                else f"sigma_min {sig:.3g} below the margin {margin:.3g} (near a singularity)"
            )
            results.append(IKResult(status, q, ep, er, sig, 0.0, branches, reason, tried, iters, free_yaw))
        return results, tried, iters, search.best_fail

    def _failure(self, T_target, q_current, free_yaw, tried, iters, best: _Attempt | None, t0: float) -> IKResult:
        # can the pose be reached with the limits removed? then the limits are what stops it
        ep = best.pos_error if best is not None else np.inf
        er = best.rot_error if best is not None else np.inf
        for seed in self._seeds(q_current)[:3]:
            att = self._run_seed(seed, T_target, free_yaw, bounded=False)
            tried += 1
            iters += att.iterations
            if not self._converged(att.pos_error, att.rot_error):
                continue
            ref = q_current if q_current is not None else self.robot.home
            shifted = self._shift(att.q, ref)
            if shifted is not None:  # the bounded solves got stuck at a bound; the wrapped solution is inside
                sig = self.robot.sigma_min(shifted, self.frame_id)
                ok = sig >= self.config.sigma_min_margin
                return IKResult(
                    IKStatus.CONVERGED if ok else IKStatus.SINGULAR,
                    shifted,
                    att.pos_error,
                    att.rot_error,
                    sig,
                    time.perf_counter() - t0,
                    [shifted],
                    "converged (unbounded seed, wrapped into the limits)"
                    if ok
                    else f"sigma_min {sig:.3g} below the margin {self.config.sigma_min_margin:.3g}",
                    tried,
                    iters,
                    free_yaw,
                )
            bad = [
                f"{self.robot.joint_names[i]}={att.q[i]:.3f}"
                for i in range(self.n)
                if att.q[i] < self.lower[i] or att.q[i] > self.upper[i]
            ]
            return IKResult(
                IKStatus.LIMITS,
                None,
                ep,
                er,
                float("nan"),
                time.perf_counter() - t0,
                [],
                f"pose reachable only outside the joint limits ({', '.join(bad)})",
                tried,
                iters,
                free_yaw,
            )
        reason = (
            f"no seed of {tried} reached the pose: best error {ep * 1e3:.3g} mm / {er * 1e3:.3g} mrad "
            f"(tolerance {self.config.tol_pos * 1e3:.3g} mm / {self.config.tol_rot * 1e3:.3g} mrad)"
        )
        return IKResult(
            IKStatus.UNREACHABLE,
            None,
            ep,
            er,
            float("nan"),
            time.perf_counter() - t0,
            [],
            reason,
            tried,
            iters,
            free_yaw,
        )

    # --- public ----------------------------------------------------------------------------------
    def refine(self, T_target: np.ndarray, q_seed: np.ndarray, free_yaw: bool = False) -> IKResult:
        """One warm-started solve from ``q_seed`` alone: no other seeds, no 2 pi shifting.

        Used to follow a path of nearby targets (Cartesian lines), where the branch of the seed must be kept.

        Args:
            T_target: world pose (4, 4) of the frame.
            q_seed: the starting configuration (n,) (rad), typically the solution of the previous target.
            free_yaw: leave the rotation about the tool z axis free.

        Returns:
            An :class:`IKResult` with status CONVERGED, SINGULAR (sigma_min below the margin) or UNREACHABLE
            (``q`` None, the pose error of the attempt given).
        """
        t0 = time.perf_counter()
        T, qs = self._check(T_target, q_seed)
        if qs is None:
            raise PlanningError("refine needs a seed configuration q_seed")
        att = self._run_seed(qs, T, free_yaw)
        dt = time.perf_counter() - t0
        if not self._converged(att.pos_error, att.rot_error):
            reason = (
                f"did not converge from the seed: error {att.pos_error * 1e3:.3g} mm / {att.rot_error * 1e3:.3g} mrad"
            )
            return IKResult(
                IKStatus.UNREACHABLE,
                None,
                att.pos_error,
                att.rot_error,
                float("nan"),
                dt,
                [],
                reason,
                1,
                att.iterations,
                free_yaw,
            )
        sig = self.robot.sigma_min(att.q, self.frame_id)
        ok = sig >= self.config.sigma_min_margin
        reason = "converged" if ok else f"sigma_min {sig:.3g} below the margin {self.config.sigma_min_margin:.3g}"
        status = IKStatus.CONVERGED if ok else IKStatus.SINGULAR
        return IKResult(
            status, att.q, att.pos_error, att.rot_error, sig, dt, [att.q], reason, 1, att.iterations, free_yaw
        )

    def solve(self, T_target: np.ndarray, q_current: np.ndarray | None = None, free_yaw: bool = False) -> IKResult:
        """Solve for one configuration placing the frame at ``T_target``.

        Seeds are tried until one solution has sigma_min above the margin (then it is returned).

        Args:
            T_target: world pose (4, 4) of the frame.
            q_current: the current configuration (n,) (rad): tried first and used to pick the branch.
            free_yaw: leave the rotation about the tool z axis free.

        Returns:
            An :class:`IKResult`; ``q`` is None unless the status is CONVERGED or SINGULAR.
        """
        t0 = time.perf_counter()
        T, qc = self._check(T_target, q_current)
        results, tried, iters, best = self._enumerate(T, qc, free_yaw, stop_early=True)
        if not results:
            return self._failure(T, qc, free_yaw, tried, iters, best, t0)
        r = results[0]
        return replace(r, solve_time=time.perf_counter() - t0, seeds_tried=tried, iterations=iters)

    def solve_all(
        self, T_target: np.ndarray, q_current: np.ndarray | None = None, free_yaw: bool = False
    ) -> list[IKResult]:
        """All distinct branches from every seed, best first (margin first, then closeness to ``q_current``).

        Returns:
            A non-empty list: the branches as results (status CONVERGED or SINGULAR), or a single
            failed result (UNREACHABLE / LIMITS) when no seed reached the pose.
        """
        t0 = time.perf_counter()
        T, qc = self._check(T_target, q_current)
        results, tried, iters, best = self._enumerate(T, qc, free_yaw, stop_early=False)
        if not results:
            return [self._failure(T, qc, free_yaw, tried, iters, best, t0)]
        dt = time.perf_counter() - t0
        return [replace(r, solve_time=dt, seeds_tried=tried, iterations=iters) for r in results]
