"""Trajectory optimisation (CasADi + IPOPT): shorter motions that keep clear of obstacles and singularities.

A timed trajectory (an OMPL path timed by TOPP-RA, say) is the warm start of a direct multiple-shooting
problem over ``N`` intervals of equal length ``h = T / N``: the unknowns are the knot positions and
velocities and a constant acceleration per interval (the double integrator is exact, so velocity bounds at
the knots bound it everywhere). The ends are those of the warm start (position and velocity), so the
optimised piece can replace it inside a longer motion. The duration is fixed per solve: the solver is built
once and solved for the durations ``TrajOptConfig.durations`` (fractions of the warm start's) in turn; the
first answer that passes every re-check is returned. At a fixed duration the dynamics and the limits are
linear, and the objective, the mean squared acceleration relative to the limits, is convex: only the
clearance and the singularity constraints are not.

Constraints:

- joint position limits at ``subdivisions`` points per interval; velocity and acceleration limits (exact);
- clearance, at the same points: for each pair the checker checks (links and the held object against
  obstacles, link against link) whose covering spheres come within ``activation`` of contact along the warm
  start, the soft minimum of the spheres' distances (:mod:`planning.collision.clearance`) at least
  ``clearance_margin``; within ``end_zone`` of either end at least the warm start's value where that is less
  (near a grasp the fingers must come close);
- singularity: ``sigma_min(J) >= sigma_margin`` at the knots where the warm start's is below
  ``sigma_activation``, written exactly as ``J J^T - m^2 I = L L^T`` with ``L`` lower triangular and a
  non-negative diagonal (extra unknowns: a symmetric matrix is positive semidefinite exactly when it has
  such a factor). When an end itself is below the margin, the floor is the warm start's value.

The result is re-measured by the non-differentiable checks: limits at 1 kHz, collisions densely with the
checker, the clearance (coal's distance where the spheres come closest) and ``sigma_min`` along the samples.
A candidate that passes them and is shorter than the warm start (or lifts a warm start that breaks the
``sigma_min`` margin back to it, at most ``max_slowdown`` slower) is ``IMPROVED``; otherwise the warm
start is returned, with the reason, so the optimiser never makes a plan worse. Every budget is an IPOPT
iteration count; its CPU-time cap is a safety net that says so in the reason when it fires.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from enum import Enum

import casadi as ca
import numpy as np

from planning.collision.checker import CollisionChecker
from planning.collision.clearance import ClearanceModel
from planning.errors import PlanningError
from planning.symbolic import SymbolicKinematics
from planning.timing import Limits, violations
from planning.trajectory import PiecewiseAccelerationTrajectory, Trajectory

log = logging.getLogger(__name__)

__all__ = ["TrajOptConfig", "TrajOptResult", "TrajOptStatus", "TrajectoryOptimizer"]


@dataclass(frozen=True)
class TrajOptConfig:
    """Settings of the trajectory optimiser.

    Attributes:
        interval: target interval length (s); the interval count is the warm start's duration over it,
            clipped to ``[min_intervals, max_intervals]``.
        min_intervals, max_intervals: bounds on the interval count.
        clearance_margin: clearance kept by every covering sphere where the warm start had it (m).
        activation: clearance items farther than this along the whole warm start are left out (m).
        sigma_margin: ``sigma_min`` of the tool Jacobian kept where the warm start had it.
        sigma_activation: the ``sigma_min`` constraint is written at the knots where the warm start's is below
            this (elsewhere the re-check of the result watches it).
        max_iterations: IPOPT iterations (the budget: no decision depends on wall time).
        max_cpu_time: IPOPT's CPU-time cap (s), a safety net; reported in the result's reason when it fires.
        check_resolution: joint step (rad) of the dense collision re-check.
        limit_tolerance: relative excess over a velocity or acceleration limit still accepted at 1 kHz.
        min_gain: the optimised duration must be at most ``(1 - min_gain)`` times the warm start's.
        durations: the durations tried, as fractions of the warm start's, in order (the first that passes
            every re-check is returned); where the warm start breaks the ``sigma_min`` margin, 1.0 and
            ``max_slowdown`` are tried after them.
        end_zone: within this fraction of the duration from either end the clearance floor is the warm
            start's where it is below the margin (the fingers come close at a grasp or a release).
        subdivisions: clearance (and position limits) are constrained at this many points per interval.
        softmin_sharpness: the spheres of one checked pair give one constraint, the soft minimum of their
            distances with this sharpness (1/m); the floor is lowered by ``log(count) / sharpness`` so that
            the warm start keeps satisfying it.
        max_slowdown: a trajectory that lifts a warm start's ``sigma_min`` back to the margin is taken even when
            it is slower, up to this factor on the duration.
        hessian: IPOPT's ``hessian_approximation``: ``"exact"`` or ``"limited-memory"`` (L-BFGS).
    """

    interval: float = 0.12
    min_intervals: int = 6
    max_intervals: int = 20
    clearance_margin: float = 0.005
    activation: float = 0.06
    sigma_margin: float = 0.02
    sigma_activation: float = 0.15
    max_iterations: int = 150
    max_cpu_time: float = 10.0
    check_resolution: float = 0.01
    limit_tolerance: float = 1e-3
    min_gain: float = 0.0
    hessian: str = "exact"
    max_slowdown: float = 1.25
    softmin_sharpness: float = 400.0
    subdivisions: int = 4
    end_zone: float = 0.2
    durations: tuple[float, ...] = (0.8, 0.9)

    def __post_init__(self) -> None:
        positive = (
            "interval",
            "softmin_sharpness",
            "activation",
            "sigma_activation",
            "max_cpu_time",
            "check_resolution",
        )
        for name in positive:
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise PlanningError(f"TrajOptConfig.{name} must be positive and finite, got {v}")
        if not self.durations or not all(0 < x <= 1 for x in self.durations):
            raise PlanningError(f"TrajOptConfig.durations must be fractions in (0, 1], got {self.durations}")
        for name in ("clearance_margin", "sigma_margin", "limit_tolerance", "min_gain", "end_zone"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise PlanningError(f"TrajOptConfig.{name} must be >= 0 and finite, got {v}")
        if not 2 <= self.min_intervals <= self.max_intervals:
            raise PlanningError(
                f"TrajOptConfig needs 2 <= min_intervals <= max_intervals, got {self.min_intervals}, "
                f"{self.max_intervals}"
            )
        if not (np.isfinite(self.max_slowdown) and self.max_slowdown >= 1):
            raise PlanningError(f"TrajOptConfig.max_slowdown must be >= 1, got {self.max_slowdown}")
        if self.hessian not in ("exact", "limited-memory"):
            raise PlanningError(f"TrajOptConfig.hessian must be 'exact' or 'limited-memory', got {self.hessian!r}")
        if self.subdivisions < 1:
            raise PlanningError(f"TrajOptConfig.subdivisions must be >= 1, got {self.subdivisions}")
        if self.max_iterations < 1:
            raise PlanningError(f"TrajOptConfig.max_iterations must be >= 1, got {self.max_iterations}")
        if self.min_gain >= 1:
            raise PlanningError(f"TrajOptConfig.min_gain must be < 1, got {self.min_gain}")


class TrajOptStatus(Enum):
    """Outcome of one optimisation."""

    IMPROVED = "improved"  # shorter (or back within the sigma_min margin), and it passed every re-check
    KEPT = "kept"  # the solver's answer failed a re-check or was not shorter: the warm start is returned
    SOLVER_FAILED = "solver_failed"  # IPOPT did not converge (infeasible, iteration or CPU budget)
    INVALID_START = "invalid_start"  # the warm start itself collides or breaks a limit


@dataclass
class TrajOptResult:
    """What one optimisation returned.

    Attributes:
        status: the outcome.
        trajectory: the optimised trajectory when ``IMPROVED``, else the warm start.
        warm_duration: the warm start's duration (s).
        duration: the returned trajectory's duration (s).
        min_sigma: smallest ``sigma_min`` along the returned trajectory (100 Hz samples).
        min_clearance: smallest distance to an obstacle along it (m, 100 Hz samples, the checker's).
        solve_s: wall time of building and solving the problem (s).
        iterations: IPOPT iterations.
        reason: why (the solver's return status, the re-check that failed, or the gain).
        details: the optimised candidate's figures when it was not kept (duration, min_sigma, min_clearance).
    """

    status: TrajOptStatus
    trajectory: Trajectory
    warm_duration: float
    duration: float
    min_sigma: float
    min_clearance: float
    solve_s: float
    iterations: int
    reason: str
    details: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when a trajectory is returned that passed every check (the optimised or the warm start)."""
        return self.status in (TrajOptStatus.IMPROVED, TrajOptStatus.KEPT, TrajOptStatus.SOLVER_FAILED)

    @property
    def improved(self) -> bool:
        return self.status is TrajOptStatus.IMPROVED


def _rest_to_rest_bound(dq: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> float:
    """The shortest duration (s) of a rest-to-rest move by ``dq`` (n,) under per-joint limits: the slowest
    joint's own bang-bang (or trapezoidal) profile."""
    d = np.abs(dq)
    ramp = vmax**2 / amax  # distance of a full speed-up and slow-down
    t = np.where(d <= ramp, 2 * np.sqrt(d / amax), d / vmax + vmax / amax)
    return float(t.max())


def _softmin(d: ca.SX, sharpness: float) -> ca.SX:
    """``-log(sum(exp(-sharpness d))) / sharpness``: at most ``min(d)``, at least that minus
    ``log(len(d)) / sharpness``."""
    lo = ca.mmin(d)
    return lo - ca.log(ca.sum1(ca.exp(-sharpness * (d - lo)))) / sharpness


def _cholesky(G: np.ndarray, tri: list[tuple[int, int]]) -> list[float]:
    """The lower-triangular entries ``tri`` of a Cholesky factor of ``G`` (m, m), made definite if need be."""
    w, U = np.linalg.eigh((G + G.T) / 2)
    G = (U * np.maximum(w, 1e-10)) @ U.T
    L = np.linalg.cholesky(G + 1e-12 * np.eye(G.shape[0]))
    return [float(L[i, j]) for i, j in tri]


class _Problem:
    """The NLP in CasADi SX: the trajectory unknowns first (knot positions, velocities, accelerations; each
    knot's joints contiguous), then any extra unknowns; the duration ``T`` is the parameter; bounds and
    constraints collected."""

    def __init__(self, n: int, N: int) -> None:
        self.n, self.N = n, N
        self.Q = ca.SX.sym("q", n, N + 1)
        self.V = ca.SX.sym("v", n, N + 1)
        self.A = ca.SX.sym("a", n, N)
        self.T = ca.SX.sym("T")
        self._x = [ca.vec(self.Q), ca.vec(self.V), ca.vec(self.A)]
        self._size = 3 * n * (N + 1) - n
        self._x0: list[np.ndarray] = []
        self._g: list[ca.SX] = []
        self._lbg: list[np.ndarray] = []
        self._ubg: list[np.ndarray] = []
        self._bounds: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def index(self, which: str, k: int) -> np.ndarray:
        """Positions in the decision vector of knot (or interval) ``k`` of ``"q"``, ``"v"`` or ``"a"``."""
        n, N = self.n, self.N
        offset = {"q": 0, "v": n * (N + 1), "a": 2 * n * (N + 1)}[which]
        return offset + k * n + np.arange(n)

    def variable(self, size: int, start: list[float]) -> tuple[ca.SX, np.ndarray]:
        """Extra unknowns, with their start values; returns the symbols and their positions."""
        v = ca.SX.sym(f"z{len(self._x)}", size)
        self._x.append(v)
        self._x0.append(np.asarray(start, dtype=float))
        positions = self._size + np.arange(size)
        self._size += size
        return v, positions

    def bound(self, index: np.ndarray, lo, hi) -> None:
        """Simple bounds on the unknowns at ``index`` (positions in the decision vector)."""
        size = len(index)
        lo_a = np.broadcast_to(np.asarray(lo, dtype=float), (size,))
        hi_a = np.broadcast_to(np.asarray(hi, dtype=float), (size,))
        self._bounds.append((np.asarray(index, dtype=int), lo_a, hi_a))

    def equal(self, g: ca.SX) -> None:
        self.inequality(g, 0.0, 0.0)

    def inequality(self, g: ca.SX, lo, hi) -> None:
        size = g.numel()
        self._g.append(ca.vec(g))
        self._lbg.append(np.broadcast_to(lo, (size,)).astype(float))
        self._ubg.append(np.broadcast_to(hi, (size,)).astype(float))

    def build(self, f: ca.SX, opts: dict) -> None:
        """The solver of objective ``f`` under the collected constraints (once; then :meth:`run` per duration)."""
        x = ca.vertcat(*self._x)
        self._lbx = np.full(x.numel(), -np.inf)
        self._ubx = np.full(x.numel(), np.inf)
        for index, lo, hi in self._bounds:
            self._lbx[index] = np.maximum(self._lbx[index], lo)
            self._ubx[index] = np.minimum(self._ubx[index], hi)
        nlp = {"x": x, "p": self.T, "f": f, "g": ca.vertcat(*self._g)}
        self._solver = ca.nlpsol("trajopt", "ipopt", nlp, opts)

    def run(self, start: np.ndarray, duration: float) -> tuple[np.ndarray | None, dict]:
        """Solve for one duration from the trajectory start values ``start``; (solution or None, IPOPT stats)."""
        x0 = np.concatenate([start, *self._x0]) if self._x0 else start
        out = self._solver(
            x0=np.clip(x0, self._lbx, self._ubx),
            p=duration,
            lbx=self._lbx,
            ubx=self._ubx,
            lbg=np.concatenate(self._lbg),
            ubg=np.concatenate(self._ubg),
        )
        stats = self._solver.stats()
        if not stats.get("success", False):
            return None, stats
        return np.asarray(out["x"]).ravel(), stats

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n, N = self.n, self.N
        a, b, c = n * (N + 1), 2 * n * (N + 1), 2 * n * (N + 1) + n * N
        return x[:a].reshape(N + 1, n), x[a:b].reshape(N + 1, n), x[b:c].reshape(N, n)


def _sigma_points(robot, q: np.ndarray, frame: int) -> np.ndarray:
    return np.array([robot.sigma_min(x, frame) for x in q])


class TrajectoryOptimizer:
    """Optimises timed trajectories of one robot (see the module docstring).

    Args:
        kinematics: symbolic kinematics of the robot (shared with the clearance models).
        limits: velocity and acceleration limits (n,).
        config: settings.
    """

    def __init__(self, kinematics: SymbolicKinematics, limits: Limits, config: TrajOptConfig | None = None) -> None:
        self.kin = kinematics
        self.robot = kinematics.robot
        if limits.n != self.robot.n:
            raise PlanningError(f"limits are for {limits.n} joints, the robot has {self.robot.n}")
        self.limits = limits
        self.config = config if config is not None else TrajOptConfig()
        J = kinematics.jacobian_expr()
        M = ca.mtimes(J, J.T) if J.shape[0] <= J.shape[1] else ca.mtimes(J.T, J)
        self._m = int(M.shape[0])
        self._gram = ca.Function("gram", [kinematics.q], [M])

    # --- measures -----------------------------------------------------------------------------------------
    def measure(
        self,
        trajectory: Trajectory,
        checker: CollisionChecker,
        rate: float = 100.0,
        exact: int = 8,
        model: ClearanceModel | None = None,
    ) -> tuple[float, float]:
        """``(min sigma_min, min clearance to obstacles)`` along a trajectory sampled at ``rate`` Hz.

        ``model``: the checker's clearance model when the caller has it (built from the checker otherwise).

        The clearance is the checker's (coal's) distance at the ``exact`` samples where the covering spheres
        come closest to an obstacle (the spheres' distance bounds the true one from below, so the closest
        approach is among them unless the spheres' slack differs along the motion by more than their gap).
        """
        _, q, _, _ = trajectory.sample_uniform(rate)
        sig = float(_sigma_points(self.robot, q, self.robot.tool_frame_id).min())
        model = ClearanceModel(checker, self.kin) if model is None else model
        world = model.world_items
        if not world.any():
            return sig, float("inf")
        lower = model.distances(q)[:, world].min(axis=1)
        worst = np.argsort(lower)[:exact]
        clear = float(min(checker.min_distance(q[k], world_only=True) for k in worst))
        return sig, clear

    # --- the problem --------------------------------------------------------------------------------------
    def optimize(self, warm: Trajectory, checker: CollisionChecker) -> TrajOptResult:
        """Optimise ``warm`` among the checker's obstacles and held objects.

        Args:
            warm: the warm start (its ends, position and velocity, are kept).
            checker: collision checker of the move (world and attachments as they are during it).

        Returns:
            The result; ``trajectory`` is always safe to execute (the optimised one or the warm start),
            except with ``INVALID_START``.
        """
        cfg = self.config
        t0 = time.perf_counter()
        if warm.n != self.robot.n:
            raise PlanningError(f"the warm start has {warm.n} joints, the robot {self.robot.n}")
        if list(checker.robot.model.names) != list(self.robot.model.names):
            raise PlanningError("the checker's robot must have the optimiser's joints")
        dur0 = float(warm.duration)
        clearance = ClearanceModel(checker, self.kin)
        sig0, clr0 = self.measure(warm, checker, model=clearance)

        def result(status, traj, reason, iters=0, details=None, sig=sig0, clr=clr0):
            return TrajOptResult(
                status=status,
                trajectory=traj,
                warm_duration=dur0,
                duration=float(traj.duration),
                min_sigma=sig,
                min_clearance=clr,
                solve_s=time.perf_counter() - t0,
                iterations=iters,
                reason=reason,
                details=details or {},
            )

        if not dur0 > 0:
            return result(TrajOptStatus.INVALID_START, warm, "the warm start has no duration")
        _, qw, _, _ = warm.sample_uniform(250.0)
        chk = checker.check_path(qw, resolution=cfg.check_resolution)
        if not chk.ok:
            pairs = checker.colliding_pairs(chk.first_bad_q) if chk.first_bad_q is not None else []
            return result(TrajOptStatus.INVALID_START, warm, f"the warm start collides: {pairs[:3]}")

        n = self.robot.n
        N = int(np.clip(round(dur0 / cfg.interval), cfg.min_intervals, cfg.max_intervals))
        tk = np.linspace(0.0, dur0, N + 1)
        q_w, v_w, _ = warm.sample(tk)
        a_w = np.diff(v_w, axis=0) / (dur0 / N)
        S = cfg.subdivisions  # constraint points per interval
        pts_w = warm.sample(np.linspace(0.0, dur0, S * N + 1))[0]

        d_w = clearance.distances(pts_w)  # (S N + 1, items)
        active = np.nonzero(d_w.min(axis=0) < cfg.activation)[0] if len(clearance) else np.zeros(0, int)
        # one constraint per checked pair and point: the soft minimum of its spheres' distances, which never
        # exceeds their minimum (so it is conservative too)
        pairs = sorted({clearance.items[i].pair for i in active})
        groups = [np.nonzero([clearance.items[i].pair == pr for i in active])[0] for pr in pairs]
        d_fun = clearance.function(active)
        # the margin everywhere but near the ends, where the warm start may come closer (a grasp, a release)
        near_end = np.minimum(np.arange(S * N + 1), S * N - np.arange(S * N + 1)) < cfg.end_zone * S * N
        d_floor = np.stack([d_w[:, active[g]].min(axis=1) for g in groups], axis=1)
        d_floor = np.where(near_end[:, None], np.minimum(cfg.clearance_margin, d_floor), cfg.clearance_margin)
        d_floor = d_floor - 1e-4 - np.log(np.array([len(g) for g in groups])) / cfg.softmin_sharpness
        sig_w = _sigma_points(self.robot, q_w, self.robot.tool_frame_id)
        # the margin wherever the ends clear it (a warm start that dips towards a singularity is lifted out of
        # it), else never below the warm start
        ends_clear = min(sig_w[0], sig_w[-1]) >= cfg.sigma_margin
        s_floor = np.full(N + 1, cfg.sigma_margin) if ends_clear else np.minimum(cfg.sigma_margin, sig_w * 0.999)

        problem = _Problem(n, N)
        Q, V, A, T = problem.Q, problem.V, problem.A, problem.T
        h = T / N
        vmax, amax = self.limits.velocity, self.limits.acceleration
        lo, hi = self.robot.lower, self.robot.upper
        problem.bound(problem.index("q", 0), q_w[0], q_w[0])
        problem.bound(problem.index("v", 0), v_w[0], v_w[0])
        problem.bound(problem.index("q", N), q_w[-1], q_w[-1])
        problem.bound(problem.index("v", N), v_w[-1], v_w[-1])
        for k in range(N):
            problem.bound(problem.index("a", k), -amax, amax)
        for k in range(1, N):
            problem.bound(problem.index("v", k), -vmax, vmax)
            problem.bound(problem.index("q", k), lo, hi)
        for k in range(N):
            problem.equal(Q[:, k + 1] - (Q[:, k] + h * V[:, k] + 0.5 * h * h * A[:, k]))
            problem.equal(V[:, k + 1] - (V[:, k] + h * A[:, k]))
        m = self._m
        tri = [(i, j) for i in range(m) for j in range(i + 1)]
        diagonal = [e for e, (i, j) in enumerate(tri) if i == j]
        for p in range(1, S * N):
            k, mid = divmod(p, S)
            tau = mid * h / S
            qp = Q[:, k] + tau * V[:, k] + 0.5 * tau * tau * A[:, k] if mid else Q[:, k]
            if mid:
                problem.inequality(qp, lo, hi)
            if len(active):
                d = d_fun(qp)
                soft = [_softmin(d[g], cfg.softmin_sharpness) for g in groups]
                problem.inequality(ca.vertcat(*soft), d_floor[p], np.inf)
            if not mid and 0 < k < N and s_floor[k] > 0 and sig_w[k] < cfg.sigma_activation:
                start = _cholesky(np.asarray(self._gram(q_w[k])) - s_floor[k] ** 2 * np.eye(m), tri)
                L, at = problem.variable(len(tri), start)
                problem.bound(at[diagonal], 0.0, np.inf)
                Lm = ca.SX.zeros(m, m)
                for e, (i, j) in enumerate(tri):
                    Lm[i, j] = L[e]
                E = ca.mtimes(Lm, Lm.T) - self._gram(qp) + s_floor[k] ** 2 * ca.SX.eye(m)
                problem.equal(ca.vertcat(*[E[i, j] for i, j in tri]))
        rel = A / ca.DM(amax.reshape(n, 1))
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": cfg.max_iterations,
            "ipopt.max_cpu_time": cfg.max_cpu_time,
            "ipopt.tol": 1e-6,
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_iter": 5,
            "ipopt.hessian_approximation": cfg.hessian,
        }
        problem.build(ca.sumsqr(rel) / (n * N), opts)
        # no trajectory is faster than every joint's own time-optimal rest-to-rest move: shorter durations
        # are not tried (they are infeasible), the bound itself (a little above it) is
        bound = _rest_to_rest_bound(q_w[-1] - q_w[0], vmax, amax) if not (v_w[0].any() or v_w[-1].any()) else 0.0
        shorter = [x for x in cfg.durations if x * dur0 >= 1.02 * bound]
        if not shorter and 1.02 * bound < (1 - cfg.min_gain) * dur0 and bound > 0:
            shorter = [1.02 * bound / dur0]
        scales = shorter + ([1.0, cfg.max_slowdown] if sig0 < cfg.sigma_margin else [])
        iters = 0
        last = f"the warm start is within {dur0 / bound - 1:.1%} of the time-optimal bound" if bound > 0 else ""
        for scale in scales:
            start = np.concatenate([q_w.ravel(), (v_w / scale).ravel(), (a_w / scale**2).ravel()])
            x_opt, stats = problem.run(start, scale * dur0)
            iters += int(stats.get("iter_count", 0))
            if x_opt is None:
                status = str(stats.get("return_status", "unknown"))
                last = f"IPOPT at {scale:.3g} x the duration: {status}"
                if status == "Maximum_CpuTime_Exceeded":
                    last += f" (the {cfg.max_cpu_time:g} s CPU cap fired)"
                continue
            qs, vs, acc = problem.unpack(x_opt)
            Tv = scale * dur0
            cand = PiecewiseAccelerationTrajectory(np.linspace(0.0, Tv, N + 1), qs, vs, acc, tol=1e-5)
            res = self._judge(cand, warm, checker, clearance, result, iters, sig0, clr0)
            if res.improved:
                return res
            last = f"at {scale:.3g} x the duration: {res.reason}"
        return result(TrajOptStatus.SOLVER_FAILED if "IPOPT" in last else TrajOptStatus.KEPT, warm, last, iters)

    def _judge(self, cand, warm, checker, clearance, result, iters, sig0, clr0) -> TrajOptResult:
        """Re-measure the candidate with the non-differentiable checks; keep the warm start unless it passes."""
        cfg = self.config
        viol = violations(cand, self.limits, 1000.0)
        excess = max(viol["velocity"], viol["acceleration"])
        sig, clr = self.measure(cand, checker, model=clearance)
        details = {"duration": float(cand.duration), "min_sigma": sig, "min_clearance": clr}
        if excess > cfg.limit_tolerance:
            return result(TrajOptStatus.KEPT, warm, f"a limit is exceeded by {excess:.2%} at 1 kHz", iters, details)
        _, q, _, _ = cand.sample_uniform(250.0)
        if not (np.all(q >= self.robot.lower - 1e-9) and np.all(q <= self.robot.upper + 1e-9)):
            return result(TrajOptStatus.KEPT, warm, "a joint leaves its position limits", iters, details)
        chk = checker.check_path(q, resolution=cfg.check_resolution)
        if not chk.ok:
            pairs = checker.colliding_pairs(chk.first_bad_q) if chk.first_bad_q is not None else []
            return result(TrajOptStatus.KEPT, warm, f"the optimised trajectory collides: {pairs[:3]}", iters, details)
        need_sig = min(cfg.sigma_margin, sig0) - 1e-3
        if sig < need_sig:
            return result(
                TrajOptStatus.KEPT, warm, f"sigma_min {sig:.4f} between the knots, below {need_sig:.4f}", iters, details
            )
        need_clr = min(cfg.clearance_margin, clr0) - 1e-4
        if clr < need_clr:
            return result(
                TrajOptStatus.KEPT,
                warm,
                f"clearance {clr * 1000:.1f} mm, below {need_clr * 1000:.1f} mm",
                iters,
                details,
            )
        # better: shorter, or (where the warm start broke the sigma_min margin) within the margin at a bounded cost
        restored = sig0 < cfg.sigma_margin <= sig + 1e-3 and cand.duration <= cfg.max_slowdown * warm.duration
        if cand.duration > (1 - cfg.min_gain) * warm.duration and not restored:
            return result(
                TrajOptStatus.KEPT,
                warm,
                f"not shorter: {cand.duration:.3f} s against {warm.duration:.3f} s",
                iters,
                details,
            )
        what = f"sigma_min {sig0:.3f} -> {sig:.3f}, " if restored else ""
        return result(
            TrajOptStatus.IMPROVED,
            cand,
            f"{what}{cand.duration:.3f} s from {warm.duration:.3f} s",
            iters,
            details,
            sig=sig,
            clr=clr,
        )
