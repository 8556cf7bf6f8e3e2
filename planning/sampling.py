"""Sampling-based joint-space planning with OMPL 2.0.1 (nanobind bindings).

``SamplingPlanner(robot, checker, config).plan(q_start, q_goal)`` returns a :class:`PlanResult`. Pipeline:

1. start and goal are checked (limits, collisions: the reason names the colliding pairs);
2. an OMPL ``SimpleSetup`` over a ``RealVectorStateSpace`` bounded by the joint limits, with the checker as
   state validity function (and, optionally, ``sigma_min >= sigma_min_margin``). Motions are checked by
   OMPL's discrete motion validator at ``config.resolution`` rad (L2 distance between checked states; set as
   ``setStateValidityCheckingResolution(resolution / maximum_extent)``);
3. ``solve(time_limit)``: RRTConnect (and the other non-optimising planners) return at the first solution;
   asymptotically optimal planners (RRT*, BIT*, AORRTC, ...) use the whole budget and return the best path;
4. simplification on a step budget, ``simplify_steps``: ``"shortcut"`` (this module's numpy shortcutting: greedy
   vertex reduction then at most ``simplify_steps`` random shortcut attempts, every accepted segment checked at
   ``recheck_resolution``, so the shortcuts need no repair) or ``"ompl"`` (OMPL's ``PathSimplifier``: vertex
   reduction, ``simplify_steps`` partial shortcuts, a fixed number of B-spline smoothing passes); ``"auto"`` is the
   shortcutter, measured faster with paths no longer than OMPL's (``docs/planning-benchmarks.md``);
5. the path is certified free between its waypoints (``certify``, the default: conservative advancement on
   the pairs' distances, :meth:`~planning.collision.CollisionChecker.certify_path`, so that no contact hides
   between checked states), or else densely re-checked at steps of ``recheck_resolution`` rad (L-inf: no joint
   moves more than that between checked states). A segment that fails (it was checked only at the coarser
   planning resolution, or it passes closer to contact than the certificate can prove free) is re-planned
   (RRTConnect, ``REPAIR_CHECKS`` state checks, at half the re-check resolution, two passes); if the path still
   fails, the query is planned again (same resolution, then the re-check resolution) in the time left; only then
   is the status ``RECHECK_FAILED``.

Timing: ``PlanResult.total_s`` is the whole ``plan()`` call (perf_counter), with its parts ``search_s`` (the OMPL
solves), ``simplify_s`` (simplification) and ``check_s`` (start/goal checks, the direct line, the dense re-check and
the repair); the rest of the total is OMPL's set-up and release.

Budgets and caps: what a call returns depends on its input and its seed, not on how busy the machine is. The
search of a planner that stops at its first solution (RRTConnect and the other non-optimising planners) and the
simplification stop on their own (a solution found, a step budget spent); ``time_limit``, ``simplify_time`` and
the 2 s of a segment's repair are wall-clock safety caps (the repair stops on ``REPAIR_CHECKS`` state checks),
and a cap that fires is named in ``PlanResult.capped`` (the answer then depends on the machine's speed).
Asymptotically optimal planners are the exception: ``time_limit`` is their budget, they use all of it, and their
answer depends on wall time by design.

Seeding: OMPL draws the seed of every random generator it creates from one process-wide seed generator.
``ompl.util.RNG.setSeed`` re-seeds that generator even after generators were created (OMPL then logs an error,
silenced here), and every OMPL object of a query is created inside ``plan()``; so a seed (``config.seed`` or the
``seed`` argument of ``plan``) re-seeds OMPL at the start of each call (with ``seed + 1``: OMPL rejects 0) and seeds
the shortcutter's numpy generator, and the same query gives the same path whatever was planned before it (as long
as no safety cap fires: ``PlanResult.capped`` is empty). Without a seed OMPL's stream simply continues.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np

from planning.collision import CollisionChecker, PathCheck
from planning.errors import PlanningError
from planning.robot import RobotModel

log = logging.getLogger(__name__)

__all__ = ["PlanResult", "PlanStatus", "PlannerConfig", "SamplingPlanner", "path_length", "shortcut_path"]

SIMPLIFIERS = ("auto", "shortcut", "ompl", "none")
SIMPLIFY_STEPS = 200  # default shortcut attempts per path (PlannerConfig.simplify_steps)
SMOOTHING_PASSES = 3  # B-spline smoothing passes of the "ompl" simplifier
REPAIR_CHECKS = 8000  # state checks the RRTConnect re-plan of one segment that fails its check may spend
REPAIR_CAP_S = 2.0  # wall-clock safety cap of that re-plan (s; about 0.25 s idle spend REPAIR_CHECKS)


@dataclass(frozen=True)
class PlannerConfig:
    """Options of a sampling-based planner.

    The defaults are the tuned settings of ``megapick bench mbm`` (``docs/planning-benchmarks.md``): a coarse
    planning resolution (the dense re-check at ``recheck_resolution`` and its repair catch what it misses), a
    short planner range (it solves narrow passages such as the MotionBenchMaker cage) and a simplification budget
    of ``simplify_steps`` shortcut attempts (200: paths as short as 0.3 s of shortcutting gave, in about the same
    time), capped at 3 s of wall time.

    Attributes:
        planner: registry name (see ``planning.registry.PLANNERS``).
        time_limit: planning budget (s): a safety cap for planners that stop at their first solution (reported in
            ``PlanResult.capped`` when it fires), the whole budget of asymptotically optimal planners.
        resolution: motion-validity step during planning (rad, L2 between checked states).
        simplify: simplify the path found.
        simplify_time: wall-clock safety cap of the simplification (s); reported in ``PlanResult.capped`` when it
            fires before ``simplify_steps`` are spent.
        simplify_steps: simplification budget: random shortcut attempts (``"shortcut"``) or OMPL partial shortcut
            steps (``"ompl"``); the shortcutter also stops after 20 rejected attempts in a row.
        range: planner step length (rad); None keeps OMPL's default (20 % of the space's extent).
        sigma_min_margin: reject configurations whose Jacobian's smallest singular value is below this.
        seed: seed of each ``plan()`` call (>= 0): OMPL is re-seeded with it at the start of the call and the
            shortcutter draws from ``numpy.random.default_rng(seed)`` (see the module docstring); None: OMPL's
            process-wide stream continues and the shortcutter is seeded from the operating system.
        recheck_resolution: dense re-check step of the returned path (rad, L-inf), at most 0.01; with ``certify``
            also the shortcutter's step and, halved, the repair's.
        certify: prove the returned path free between its waypoints (see the module docstring); False: the
            dense re-check at ``recheck_resolution`` only, which can miss a contact between its states.
        simplifier: "auto" | "shortcut" | "ompl" | "none".
        restart: for planners that stop at their first solution, start a fresh search every ``restart``
            seconds until ``time_limit`` (the run time of RRT-style planners is heavy-tailed); None: never.
    """

    planner: str = "rrtconnect"
    time_limit: float = 5.0
    resolution: float = 0.1
    simplify: bool = True
    simplify_time: float = 3.0
    simplify_steps: int = SIMPLIFY_STEPS
    range: float | None = 0.5
    sigma_min_margin: float | None = None
    seed: int | None = None
    recheck_resolution: float = 0.01
    certify: bool = True
    simplifier: str = "auto"
    restart: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.time_limit) and self.time_limit > 0):
            raise PlanningError(f"time_limit must be positive (s), got {self.time_limit}")
        if not (np.isfinite(self.resolution) and 0 < self.resolution <= 1.0):
            raise PlanningError(f"resolution must be in (0, 1] rad, got {self.resolution}")
        if not (0 < self.recheck_resolution <= 0.01):
            raise PlanningError(f"recheck_resolution must be in (0, 0.01] rad, got {self.recheck_resolution}")
        if self.simplify_time < 0:
            raise PlanningError(f"simplify_time must be >= 0 s, got {self.simplify_time}")
        if not (isinstance(self.simplify_steps, (int, np.integer)) and self.simplify_steps >= 0):
            raise PlanningError(f"simplify_steps must be an integer >= 0, got {self.simplify_steps!r}")
        if self.range is not None and not self.range > 0:
            raise PlanningError(f"range must be positive (rad) or None, got {self.range}")
        if self.sigma_min_margin is not None and self.sigma_min_margin < 0:
            raise PlanningError(f"sigma_min_margin must be >= 0, got {self.sigma_min_margin}")
        if self.restart is not None and not self.restart > 0:
            raise PlanningError(f"restart must be positive (s) or None, got {self.restart}")
        if self.simplifier not in SIMPLIFIERS:
            raise PlanningError(f"unknown simplifier '{self.simplifier}'; known: {SIMPLIFIERS}")
        _check_seed(self.seed)


class PlanStatus(Enum):
    SOLVED = "solved"
    TIMEOUT = "timeout"
    START_INVALID = "start_invalid"
    GOAL_INVALID = "goal_invalid"
    RECHECK_FAILED = "recheck_failed"
    ERROR = "error"


@dataclass(frozen=True)
class PlanResult:
    """Outcome of a planning query.

    Attributes:
        status: see ``PlanStatus``.
        path: (k, n) the returned (simplified, re-checked) path; empty (0, n) on failure.
        raw_path: (k, n) the planner's path before simplification (empty if none).
        length: L2 joint-space length of ``path`` (rad).
        raw_length: L2 length of ``raw_path`` (rad).
        checks: validity checks (collision queries) spent, re-check included.
        total_s: wall time of the whole ``plan()`` call (s); the parts below add up to no more than it.
        search_s: wall time of the OMPL solves (s), every attempt included.
        simplify_s: wall time of simplification (s).
        check_s: wall time of the start/goal checks, the direct-line check, the dense re-check and the repair of
            failing segments (s).
        reason: human-readable explanation (empty when solved cleanly).
        repaired: segments re-planned after failing the dense re-check.
        extras: further facts of the query (``attempts`` when it was planned again).
        capped: the wall-clock safety caps that fired, in order: ``"search"`` (``time_limit`` cut a planner that
            stops at its first solution short), ``"simplify"`` (``simplify_time`` fired before the step budget
            was spent), ``"repair"`` (a segment's re-plan ran out of its 2 s safety cap); empty: the answer
            depends on the input and the seed alone.
    """

    status: PlanStatus
    path: np.ndarray
    raw_path: np.ndarray
    length: float
    raw_length: float
    checks: int
    total_s: float
    search_s: float
    simplify_s: float
    check_s: float
    reason: str = ""
    repaired: int = 0
    extras: dict = field(default_factory=dict)
    capped: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.SOLVED

    @property
    def planning_time(self) -> float:
        """Wall time of the whole ``plan()`` call (s): ``total_s``."""
        return self.total_s


def _check_seed(seed: int | None) -> None:
    if seed is not None and not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise PlanningError(f"seed must be an integer >= 0 or None, got {seed!r}")


def _reseed_ompl(seed: int) -> None:
    """Re-seed OMPL's process-wide seed generator: the OMPL objects created afterwards draw the same seeds.

    OMPL logs an error when its generators were already in use ("changing seed now will not lead to deterministic
    sampling") but re-seeds all the same; the message is silenced because every OMPL object of a query is created
    after this call.
    """
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL rejects 0
    finally:
        ou.setLogLevel(level)


def _match_ompl_log_level() -> None:
    """OMPL prints to the console itself: its DEBUG/INFO chatter is shown only when this module's logger shows DEBUG.

    A level set by the caller that is already quieter than WARN (e.g. ``LOG_ERROR`` in the benchmarks) is kept.
    """
    from ompl import util as ou

    if log.isEnabledFor(logging.DEBUG):
        ou.setLogLevel(ou.LOG_INFO)
    elif ou.getLogLevel().value < ou.LOG_WARN.value:
        ou.setLogLevel(ou.LOG_WARN)


def path_length(path: np.ndarray) -> float:
    """Sum of L2 norms of consecutive differences of a (k, n) path (rad)."""
    path = np.asarray(path, dtype=float)
    if path.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def _bisection_order(m: int) -> np.ndarray:
    """Indices 1..m-1 ordered coarse-to-fine (midpoint first), so a blocked segment fails early."""
    if m <= 1:
        return np.zeros(0, dtype=int)
    order: list[int] = []
    seen = {0, m}
    queue = [(0, m)]
    while queue:
        nxt = []
        for a, b in queue:
            if b - a < 2:
                continue
            c = (a + b) // 2
            if c not in seen:
                seen.add(c)
                order.append(c)
            nxt.append((a, c))
            nxt.append((c, b))
        queue = nxt
    rest = [i for i in range(1, m) if i not in seen]
    return np.array(order + rest, dtype=int)


def segment_checker(valid: Callable[[np.ndarray], bool], resolution: float) -> Callable[[np.ndarray, np.ndarray], bool]:
    """``f(a, b) -> bool``: every state on the straight segment a -> b at L-inf steps <= resolution is valid
    (end points excluded: they are assumed checked), tested in bisection order."""

    def check(a: np.ndarray, b: np.ndarray) -> bool:
        d = b - a
        m = int(np.ceil(np.max(np.abs(d)) / resolution - 1e-12))
        if m <= 1:
            return True
        return all(valid(a + d * (i / m)) for i in _bisection_order(m))

    return check


def shortcut_path(
    path: np.ndarray,
    segment_ok: Callable[[np.ndarray, np.ndarray], bool],
    rng: np.random.Generator,
    max_time: float = 1.0,
    max_failures: int = 20,
    point_ok: Callable[[np.ndarray], bool] | None = None,
    max_steps: int | None = None,
) -> np.ndarray:
    """Shorten a valid path: greedy vertex reduction, then random shortcuts between points on the path.

    Args:
        path: (k, n) collision-free path (its segments valid).
        segment_ok: validity of a straight segment (see ``segment_checker``).
        rng: random generator for the shortcut points.
        max_time: wall-clock cap (s).
        max_failures: stop after this many consecutive rejected shortcuts.
        point_ok: validity of a single state; new vertices inside segments must pass it.
        max_steps: budget of random shortcut attempts; None: no budget but ``max_time`` and ``max_failures``.

    Returns:
        (m, n) path with the same end points, no longer than the input.
    """
    return _shortcut(path, segment_ok, rng, max_time, max_failures, point_ok, max_steps)[0]


def _shortcut(
    path: np.ndarray,
    segment_ok: Callable[[np.ndarray, np.ndarray], bool],
    rng: np.random.Generator,
    max_time: float,
    max_failures: int,
    point_ok: Callable[[np.ndarray], bool] | None,
    max_steps: int | None,
) -> tuple[np.ndarray, bool]:
    """``shortcut_path``, also telling whether the wall-clock cap ``max_time`` (s) cut it short."""
    t_end = time.perf_counter() + max_time
    capped = False
    path = np.asarray(path, dtype=float)
    # greedy: from each kept vertex jump to the farthest vertex it sees directly
    out = [path[0]]
    i = 0
    k = path.shape[0]
    while i < k - 1:
        j = k - 1
        while j > i + 1:
            if time.perf_counter() > t_end:
                capped = True
                j = i + 1
                break
            if segment_ok(path[i], path[j]):
                break
            j -= 1
        out.append(path[j])
        i = j
    p = np.array(out)
    # random shortcuts between points inside segments (partial shortcuts)
    fails = 0
    steps = 0
    while fails < max_failures and p.shape[0] >= 3 and (max_steps is None or steps < max_steps):
        if time.perf_counter() >= t_end:
            capped = True
            break
        steps += 1
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        if total <= 1e-9:
            break
        s1, s2 = np.sort(rng.uniform(0, total, 2))
        i1 = int(np.clip(np.searchsorted(cum, s1, side="right") - 1, 0, len(seg) - 1))
        i2 = int(np.clip(np.searchsorted(cum, s2, side="right") - 1, 0, len(seg) - 1))
        if i2 - i1 < 1:
            fails += 1
            continue
        a = p[i1] + (p[i1 + 1] - p[i1]) * ((s1 - cum[i1]) / max(seg[i1], 1e-12))
        b = p[i2] + (p[i2 + 1] - p[i2]) * ((s2 - cum[i2]) / max(seg[i2], 1e-12))
        old = (cum[i2] - s1) + (s2 - cum[i2])
        if np.linalg.norm(b - a) >= old - 1e-9:
            fails += 1
            continue
        if (point_ok is None or (point_ok(a) and point_ok(b))) and segment_ok(a, b):
            p = np.vstack([p[: i1 + 1], a[None], b[None], p[i2 + 1 :]])
            # drop near-duplicate vertices
            keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
            p = p[keep]
            fails = 0
        else:
            fails += 1
    return p, capped


def _ompl_simplify(ss, steps: int, max_time: float) -> bool:
    """Simplify the solution path of ``ss`` (an ``og.SimpleSetup``) in place with OMPL's ``PathSimplifier`` on a
    fixed budget: vertex reduction, ``steps`` partial shortcut steps, ``SMOOTHING_PASSES`` B-spline passes, a last
    vertex reduction. Each pass starts only within ``max_time`` (s) of the first; returns whether that cap fired."""
    from ompl import geometric as og

    t_end = time.perf_counter() + max_time
    simplifier = og.PathSimplifier(ss.getSpaceInformation())
    path = ss.getSolutionPath()
    passes = (
        lambda: simplifier.reduceVertices(path),
        lambda: simplifier.partialShortcutPath(path, int(steps), 0),
        lambda: simplifier.smoothBSpline(path, SMOOTHING_PASSES),
        lambda: simplifier.reduceVertices(path),
    )
    for run_pass in passes:
        if time.perf_counter() >= t_end:
            return True
        run_pass()
    return False


class SamplingPlanner:
    """An OMPL planner over the robot's joint space with the given collision checker.

    Args:
        robot: the arm (joint limits bound the space).
        checker: collision checker (its world and attachments are used as they are at ``plan`` time).
        config: planner options.
    """

    def __init__(self, robot: RobotModel, checker: CollisionChecker, config: PlannerConfig | None = None) -> None:
        from planning.registry import PLANNERS

        self.robot = robot
        self.checker = checker
        self.config = config or PlannerConfig()
        if self.config.planner not in PLANNERS:
            raise PlanningError(f"unknown planner '{self.config.planner}'; known: {sorted(PLANNERS)}")
        self.spec = PLANNERS[self.config.planner]

    # --- helpers ---------------------------------------------------------------------------------
    def _validity(self, check_limits: bool = True) -> Callable[[np.ndarray], bool]:
        valid = self.checker.validity_function(check_limits)
        margin = self.config.sigma_min_margin
        if margin is None:
            return valid
        robot = self.robot

        def valid_margin(q: np.ndarray) -> bool:
            return valid(q) and robot.sigma_min(q) >= margin

        return valid_margin

    def _endpoint_problem(self, q: np.ndarray, which: str) -> str:
        robot = self.robot
        if not robot.within_limits(q):
            bad = [
                f"{robot.joint_names[i]}={q[i]:.4f} not in [{robot.lower[i]:.4f}, {robot.upper[i]:.4f}]"
                for i in range(robot.n)
                if q[i] < robot.lower[i] - 1e-9 or q[i] > robot.upper[i] + 1e-9
            ]
            return f"{which} outside joint limits: {', '.join(bad)}"
        pairs = self.checker.colliding_pairs(q)
        if pairs:
            return f"{which} in collision: " + ", ".join(f"{a} - {b}" for a, b in pairs)
        margin = self.config.sigma_min_margin
        if margin is not None:
            s = robot.sigma_min(q)
            if s < margin:
                return f"{which} too close to a singularity: sigma_min {s:.4f} < margin {margin:.4f}"
        return ""

    def _as_q(self, q, which: str) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.n,) or not np.all(np.isfinite(q)):
            raise PlanningError(f"{which} must be a finite array of shape ({self.robot.n},), got {q!r}")
        return q

    def _ompl_solve(
        self,
        q_start: np.ndarray,
        q_goal: np.ndarray,
        valid: Callable,
        time_limit: float,
        resolution: float,
        factory: Callable | None = None,
        check_budget: int | None = None,
    ) -> tuple[np.ndarray | None, float, str, object, bool]:
        """Run OMPL; returns (path or None, solve seconds, reason, the OMPL objects to release, whether the
        wall clock decided the answer: a planner that stops at its first solution ran out of ``time_limit`` or
        was restarted). ``check_budget``: the search also stops after this many state checks, an answer that
        does not depend on the machine's speed (``time_limit`` is then only a safety cap)."""
        from ompl import base as ob
        from ompl import geometric as og

        _match_ompl_log_level()

        n = self.robot.n
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(self.robot.lower[i]))
            bounds.setHigh(i, float(self.robot.upper[i]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)

        checks = [0]

        def ompl_valid(state) -> bool:
            checks[0] += 1
            return valid(np.fromiter(state[0:n], dtype=float, count=n))

        ss.setStateValidityChecker(ompl_valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(resolution / space.getMaximumExtent())
        planner = (factory or self.spec.factory)(si)
        if self.config.range is not None and hasattr(planner, "setRange"):
            planner.setRange(float(self.config.range))
        ss.setPlanner(planner)
        s = space.allocState()
        g = space.allocState()
        s[0:n] = [float(x) for x in q_start]
        g[0:n] = [float(x) for x in q_goal]
        ss.setStartAndGoalStates(s, g, 1e-6)
        t0 = time.perf_counter()
        restart = self.config.restart if not self.spec.optimal else None
        restarted = False
        while True:
            left = time_limit - (time.perf_counter() - t0)
            budget = float(left if restart is None else min(restart, left))
            if check_budget is None:
                status = ss.solve(budget)
            else:
                spent = ob.PlannerTerminationCondition(lambda: checks[0] >= check_budget)
                status = ss.solve(ob.plannerOrTerminationCondition(ob.timedPlannerTerminationCondition(budget), spent))
            if restart is None or ss.haveExactSolutionPath() or time.perf_counter() - t0 >= time_limit - 1e-3:
                break
            ss.clear()  # drop the trees, keep start, goal and settings
            restarted = True
        dt = time.perf_counter() - t0
        path = None
        reason = ""
        if ss.haveExactSolutionPath():
            states = ss.getSolutionPath().getStates()
            path = np.array([st[0:n] for st in states], dtype=float)
            path[0], path[-1] = q_start, q_goal
        elif check_budget is not None and checks[0] >= check_budget:
            reason = f"no exact solution within {check_budget} state checks (OMPL: {status})"
        else:
            reason = f"no exact solution within {time_limit:.3g} s (OMPL: {status})"
        holder = (ss, si, space, planner, s, g, status)
        # the repair's factory is RRTConnect, which stops at its first solution whatever the configured planner
        stops_at_first = factory is not None or not self.spec.optimal
        by_checks = check_budget is not None and checks[0] >= check_budget
        capped = stops_at_first and ((path is None and not by_checks) or restarted)
        return path, dt, reason, holder, capped

    @staticmethod
    def _release(holder: object) -> None:
        # dropping every OMPL object here (and collecting) avoids nanobind's leak report at exit
        if holder is not None:
            ss = holder[0]
            with contextlib.suppress(Exception):
                ss.clear()
        del holder
        gc.collect()

    # --- planning --------------------------------------------------------------------------------
    def plan(self, q_start, q_goal, *, seed: int | None = None) -> PlanResult:
        """Plan a collision-free joint path from ``q_start`` (n,) to ``q_goal`` (n,) (rad).

        When the path fails the dense re-check even after repair, the query is planned again from scratch
        in the time left (at least 0.5 s): first at the same resolution (a new random search), then with
        motions checked at the re-check resolution.

        Args:
            q_start: (n,) start configuration (rad).
            q_goal: (n,) goal configuration (rad).
            seed: seed of this call (>= 0), in place of ``config.seed``; OMPL is re-seeded with it before the
                call creates any OMPL object, so the answer does not depend on earlier queries.

        Returns:
            The result; ``total_s`` is the wall time of this whole call.
        """
        t_call = time.perf_counter()
        cfg = self.config
        _check_seed(seed)
        seed = cfg.seed if seed is None else seed
        if seed is not None:
            _reseed_ompl(seed)
        rng = np.random.default_rng(seed)
        res = self._plan_once(q_start, q_goal, rng)
        attempts = [cfg.resolution, cfg.recheck_resolution] if cfg.resolution > cfg.recheck_resolution else []
        for k, resolution in enumerate(attempts, start=2):
            if res.status is not PlanStatus.RECHECK_FAILED:
                break
            left = max(0.5, cfg.time_limit - (time.perf_counter() - t_call))
            retry = SamplingPlanner(self.robot, self.checker, replace(cfg, resolution=resolution, time_limit=left))
            again = retry._plan_once(q_start, q_goal, rng)
            res = replace(
                again,
                search_s=res.search_s + again.search_s,
                simplify_s=res.simplify_s + again.simplify_s,
                check_s=res.check_s + again.check_s,
                checks=res.checks + again.checks,
                reason=f"attempt {k} (resolution {resolution} rad) after a failed re-check; {again.reason}",
                extras={**again.extras, "attempts": k},
                capped=res.capped + again.capped,
            )
        return replace(res, total_s=time.perf_counter() - t_call)

    def _plan_once(self, q_start, q_goal, rng: np.random.Generator) -> PlanResult:
        """One attempt: checks, direct line, OMPL, simplification, re-check (``total_s``: this attempt's time)."""
        cfg = self.config
        t_call = time.perf_counter()
        q_start = self._as_q(q_start, "q_start")
        q_goal = self._as_q(q_goal, "q_goal")
        n = self.robot.n
        empty = np.zeros((0, n))
        checks0 = self.checker.checks

        def failure(
            status: PlanStatus, reason: str, search_s: float, check_s: float, capped: tuple[str, ...] = ()
        ) -> PlanResult:
            return PlanResult(
                status=status,
                path=empty,
                raw_path=empty,
                length=0.0,
                raw_length=0.0,
                checks=self.checker.checks - checks0,
                total_s=time.perf_counter() - t_call,
                search_s=search_s,
                simplify_s=0.0,
                check_s=check_s,
                reason=reason,
                capped=capped,
            )

        for q, which, st in ((q_start, "start", PlanStatus.START_INVALID), (q_goal, "goal", PlanStatus.GOAL_INVALID)):
            why = self._endpoint_problem(q, which)
            if why:
                return failure(st, why, 0.0, time.perf_counter() - t_call)
        valid = self._validity()
        fine_ok = segment_checker(valid, cfg.recheck_resolution)
        # a direct line first: trivial problems need no sampling
        direct = fine_ok(q_start, q_goal)
        check_s = time.perf_counter() - t_call
        if direct:
            path = np.vstack([q_start, q_goal])
            return self._finish(
                path,
                path,
                checks0,
                fine_ok,
                "direct line",
                t_call=t_call,
                search_s=0.0,
                simplify_s=0.0,
                check_s=check_s,
            )
        holder = None
        capped: tuple[str, ...] = ()
        try:
            raw, search_s, reason, holder, search_capped = self._ompl_solve(
                q_start, q_goal, self._validity(False), cfg.time_limit, cfg.resolution
            )
            if search_capped:
                capped = ("search",)
            if raw is None:
                return failure(PlanStatus.TIMEOUT, reason, search_s, check_s, capped)
            t1 = time.perf_counter()
            path = raw
            method = "none"
            if cfg.simplify and cfg.simplify_time > 0 and cfg.simplify_steps > 0 and raw.shape[0] > 2:
                method = "shortcut" if cfg.simplifier == "auto" else cfg.simplifier
                simplify_capped = False
                if method == "shortcut":
                    path, simplify_capped = _shortcut(
                        raw, fine_ok, rng, cfg.simplify_time, 20, valid, int(cfg.simplify_steps)
                    )
                elif method == "ompl":
                    ss = holder[0]
                    simplify_capped = _ompl_simplify(ss, int(cfg.simplify_steps), float(cfg.simplify_time))
                    states = ss.getSolutionPath().getStates()
                    path = np.array([s[0:n] for s in states], dtype=float)
                    path[0], path[-1] = q_start, q_goal
                if simplify_capped:
                    capped = (*capped, "simplify")
            simplify_s = time.perf_counter() - t1
        except RuntimeError as exc:
            return failure(PlanStatus.ERROR, str(exc), 0.0, check_s)
        finally:
            self._release(holder)
            holder = None
        return self._finish(
            path,
            raw,
            checks0,
            fine_ok,
            f"simplifier {method}",
            t_call=t_call,
            search_s=search_s,
            simplify_s=simplify_s,
            check_s=check_s,
            capped=capped,
        )

    def _finish(
        self,
        path: np.ndarray,
        raw: np.ndarray,
        checks0: int,
        fine_ok: Callable[[np.ndarray, np.ndarray], bool],
        note: str,
        *,
        t_call: float,
        search_s: float,
        simplify_s: float,
        check_s: float,
        capped: tuple[str, ...] = (),
    ) -> PlanResult:
        """Dense re-check (and repair) of ``path`` (k, n); ``check_s`` is the checking time spent before it (s),
        ``capped`` the safety caps that fired before it."""
        cfg = self.config
        t2 = time.perf_counter()
        check = self._final_check(path)
        repaired = 0
        if not check.ok:
            path, repaired, check, repair_capped = self._repair(path, fine_ok)
            if repair_capped:
                capped = (*capped, "repair")
        if cfg.sigma_min_margin is not None and check.ok:
            # the margin is enforced on every state the planner checked; here on the path's vertices
            bad = [q for q in path if self.robot.sigma_min(q) < cfg.sigma_min_margin]
            if bad:
                check = replace(check, ok=False)
        check_s += time.perf_counter() - t2
        if check.ok:
            reason = note if repaired == 0 else f"{note}; {repaired} segment(s) re-planned at the fine resolution"
        else:
            what = "certification" if cfg.certify else f"dense re-check at {cfg.recheck_resolution} rad"
            reason = (
                f"{what} failed on segment {check.first_bad_index} "
                f"at q={np.round(check.first_bad_q, 4).tolist() if check.first_bad_q is not None else None} "
                f"(pairs {check.pairs})"
            )
            path = np.zeros((0, self.robot.n))
        return PlanResult(
            status=PlanStatus.SOLVED if check.ok else PlanStatus.RECHECK_FAILED,
            path=path,
            raw_path=raw,
            length=path_length(path),
            raw_length=path_length(raw),
            checks=self.checker.checks - checks0,
            total_s=time.perf_counter() - t_call,
            search_s=search_s,
            simplify_s=simplify_s,
            check_s=check_s,
            reason=reason,
            repaired=repaired,
            capped=capped,
        )

    def _final_check(self, path: np.ndarray) -> PathCheck:
        """The check a returned path must pass: certified, or the dense re-check (``config.certify``)."""
        if self.config.certify:
            return self.checker.certify_path(path)
        return self.checker.check_path(path, self.config.recheck_resolution)

    def _repair(self, path: np.ndarray, fine_ok, rounds: int = 2) -> tuple[np.ndarray, int, object, bool]:
        """Re-plan every segment that fails the fine check with RRTConnect, checking motions at half the
        re-check resolution (its states differ from the re-check's, so a grazing contact can slip through
        at equal resolution); up to ``rounds`` passes. Returns (path, segments re-planned, the last check,
        whether a segment's re-plan ran out of its ``REPAIR_CAP_S`` cap)."""
        from planning.registry import PLANNERS

        cfg = self.config
        valid = self._validity()
        repaired = 0
        check = None
        capped = False
        if cfg.certify:

            def segment_ok(a: np.ndarray, b: np.ndarray) -> bool:
                return self.checker.certify_path(np.vstack([a, b])).ok

        else:
            segment_ok = fine_ok
        for _ in range(rounds):
            out = [path[0]]
            for i in range(path.shape[0] - 1):
                a, b = path[i], path[i + 1]
                if segment_ok(a, b):
                    out.append(b)
                    continue
                holder = None
                try:
                    sub, _, _, holder, sub_capped = self._ompl_solve(
                        a,
                        b,
                        valid,
                        REPAIR_CAP_S,
                        cfg.recheck_resolution / 2,
                        PLANNERS["rrtconnect"].factory,
                        check_budget=REPAIR_CHECKS,
                    )
                finally:
                    self._release(holder)
                capped = capped or sub_capped
                if sub is None:
                    out.append(b)
                    continue
                out.extend(sub[1:])
                repaired += 1
            path = np.array(out)
            check = self._final_check(path)
            if check.ok:
                break
        return path, repaired, check, capped
