"""Grasp candidates for upright blocks, their scoring, and the matching place poses.

A grasp is top-down: the tcp z axis points down (world -z) and the fingers, which slide along
the tcp y axis, close across the block's short side (block X). Both yaw symmetries of the
gripper are candidates (tcp y along +X or -X of the block); square classes (X1-Y1, plain X2-Y2)
are also gripped across Y. The tcp height comes from the class geometry: the fingertips stay at
least 3 mm above the table and the 30 mm pads lie on the body, below the studs.

Each candidate is scored by whether an IK branch exists for the grasp and for the pose above it,
by the ``sigma_min`` margin at both, by the joint distance from the current configuration and by
the clearance of the open fingers from the neighbouring blocks (a collision rejects it).

The place pose puts the block at its target with the target yaw, modulo the class's yaw symmetry
(for a symmetric class every equivalent yaw is tried and the one nearest the pick is kept).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from megapick.errors import MegapickError
from megapick.model.catalog import CATALOG, BlockClass, block_pose
from megapick.model.geometry import pose, rot_z, wrap_angle
from planning.collision import CollisionChecker
from planning.ik import IKSolver
from planning.robot import RobotModel

log = logging.getLogger(__name__)

# gripper geometry, from megapick/assets/ur5_gripper.urdf (tcp frame: z = approach axis, y = finger axis)
FINGERTIP_BELOW_TCP = 0.010  # m, fingertips lie this far along tcp z beyond the tcp
PAD_LENGTH = 0.030  # m, pads reach this far from the fingertips towards the flange
FINGER_LENGTH = 0.060  # m, from the fingertips to the gripper body
MAX_OPENING = 0.075  # m, both fingers fully open
MIN_TABLE_CLEARANCE = 0.003  # m, fingertips at least this far above the supporting surface


class GraspStatus(Enum):
    """Outcome of evaluating a grasp candidate or choosing a grasp."""

    OK = "ok"
    UNREACHABLE = "unreachable"
    SINGULAR = "singular"
    COLLISION = "collision"
    TOO_WIDE = "too_wide"
    NOT_UPRIGHT = "not_upright"
    NO_PLACE = "no_place"


@dataclass(frozen=True)
class GraspConfig:
    """How grasps are generated and scored.

    Attributes:
        clearance: opening minus block width (m), capped by the gripper's stroke.
        min_clearance: smallest acceptable opening minus width (m).
        fingertip_height: fingertips above the block's bottom face (m), at least 3 mm.
        pad_top_margin: the pads' upper end stays this far below the body top when the body is tall enough (m).
        approach_height: pose above the grasp (and above the place), along world z (m).
        place_lift: the block is released this far above its target height (m).
        sigma_min_margin: smallest acceptable ``sigma_min`` at the grasp, place and above poses.
        w_sigma: score per unit of ``sigma_min`` (capped at ``sigma_cap``).
        sigma_cap: ``sigma_min`` above this earns nothing more.
        w_joint: score lost per rad of joint distance (infinity norm over the 6 joints, plus a small 2-norm part).
        w_clear: score per metre of finger clearance to the neighbours (capped at ``clear_cap``).
        clear_cap: clearance above this earns nothing more (m).
        grip_height: fingertips this far above the block's bottom face instead (m), or None: the
            ``fingertip_height`` rule. A brick placed beside the studs of bricks already built is gripped high
            (``megapick.task.build_order``).
    """

    clearance: float = 0.012
    min_clearance: float = 0.006
    fingertip_height: float = 0.0055
    pad_top_margin: float = 0.002
    approach_height: float = 0.10
    place_lift: float = 0.001
    sigma_min_margin: float = 0.02
    w_sigma: float = 5.0
    sigma_cap: float = 0.1
    w_joint: float = 0.3
    w_clear: float = 20.0
    clear_cap: float = 0.02
    grip_height: float | None = None

    def __post_init__(self) -> None:
        if self.fingertip_height < MIN_TABLE_CLEARANCE:
            raise MegapickError(
                f"GraspConfig.fingertip_height must be >= {MIN_TABLE_CLEARANCE} m, got {self.fingertip_height}"
            )
        if not 0 < self.min_clearance <= self.clearance:
            raise MegapickError(
                f"GraspConfig needs 0 < min_clearance <= clearance, got {self.min_clearance}, {self.clearance}"
            )


@dataclass(frozen=True)
class GraspCandidate:
    """A top-down grasp of one block, in the block frame and in the world.

    Attributes:
        name: ``"x0"``, ``"xpi"``, ``"y0"``, ``"ypi"`` (finger axis along block X or Y, and the gripper's yaw flip).
        T_block_tcp: (4, 4) tcp pose in the block frame.
        T_tcp: (4, 4) tcp pose in the world.
        width: block width across the fingers (m).
        opening: finger opening for the approach (m).
    """

    name: str
    T_block_tcp: np.ndarray
    T_tcp: np.ndarray
    width: float
    opening: float


@dataclass(frozen=True)
class ScoredGrasp:
    """A candidate with its IK solutions and score (``status`` OK when usable)."""

    candidate: GraspCandidate
    status: GraspStatus
    q: np.ndarray | None = None
    q_above: np.ndarray | None = None
    sigma_min: float = 0.0
    joint_distance: float = math.inf
    clearance: float = 0.0
    score: float = -math.inf
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status is GraspStatus.OK


@dataclass(frozen=True)
class PlacePose:
    """Where the tcp releases the block, with its IK solutions."""

    status: GraspStatus
    T_tcp: np.ndarray
    block_yaw: float
    q: np.ndarray | None = None
    q_above: np.ndarray | None = None
    sigma_min: float = 0.0
    score: float = -math.inf
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status is GraspStatus.OK


@dataclass(frozen=True)
class GraspChoice:
    """The chosen pick grasp and place pose for one block, with every candidate that was scored."""

    status: GraspStatus
    pick: ScoredGrasp | None
    place: PlacePose | None
    candidates: tuple[ScoredGrasp, ...] = field(default_factory=tuple)
    places: tuple[PlacePose, ...] = field(default_factory=tuple)
    reason: str = ""
    compute_time: float = 0.0
    pairs: tuple[tuple[ScoredGrasp, PlacePose], ...] = field(default_factory=tuple)  # usable, best first

    @property
    def ok(self) -> bool:
        return self.status is GraspStatus.OK

    def alternative(self, i: int) -> GraspChoice:
        """The same choice with the i-th best (grasp, place) pair as the pick and place (0 = the best)."""
        g, p = self.pairs[i]
        return dataclasses.replace(self, pick=g, place=p)


# --- geometry -------------------------------------------------------------------------------------
def yaw_symmetry(cls: BlockClass) -> float:
    """Period (rad) of the block's shape under rotation about its z axis: pi/2, pi or 2 pi."""
    if cls.shape in ("chamfer", "fillet"):
        return 2 * math.pi
    if cls.nx == cls.ny and cls.shape == "plain":
        return math.pi / 2
    return math.pi


def top_down_rotation(finger_angle: float) -> np.ndarray:
    """Rotation (3, 3) of a tcp pointing down (z = -z of the reference) with its finger axis (y) at ``finger_angle``."""
    y = np.array([math.cos(finger_angle), math.sin(finger_angle), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


PAD_HALF_WIDTH = 0.010  # m, half the pad width along the tcp x axis (the block's Y for an X grasp)


def grasp_offset(cls: BlockClass, config: GraspConfig | None = None) -> float:
    """Block-frame y (m) of the grasp centre: where the pads meet full-height body walls.

    Plain and twin-fillet blocks are gripped at the centre. A chamfer or a long fillet lowers the top of
    the -Y part of the body, so the pads (30 mm tall, 20 mm wide along Y) would press on a sloped edge
    there; the grasp moves towards +Y until the pads lie on walls of full height.
    """
    from megapick.model import catalog as cat

    margin = 0.002
    if cls.shape == "chamfer":  # the slope reaches the top at y = 0
        return PAD_HALF_WIDTH + margin
    if cls.shape == "fillet" and cls.nx == 1:  # the long arc reaches the top at y = FILLET_LONG_END_Y
        return cat.FILLET_LONG_END_Y + PAD_HALF_WIDTH + margin + 0.002
    return 0.0


def tcp_height(cls: BlockClass, config: GraspConfig) -> float:
    """Tcp height above the block's bottom face (m) for a top-down grasp of an upright block.

    The fingertips sit ``config.fingertip_height`` above the bottom face, lowered further (never below
    3 mm) if that would put the pads' upper end above the body top minus ``pad_top_margin``; with
    ``config.grip_height`` set they sit there.
    """
    if config.grip_height is not None:
        if not MIN_TABLE_CLEARANCE <= config.grip_height < cls.body_height:
            raise MegapickError(
                f"grip_height {config.grip_height} m is not within {MIN_TABLE_CLEARANCE}..{cls.body_height} m "
                f"(the body of {cls.name})"
            )
        return config.grip_height + FINGERTIP_BELOW_TCP
    tip = min(config.fingertip_height, cls.body_height - PAD_LENGTH - config.pad_top_margin)
    tip = max(tip, MIN_TABLE_CLEARANCE + 0.001)
    return tip + FINGERTIP_BELOW_TCP


def grasp_axes(cls: BlockClass) -> list[tuple[str, float, float]]:
    """Finger axes to try: (name, angle of the finger axis in the block frame, width across the fingers)."""
    sx, sy, _ = cls.size
    axes = [("x", 0.0, sx)]
    if cls.nx == cls.ny and cls.shape == "plain":
        axes.append(("y", math.pi / 2, sy))
    return axes


def grasp_candidates(
    cls: BlockClass, position: np.ndarray, yaw: float, config: GraspConfig | None = None
) -> list[GraspCandidate]:
    """Top-down grasp candidates of an upright block.

    Args:
        cls: the block class.
        position: (3,) bottom-face centre in the world (m).
        yaw: block yaw (rad).
        config: grasp configuration.

    Returns:
        Candidates for each finger axis and both gripper flips (0 and pi); empty if the block is too wide.
    """
    config = config or GraspConfig()
    h = tcp_height(cls, config)
    T_world_block = pose(rot_z(yaw), position)
    out = []
    for axis, angle, width in grasp_axes(cls):
        opening = min(width + config.clearance, MAX_OPENING)
        if opening - width < config.min_clearance - 1e-9:
            continue
        for flip, tag in ((0.0, "0"), (math.pi, "pi")):
            centre = [0.0, grasp_offset(cls, config), h] if axis == "x" else [0.0, 0.0, h]
            T_block_tcp = pose(top_down_rotation(angle + flip), centre)
            out.append(
                GraspCandidate(
                    name=f"{axis}{tag}",
                    T_block_tcp=T_block_tcp,
                    T_tcp=T_world_block @ T_block_tcp,
                    width=width,
                    opening=opening,
                )
            )
    return out


def above(T: np.ndarray, height: float) -> np.ndarray:
    """The same pose raised by ``height`` along world z."""
    U = T.copy()
    U[2, 3] += height
    return U


def place_poses(
    cls: BlockClass,
    candidate: GraspCandidate,
    target: np.ndarray,
    target_yaw: float,
    config: GraspConfig,
    resting: str = "upright",
    yaws: Sequence[float] | None = None,
) -> list[tuple[float, np.ndarray]]:
    """Tcp release poses that put the block down at ``target`` in resting pose ``resting``.

    Args:
        cls: the block class.
        candidate: the grasp holding the block (its ``T_block_tcp``).
        target: (3,) centre of the block's footprint on the supporting surface (m): for an upright block its
            bottom-face centre, stack height included.
        target_yaw: yaw asked at the target (rad); every yaw equivalent under the class's symmetry is tried.
        config: grasp settings (the release height ``place_lift``).
        resting: the resting pose the block is put down in.
        yaws: the yaws to try instead of ``target_yaw``'s equivalents (a put-down at a free spot, any yaw).

    Returns:
        (block yaw, tcp pose (4, 4)) for every yaw tried.
    """
    if yaws is None:
        sym = yaw_symmetry(cls)
        n = max(1, round(2 * math.pi / sym))
        yaws = [target_yaw + k * sym for k in range(n)]
    t = np.asarray(target, dtype=float)
    out = []
    for y in yaws:
        yaw = wrap_angle(float(y))
        p, R = block_pose(cls, float(t[0]), float(t[1]), yaw, resting, surface_z=float(t[2]) + config.place_lift)
        out.append((yaw, pose(R, p) @ candidate.T_block_tcp))
    return out


# --- scoring --------------------------------------------------------------------------------------
def same_branch(robot: RobotModel, q_a: np.ndarray, q_b: np.ndarray, margin: float, samples: int = 24) -> bool:
    """Whether the straight joint line from q_a to q_b keeps ``sigma_min`` >= margin at ``samples`` points.

    IK branches (shoulder, elbow, wrist) are separated by singular configurations; a straight joint line
    that stays clear of them is a cheap sign that both ends lie on one branch.
    """
    a, b = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
    # the UR5's elbow and wrist singularities lie at sin(q3) = 0 and sin(q5) = 0: their signs name the
    # branch exactly (a sampled line can step over the thin singular band)
    if a.shape[0] >= 5 and any(np.sign(np.sin(a[i])) != np.sign(np.sin(b[i])) for i in (2, 4)):
        return False
    return all(robot.sigma_min((1 - s) * a + s * b) >= margin for s in np.linspace(0.0, 1.0, samples))


def joint_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Cost of moving between configurations (rad): the largest joint move plus a tenth of the 2-norm."""
    d = np.abs(np.asarray(a) - np.asarray(b))
    return float(d.max() + 0.1 * np.linalg.norm(d))


class GraspPlanner:
    """Chooses a pick grasp and a place pose for one block.

    Args:
        robot: ``planning.robot.RobotModel`` of the arm (tool frame ``tcp``).
        ik: ``planning.ik.IKSolver`` for the tcp.
        checker_for: ``opening -> CollisionChecker`` with the fingers at that opening, the static cell and
            the other blocks in its world (the block being picked left out); ``None`` skips collision checks.
        config: grasp configuration.
    """

    def __init__(
        self,
        robot: RobotModel,
        ik: IKSolver,
        checker_for: Callable[[float], CollisionChecker] | None = None,
        config: GraspConfig | None = None,
    ) -> None:
        self.robot = robot
        self.ik = ik
        self.checker_for = checker_for
        self.config = config or GraspConfig()
        self._refined: dict[tuple[bytes, bytes], tuple[np.ndarray, float] | None] = {}
        self._options: dict[tuple[bytes, bytes], list[tuple[np.ndarray, float]]] = {}
        self._ik_failure: dict[tuple[bytes, bytes], tuple[float, str]] = {}

    def _ik(self, T: np.ndarray, q_seed: np.ndarray) -> tuple[np.ndarray | None, float, str]:
        """Best IK branch for T: above the sigma margin, nearest to q_seed. Returns (q, sigma_min, reason)."""
        for q, sig in self._ik_options(T, q_seed):
            return q, sig, ""
        return None, *self._ik_failure[self._key(T, q_seed)]

    def _key(self, T: np.ndarray, q_seed: np.ndarray) -> tuple[bytes, bytes]:
        return np.round(T, 6).tobytes(), np.round(q_seed, 6).tobytes()

    def _ik_options(self, T: np.ndarray, q_seed: np.ndarray) -> Iterator[tuple[np.ndarray, float]]:
        """IK solutions for T above the sigma margin, best first: (q, sigma_min).

        A warm start from ``q_seed`` comes first when it lies on the seed's branch (a few ms); the other
        branches are enumerated only when asked for, ordered by same branch first, then joint distance.
        Results are cached per (pose, seed); when there is none, ``_ik_failure`` holds (sigma, reason).
        """
        key = self._key(T, q_seed)
        seen: list[np.ndarray] = []
        first = self._refined.get(key, "unset")
        if isinstance(first, str):
            first = None
            r = self.ik.refine(T, q_seed)
            if r.ok and r.q is not None and self.same_branch(q_seed, r.q):
                first = (np.asarray(r.q, dtype=float), self.robot.sigma_min(r.q))
            self._refined[key] = first
        if first is not None:
            seen.append(first[0])
            yield first
        if key not in self._options:
            self._options[key] = self._enumerate(T, q_seed)
        for q, sig in self._options[key]:
            if any(np.abs(q - x).max() < 1e-3 for x in seen):
                continue
            yield q, sig

    def _enumerate(self, T: np.ndarray, q_seed: np.ndarray) -> list[tuple[np.ndarray, float]]:
        key = self._key(T, q_seed)
        results = self.ik.solve_all(T, q_current=q_seed)
        ok = [r for r in results if r.ok and r.q is not None]
        if not ok:
            reason = results[0].reason if results else "no IK solution"
            self._ik_failure[key] = (0.0, f"unreachable: {reason}")
            return []
        good = [r for r in ok if self.robot.sigma_min(r.q) >= self.config.sigma_min_margin]
        if not good:
            best = max(self.robot.sigma_min(r.q) for r in ok)
            self._ik_failure[key] = (best, f"singular: sigma_min {best:.4f}")
            return []
        # IK branches are separated by singularities, which the planners keep away from (sigma_min margin):
        # prefer solutions that the straight joint-space line from q_seed reaches without nearing one
        ranked = sorted(good, key=lambda r: (not self.same_branch(q_seed, r.q), joint_distance(r.q, q_seed)))
        return [(np.asarray(r.q, dtype=float), self.robot.sigma_min(r.q)) for r in ranked]

    def same_branch(self, q_a: np.ndarray, q_b: np.ndarray, samples: int = 24) -> bool:
        """Whether the straight joint line from q_a to q_b keeps ``sigma_min`` above the margin (same IK branch)."""
        return same_branch(self.robot, q_a, q_b, self.config.sigma_min_margin, samples)

    def _near(self, T: np.ndarray, q_seed: np.ndarray) -> tuple[np.ndarray | None, float]:
        """IK of T on the branch of q_seed (the pose above a grasp, the release below the pose above the target).

        The straight descent between the two must not cross a singularity, so a solution on another branch
        (e.g. the wrist flipped) counts as none.
        """
        r = self.ik.refine(T, q_seed)
        if r.ok and r.q is not None and self.same_branch(q_seed, r.q):
            return np.asarray(r.q, dtype=float), self.robot.sigma_min(r.q)
        r = self.ik.solve(T, q_current=q_seed)
        if not r.ok or r.q is None or not self.same_branch(q_seed, r.q):
            return None, 0.0
        return np.asarray(r.q, dtype=float), self.robot.sigma_min(r.q)

    def score_grasp(self, cand: GraspCandidate, q_current: np.ndarray, max_branches: int = 4) -> ScoredGrasp:
        """IK branches, sigma_min margin, joint distance and finger clearance of one candidate.

        The IK branches are tried best first (at most ``max_branches``); the first one whose grasp and
        above poses are clear of the singularity margin and of collisions is scored.
        """
        worst: ScoredGrasp | None = None
        for k, (q, sig) in enumerate(self._ik_options(cand.T_tcp, q_current)):
            if k >= max_branches:
                break
            result = self._score_branch(cand, q, sig, q_current)
            if result.ok:
                return result
            worst = worst or result
        if worst is not None:
            return worst
        sig, reason = self._ik_failure.get(self._key(cand.T_tcp, q_current), (0.0, "unreachable: no IK solution"))
        status = GraspStatus.SINGULAR if reason.startswith("singular") else GraspStatus.UNREACHABLE
        return ScoredGrasp(cand, status, sigma_min=sig, reason=reason)

    def _score_branch(self, cand: GraspCandidate, q: np.ndarray, sig: float, q_current: np.ndarray) -> ScoredGrasp:
        c = self.config
        q_up, sig_up = self._near(above(cand.T_tcp, c.approach_height), q)
        if q_up is None:
            return ScoredGrasp(cand, GraspStatus.UNREACHABLE, q=q, reason="pose above the grasp unreachable")
        sig = min(sig, sig_up)
        if sig < c.sigma_min_margin:
            return ScoredGrasp(
                cand, GraspStatus.SINGULAR, q=q, q_above=q_up, sigma_min=sig, reason=f"sigma_min {sig:.4f}"
            )
        clearance = c.clear_cap
        if self.checker_for is not None:
            checker = self.checker_for(cand.opening)
            for qq, where in ((q, "grasp"), (q_up, "above")):
                if checker.in_collision(qq):
                    pairs = checker.colliding_pairs(qq)
                    return ScoredGrasp(
                        cand,
                        GraspStatus.COLLISION,
                        q=q,
                        q_above=q_up,
                        sigma_min=sig,
                        reason=f"open fingers collide at the {where}: {pairs[:3]}",
                    )
            clearance = min(float(checker.min_distance(q)), float(checker.min_distance(q_up)), c.clear_cap)
        jd = joint_distance(q_up, q_current)
        score = c.w_sigma * min(sig, c.sigma_cap) - c.w_joint * jd + c.w_clear * max(clearance, 0.0)
        return ScoredGrasp(
            cand, GraspStatus.OK, q=q, q_above=q_up, sigma_min=sig, joint_distance=jd, clearance=clearance, score=score
        )

    def score_place(
        self,
        cls: BlockClass,
        grasp: ScoredGrasp,
        target: np.ndarray,
        target_yaw: float,
        max_branches: int = 4,
        resting: str = "upright",
        yaws: Sequence[float] | None = None,
    ) -> list[PlacePose]:
        """Every release pose for this grasp (see :func:`place_poses`), scored (best first)."""
        c = self.config
        out = []
        for yaw, T in place_poses(cls, grasp.candidate, target, target_yaw, c, resting, yaws):
            T_up = above(T, c.approach_height)
            q_up = q = None
            sig = sig_up = 0.0
            # the branches of the pose above the target in turn, until the release is reachable below it
            for k, (qu, su) in enumerate(self._ik_options(T_up, grasp.q_above)):
                if k >= max_branches:
                    break
                q_up, sig_up = qu, su
                q, sig = self._near(T, qu)
                if q is not None:
                    break
            if q_up is None:
                sig_up, why = self._ik_failure.get(self._key(T_up, grasp.q_above), (0.0, "unreachable: no IK solution"))
                status = GraspStatus.SINGULAR if why.startswith("singular") else GraspStatus.UNREACHABLE
                out.append(PlacePose(status, T, yaw, sigma_min=sig_up, reason=f"above the target: {why}"))
                continue
            if q is None:
                out.append(
                    PlacePose(GraspStatus.UNREACHABLE, T, yaw, q_above=q_up, reason="release pose unreachable below it")
                )
                continue
            sig = min(sig, sig_up)
            if sig < c.sigma_min_margin:
                out.append(PlacePose(GraspStatus.SINGULAR, T, yaw, q, q_up, sig, reason=f"sigma_min {sig:.4f}"))
                continue
            score = c.w_sigma * min(sig, c.sigma_cap) - c.w_joint * joint_distance(q_up, grasp.q_above)
            out.append(PlacePose(GraspStatus.OK, T, yaw, q, q_up, sig, score))
        return sorted(out, key=lambda p: -p.score)

    def choose(
        self,
        cls_name: str,
        position: np.ndarray,
        yaw: float,
        target: np.ndarray,
        target_yaw: float,
        q_current: np.ndarray,
        resting: str = "upright",
        *,
        candidates: Sequence[GraspCandidate] | None = None,
        target_resting: str = "upright",
        target_yaws: Sequence[float] | None = None,
    ) -> GraspChoice:
        """The best (pick grasp, place pose) pair for a block.

        Args:
            cls_name: block class.
            position: (3,) block-frame origin of the block (its bottom-face centre), world (m).
            yaw: block yaw (rad).
            target: (3,) footprint centre on the supporting surface at the destination, stack height included
                (m): for an upright block its bottom-face centre.
            target_yaw: block yaw asked at the target (rad).
            q_current: (6,) current arm configuration.
            resting: the block's resting pose; without ``candidates`` only ``"upright"`` can be grasped (top-down).
            candidates: the grasps to score, already placed in the world (``megapick.task.block_grasps`` for a
                block in any pose); ``None``: the top-down grasps of an upright block.
            target_resting: the resting pose the block is put down in.
            target_yaws: the yaws to try at the destination (a free spot: any); ``None``: ``target_yaw`` and its
                equivalents under the class's symmetry.
        """
        import time

        t0 = time.perf_counter()
        if cls_name not in CATALOG:
            raise MegapickError(f"unknown block class {cls_name!r}; known: {', '.join(CATALOG)}")
        cls = CATALOG[cls_name]
        if candidates is None:
            if resting != "upright":
                return GraspChoice(
                    GraspStatus.NOT_UPRIGHT, None, None, reason=f"no top-down grasp for a block lying {resting}"
                )
            cands = grasp_candidates(cls, np.asarray(position, dtype=float), yaw, self.config)
        else:
            cands = list(candidates)
        if not cands:
            why = (
                f"{cls_name} is wider than the gripper's {MAX_OPENING} m stroke"
                if candidates is None
                else f"no grasp of {cls_name} takes it {resting} and puts it down {target_resting}"
            )
            return GraspChoice(GraspStatus.TOO_WIDE, None, None, reason=why)
        scored = sorted(
            (self.score_grasp(c, np.asarray(q_current, dtype=float)) for c in cands), key=lambda s: -s.score
        )
        usable = [s for s in scored if s.ok]
        if not usable:
            reasons = "; ".join(f"{s.candidate.name}: {s.reason}" for s in scored)
            status = scored[0].status if scored else GraspStatus.UNREACHABLE
            return GraspChoice(
                status,
                None,
                None,
                tuple(scored),
                reason=f"no valid grasp ({reasons})",
                compute_time=time.perf_counter() - t0,
            )
        pairs: list[tuple[float, ScoredGrasp, PlacePose]] = []
        all_places: list[PlacePose] = []
        for g in usable:
            places = self.score_place(cls, g, target, target_yaw, resting=target_resting, yaws=target_yaws)
            all_places.extend(places)
            pairs.extend((g.score + p.score, g, p) for p in places if p.ok)
        pairs.sort(key=lambda x: -x[0])
        best = pairs[0] if pairs else None
        dt = time.perf_counter() - t0
        if best is None:
            reasons = "; ".join(sorted({p.reason for p in all_places}))
            return GraspChoice(
                GraspStatus.NO_PLACE,
                None,
                None,
                tuple(scored),
                tuple(all_places),
                reason=f"target unreachable ({reasons})",
                compute_time=dt,
            )
        _, g, p = best
        log.debug("grasp %s for %s (score %.3f), place yaw %.3f", g.candidate.name, cls_name, g.score, p.block_yaw)
        return GraspChoice(
            GraspStatus.OK,
            g,
            p,
            tuple(scored),
            tuple(all_places),
            compute_time=dt,
            pairs=tuple((a, b) for _, a, b in pairs),
        )
