"""``seed-linear``: the seed system's motion method, kept as the baseline for side-by-side comparisons.

As the seed's report describes it: the tool moves on straight lines at a set speed (0.3 m/s in free
space, 0.1 m/s near the block), tracked by inverse differential kinematics at 1 kHz,

    q_dot = J^+ (v_des + K e),   e = [p_des - p(q); log(R_des R(q)^T)],

with position and orientation gains ``K = diag(kp_pos I3, kp_rot I3)`` and a damped pseudo-inverse
``J^+ = J^T (J J^T + lambda^2 I)^-1``; no planner and no collision checking. To cross the table it
first goes up, then to one of two fixed checkpoints (the one on the side of the goal), then to the
goal, stopping at each.

The checkpoints of this cell (world, m): ``(0.3, 0.65, 1.15)`` and ``(0.7, 0.65, 1.15)``, tool pointing
down. The seed placed its two checkpoints on either side of the table, at the course's approach height
(a block at z 0.92 approached from z 1.1); here they are 5 cm above our approach poses (tcp at z ~1.07)
and 0.2 m to either side of the base (x 0.5), and 0.3 m in front of the base axis (y 0.35), away from
the back wall (y -0.02). The front distance is what keeps the arm off the wall: the UR5's home branch
(q0 of the course) has the elbow on the far side of the base from the tool, so the closer the tool passes
in front of the base, the more the arm folds and the farther back the elbow swings. With the tool
crossing between the checkpoints at y 0.55 (the first choice) the elbow reaches y 0.05 and, with the
wrist turned, the forearm and upper arm touch the wall; at y 0.65 the elbow stays at y >= 0.15
(``tests/test_baseline.py`` checks every line of the cell against the planning collision checker).
Free moves pass the checkpoint on the start's side, then the one on the goal's side when that differs
(x < ``side_x`` is the left side), so the tool crosses in front of the base only on the checked line
between the two.

Every line has a trapezoidal speed profile (``accel``, 2 m/s^2 by default: 0.15 s of ramp at 0.3 m/s;
the seed's report gives none, but a velocity step is not executable) and ends with a short settle
phase in which the feedback alone brings the error under the tolerance. Joint speeds are saturated
at the velocity limits, as a robot driver would; the resulting tracking error is reported.
The output is a :class:`planning.trajectory.SampledTrajectory` with knots at 1 kHz.

Example:
    >>> planner = SeedLinearPlanner(robot)
    >>> res = planner.move_linear(q, T_above_block, speed=0.3)
    >>> res.trajectory.duration
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from enum import Enum

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from planning.errors import PlanningError
from planning.robot import RobotModel
from planning.symbolic import SymbolicKinematics
from planning.trajectory import SampledTrajectory

log = logging.getLogger(__name__)

__all__ = ["BaselineResult", "BaselineStatus", "SeedLinearConfig", "SeedLinearPlanner"]


class BaselineStatus(Enum):
    """Outcome of a seed-linear motion."""

    OK = "ok"
    SINGULAR = "singular"  # sigma_min fell below the floor: the differential IK lost control
    JOINT_LIMITS = "joint_limits"  # a joint left its limits
    TRACKING = "tracking"  # the tool strayed from the line, or did not settle at the goal


@dataclass(frozen=True)
class SeedLinearConfig:
    """Settings of the seed-linear baseline.

    Attributes:
        free_speed: tool speed in free space (m/s).
        near_speed: tool speed near the block: descents, lifts, retreats (m/s).
        rate: control rate (Hz).
        kp_pos: position gain (1/s).
        kp_rot: orientation gain (1/s).
        damping: damping ``lambda`` of the pseudo-inverse.
        accel: tool acceleration of the trapezoidal speed profile (m/s^2).
        rot_speed: largest tool rotation speed (rad/s): sets the duration of rotation-dominated moves.
        checkpoints: the two checkpoints (world xyz, m): first the left one (small x), then the right one.
        side_x: goals with x below this (m) go through the left checkpoint, the others through the right one.
        tol_pos: the motion ends when the position error is below this (m) ...
        tol_rot: ... and the rotation error below this (rad).
        settle_time: longest settle phase after the nominal end of a line (s).
        max_tracking_error: largest allowed distance from the commanded point during a line (m).
        sigma_floor: sigma_min below which the motion is stopped as singular.
    """

    free_speed: float = 0.3
    near_speed: float = 0.1
    rate: float = 1000.0
    kp_pos: float = 20.0
    kp_rot: float = 20.0
    damping: float = 0.01
    accel: float = 2.0
    rot_speed: float = 1.0
    checkpoints: tuple[tuple[float, float, float], tuple[float, float, float]] = field(
        default=((0.3, 0.65, 1.15), (0.7, 0.65, 1.15))
    )
    side_x: float = 0.5
    tol_pos: float = 5e-4
    tol_rot: float = 5e-3
    settle_time: float = 0.5
    max_tracking_error: float = 0.02
    sigma_floor: float = 1e-3

    def __post_init__(self) -> None:
        for name in (
            "free_speed",
            "near_speed",
            "rate",
            "kp_pos",
            "kp_rot",
            "accel",
            "rot_speed",
            "tol_pos",
            "tol_rot",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise PlanningError(f"SeedLinearConfig.{name} must be positive, got {v}")
        if np.asarray(self.checkpoints, dtype=float).shape != (2, 3):
            raise PlanningError(f"SeedLinearConfig.checkpoints must be two xyz points, got {self.checkpoints}")
        if self.kp_pos / self.rate > 0.5 or self.kp_rot / self.rate > 0.5:
            raise PlanningError(f"gains {self.kp_pos}, {self.kp_rot} 1/s are too high for a {self.rate} Hz loop")


@dataclass(frozen=True)
class BaselineResult:
    """A seed-linear motion.

    Attributes:
        status: see :class:`BaselineStatus`.
        trajectory: the joint trajectory (1 kHz knots), up to where it stopped on failure.
        reason: a sentence.
        min_sigma: smallest sigma_min along the motion.
        pos_error: final position error of the tool (m).
        rot_error: final rotation error of the tool (rad).
        max_tracking_error: largest distance from the commanded point (m).
        max_joint_speed: largest joint speed as a fraction of its limit (1.0 = saturated).
        segments: ``(name, t_start, t_end)`` of each line (s).
    """

    status: BaselineStatus
    trajectory: SampledTrajectory
    reason: str
    min_sigma: float
    pos_error: float
    rot_error: float
    max_tracking_error: float
    max_joint_speed: float
    segments: tuple[tuple[str, float, float], ...] = ()

    @property
    def ok(self) -> bool:
        """True when the status is OK."""
        return self.status is BaselineStatus.OK

    @property
    def duration(self) -> float:
        """Duration of the motion (s)."""
        return self.trajectory.duration

    @property
    def q_end(self) -> np.ndarray:
        """Final configuration (n,)."""
        return self.trajectory.q[-1].copy()


def _log3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix (3, 3); exact also near pi."""
    c = 0.5 * (np.trace(R) - 1.0)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(v))
    if c > 0.9:  # small angles: theta / sin(theta) is well conditioned
        th = np.arctan2(s, c)
        return v * (th / s if s > 1e-12 else 1.0)
    return Rotation.from_matrix(R).as_rotvec()


def _exp3_batch(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (k, 3, 3) of rotation vectors (k, 3) (Rodrigues)."""
    th = np.linalg.norm(w, axis=1)
    k = w / np.where(th > 1e-12, th, 1.0)[:, None]
    Kx = np.zeros((w.shape[0], 3, 3))
    Kx[:, 0, 1], Kx[:, 0, 2], Kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    Kx[:, 1, 0], Kx[:, 2, 0], Kx[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    st, ct = np.sin(th)[:, None, None], (1 - np.cos(th))[:, None, None]
    return np.eye(3)[None] + st * Kx + ct * (Kx @ Kx)


class SeedLinearPlanner:
    """Straight tool lines by inverse differential kinematics, with the seed's two checkpoints.

    Args:
        robot: the robot model (the tool frame is ``robot.tool_frame``).
        config: settings; default :class:`SeedLinearConfig`.
    """

    def __init__(self, robot: RobotModel, config: SeedLinearConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else SeedLinearConfig()
        self.fid = robot.tool_frame_id
        self._build()

    # --- the controller --------------------------------------------------------------------------
    def _build(self) -> None:
        """The 1 kHz control law as a CasADi function, run in chunks of ticks by ``mapaccum``."""
        cfg = self.config
        kin = SymbolicKinematics(self.robot)
        q = kin.q
        R, p = kin.pose(self.robot.tool_frame)
        J = kin.jacobian_expr(self.robot.tool_frame)
        cmd = ca.SX.sym("cmd", 18)  # p_des (3), R_des column-major (9), twist (6)
        p_des, R_des, twist = cmd[0:3], ca.reshape(cmd[3:12], 3, 3), cmd[12:18]
        Re = ca.mtimes(R_des, R.T)
        v = 0.5 * ca.vertcat(Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1])
        sv = ca.norm_2(v)
        e_rot = ca.if_else(sv > 1e-12, ca.atan2(sv, 0.5 * (ca.trace(Re) - 1)) / ca.fmax(sv, 1e-12), 1.0) * v
        e = ca.vertcat(p_des - p, e_rot)
        K = ca.DM([cfg.kp_pos] * 3 + [cfg.kp_rot] * 3)
        qd = ca.mtimes(J.T, ca.solve(ca.mtimes(J, J.T) + cfg.damping**2 * ca.DM.eye(6), twist + K * e))
        ratio = ca.mmax(ca.fabs(qd) / ca.DM(self.robot.velocity))
        qd = qd / ca.fmax(1.0, ratio)
        q_next = q + qd / cfg.rate
        step = ca.Function("seed_linear_tick", [q, cmd], [q_next, qd, ca.norm_2(p_des - p), ca.norm_2(e_rot), ratio])
        self._chunk = 250
        self._ticks = step.mapaccum("seed_linear_ticks", self._chunk, [0], [0])
        self._jac_map = kin.jacobian(self.robot.tool_frame)

    def _commands(self, T_from: np.ndarray, T_to: np.ndarray, speed: float) -> tuple[np.ndarray, int]:
        """Per-tick commands (N, 18) of one line (motion ticks, then settle ticks) and the motion tick count."""
        cfg = self.config
        p0, p1 = T_from[:3, 3], T_to[:3, 3]
        L = float(np.linalg.norm(p1 - p0))
        R0 = T_from[:3, :3]
        axis_w = _log3(T_to[:3, :3] @ R0.T)  # world-frame rotation vector of the whole line
        theta = float(np.linalg.norm(axis_w))
        # path parameter s in [0, 1] with a trapezoidal profile: cruise at `speed` (or at rot_speed)
        v_s = min(speed / L if L > 1e-9 else np.inf, cfg.rot_speed / theta if theta > 1e-9 else np.inf)
        t_ramp = speed / cfg.accel
        if not np.isfinite(v_s):
            v_s = 1.0 / t_ramp
        a_s = v_s / t_ramp
        if t_ramp > 1.0 / v_s:  # too short to cruise: triangular profile
            t_ramp = float(np.sqrt(1.0 / a_s))
            v_s = a_s * t_ramp
            t_cruise = 0.0
        else:
            t_cruise = 1.0 / v_s - t_ramp
        T_line = 2 * t_ramp + t_cruise
        n_move = int(np.ceil(T_line * cfg.rate - 1e-9))
        n_settle = int(np.ceil(cfg.settle_time * cfg.rate))
        # command of tick k (k = 0 .. N-1) is the reference at time (k + 1) dt: where the state should be next
        tau = np.minimum(np.arange(1, n_move + n_settle + 1) / cfg.rate, T_line)
        t_end = T_line - tau
        s = np.where(
            tau < t_ramp,
            0.5 * a_s * tau**2,
            np.where(tau < t_ramp + t_cruise, 0.5 * a_s * t_ramp**2 + v_s * (tau - t_ramp), 1.0 - 0.5 * a_s * t_end**2),
        )
        sd = np.where(tau < t_ramp, a_s * tau, np.where(tau < t_ramp + t_cruise, v_s, a_s * t_end))
        s = np.clip(s, 0.0, 1.0)
        s[n_move:], sd[n_move:] = 1.0, 0.0
        N = len(s)
        cmd = np.empty((N, 18))
        cmd[:, 0:3] = p0 + s[:, None] * (p1 - p0)
        cmd[:, 3:12] = np.einsum("kij,jl->kil", _exp3_batch(s[:, None] * axis_w), R0).transpose(0, 2, 1).reshape(N, 9)
        cmd[:, 12:15] = sd[:, None] * (p1 - p0)
        cmd[:, 15:18] = sd[:, None] * axis_w
        return cmd, n_move

    def _run(self, q0: np.ndarray, lines: list[tuple[str, np.ndarray, float]]) -> BaselineResult:
        """Track a chain of straight lines ``(name, T_end, speed)`` from the tool pose at ``q0``."""
        cfg, robot = self.config, self.robot
        dt = 1.0 / cfg.rate
        q = np.asarray(q0, dtype=float).copy()
        qs, qds = [q[None, :]], [np.zeros((1, robot.n))]
        tracks, ratios = [np.zeros(1)], [np.zeros(1)]
        T_cmd = robot.fk(q, self.fid)
        segments = []
        t = 0.0
        status, reason = BaselineStatus.OK, ""
        for name, T_end, speed in lines:
            cmd, n_move = self._commands(T_cmd, T_end, speed)
            N = cmd.shape[0]
            out_q, out_qd, out_ep, out_er, out_ratio = [], [], [], [], []
            for c0 in range(0, N, self._chunk):
                block = cmd[c0 : c0 + self._chunk]
                pad = self._chunk - block.shape[0]
                if pad:
                    block = np.vstack([block, np.repeat(block[-1:], pad, axis=0)])
                res = self._ticks(q, block.T)
                qn = np.asarray(res[0]).T
                out_q.append(qn)
                out_qd.append(np.asarray(res[1]).T)
                out_ep.append(np.asarray(res[2]).ravel())
                out_er.append(np.asarray(res[3]).ravel())
                out_ratio.append(np.asarray(res[4]).ravel())
                q = qn[-1]
            q_next = np.vstack(out_q)[:N]
            qd = np.vstack(out_qd)[:N]
            ep, er = np.concatenate(out_ep)[:N], np.concatenate(out_er)[:N]  # error of the state before tick k
            ratio = np.concatenate(out_ratio)[:N]
            # the state after tick k is q_next[k]; its error against the goal is ep[k + 1] in the settle phase
            settled = np.flatnonzero((np.arange(N) > n_move) & (ep < cfg.tol_pos) & (er < cfg.tol_rot))
            keep = int(settled[0]) if settled.size else N  # states q_next[:keep] are kept
            q_next, qd, ep, ratio = q_next[:keep], qd[:keep], ep[:keep], ratio[:keep]
            seg_t0 = t
            bad = self._first_failure(q_next, ep, name, t)
            if bad is not None:
                k, status, reason = bad
                q_next, qd, ep, ratio = q_next[: k + 1], qd[: k + 1], ep[: k + 1], ratio[: k + 1]
            qs.append(q_next)
            qds.append(qd)
            tracks.append(ep)
            ratios.append(ratio)
            t += len(q_next) * dt
            segments.append((name, seg_t0, t))
            q = q_next[-1].copy()
            if status is not BaselineStatus.OK:
                break
            if not settled.size:
                T_now = robot.fk(q, self.fid)
                e_p = float(np.linalg.norm(T_end[:3, 3] - T_now[:3, 3]))
                e_r = float(np.linalg.norm(_log3(T_end[:3, :3] @ T_now[:3, :3].T)))
                if e_p >= cfg.tol_pos or e_r >= cfg.tol_rot:
                    status = BaselineStatus.TRACKING
                    reason = (
                        f"'{name}' did not settle in {cfg.settle_time} s: "
                        f"error {e_p * 1e3:.2f} mm / {e_r * 1e3:.2f} mrad"
                    )
                    break
            T_cmd = T_end
        Q = np.vstack(qs)
        QD = np.vstack(qds)
        QD[-1] = 0.0  # the motion ends at rest
        traj = SampledTrajectory(np.arange(len(Q)) * dt, Q, QD)
        min_sigma = float(self._sigmas(Q).min())
        if status is BaselineStatus.OK:
            reason = f"{len(lines)} line(s) in {traj.duration:.2f} s, min sigma_min {min_sigma:.3g}"
        T_f = robot.fk(Q[-1], self.fid)
        T_goal = lines[-1][1]
        ep_f = float(np.linalg.norm(T_goal[:3, 3] - T_f[:3, 3]))
        er_f = float(np.linalg.norm(_log3(T_goal[:3, :3] @ T_f[:3, :3].T)))
        max_track = float(np.concatenate(tracks).max())
        max_speed = float(min(np.concatenate(ratios).max(), 1.0))
        return BaselineResult(status, traj, reason, min_sigma, ep_f, er_f, max_track, max_speed, tuple(segments))

    def _sigmas(self, Q: np.ndarray) -> np.ndarray:
        """sigma_min (k,) of the tool Jacobian at the configurations ``Q`` (k, n), batched."""
        k = Q.shape[0]
        J = np.asarray(self._jac_map.map(k)(Q.T)).reshape(6, k, self.robot.n).transpose(1, 0, 2)
        return np.linalg.svd(J, compute_uv=False)[:, -1]

    def _first_failure(
        self, Q: np.ndarray, track: np.ndarray, name: str, t0: float
    ) -> tuple[int, BaselineStatus, str] | None:
        """Index of the first bad state of ``Q`` (k, n) with its status and reason, or None."""
        cfg, robot = self.config, self.robot
        if Q.shape[0] == 0:
            return None
        out = np.logical_or(Q - robot.lower < -1e-9, Q - robot.upper > 1e-9)
        sig = self._sigmas(Q)
        bad_limits = np.flatnonzero(out.any(axis=1))
        bad_sigma = np.flatnonzero(sig < cfg.sigma_floor)
        bad_track = np.flatnonzero(track > cfg.max_tracking_error)
        firsts = [(b[0], kind) for b, kind in ((bad_limits, 0), (bad_sigma, 1), (bad_track, 2)) if b.size]
        if not firsts:
            return None
        k, kind = min(firsts)
        k = int(k)
        tool = np.round(robot.fk(Q[k])[:3, 3], 4).tolist()
        where = f"during '{name}' at t = {t0 + (k + 1) / cfg.rate:.3f} s, tool at {tool}"
        if kind == 0:
            j = int(np.argmax(out[k]))
            return k, BaselineStatus.JOINT_LIMITS, f"{robot.joint_names[j]} left its limits ({Q[k, j]:.3f} rad) {where}"
        if kind == 1:
            return k, BaselineStatus.SINGULAR, f"sigma_min {sig[k]:.2e} < {cfg.sigma_floor} {where}"
        return (
            k,
            BaselineStatus.TRACKING,
            f"tool {track[k] * 1e3:.1f} mm off the line (> {cfg.max_tracking_error * 1e3:.0f} mm) {where}",
        )

    # --- checks ----------------------------------------------------------------------------------
    def _inputs(self, q_start, T_goal) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q_start, dtype=float)
        if q.shape != (self.robot.n,) or not np.all(np.isfinite(q)):
            raise PlanningError(f"q_start must be a finite ({self.robot.n},) array, got {q_start}")
        T = np.asarray(T_goal, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PlanningError(f"T_goal must be a finite (4, 4) pose, got {T_goal}")
        return q, T

    # --- public ----------------------------------------------------------------------------------
    def move_linear(self, q_start: np.ndarray, T_goal: np.ndarray, speed: float | None = None) -> BaselineResult:
        """One straight tool line from the tool pose at ``q_start`` to ``T_goal`` at ``speed`` (m/s).

        Args:
            q_start: start configuration (n,) (rad).
            T_goal: goal tool pose (4, 4), world.
            speed: cruise speed of the tool (m/s); default ``config.free_speed``.
        """
        q, T = self._inputs(q_start, T_goal)
        speed = self.config.free_speed if speed is None else float(speed)
        if not (np.isfinite(speed) and speed > 0):
            raise PlanningError(f"speed must be positive (m/s), got {speed}")
        return self._run(q, [("line", T, speed)])

    def checkpoint_for(self, T_goal: np.ndarray) -> np.ndarray:
        """The checkpoint (3,) on the side of a pose (4, 4): left (small x) when its x < ``config.side_x``."""
        left, right = (np.asarray(c, dtype=float) for c in self.config.checkpoints)
        return left if np.asarray(T_goal)[0, 3] < self.config.side_x else right

    def transfer_waypoints(self, q_start: np.ndarray, T_goal: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """The tool poses of a free move: ``(name, pose (4, 4))`` in order, ``T_goal`` last.

        Up to the checkpoints' height (orientation kept), to the checkpoint on the start's side (turning to
        the goal's orientation), to the one on the goal's side if that is the other one, then to the goal.
        """
        q, T = self._inputs(q_start, T_goal)
        T0 = self.robot.fk(q, self.fid)
        cp_start, cp_goal = self.checkpoint_for(T0), self.checkpoint_for(T)
        up = T0.copy()
        up[2, 3] = max(T0[2, 3], cp_start[2])
        out = [("up", up)]
        for i, cp in enumerate([cp_start] if np.allclose(cp_start, cp_goal) else [cp_start, cp_goal]):
            at_cp = T.copy()
            at_cp[:3, 3] = cp
            out.append(("to checkpoint" if i == 0 else "to other checkpoint", at_cp))
        out.append(("to goal", T))
        return out

    def transfer(self, q_start: np.ndarray, T_goal: np.ndarray) -> BaselineResult:
        """A free move through the checkpoints (see :meth:`transfer_waypoints`), at free speed."""
        q, T = self._inputs(q_start, T_goal)
        v = self.config.free_speed
        return self._run(q, [(name, P, v) for name, P in self.transfer_waypoints(q, T)])

    def coarse_transfer(self, q_start: np.ndarray, T_goal: np.ndarray, step: float = 0.01) -> np.ndarray:
        """The joint path (k, n) of :meth:`transfer`, predicted cheaply: the same lines (the same shortest
        rotations) followed at ``step`` m (and at most 0.05 rad of tool turn) per point by two damped Newton
        steps each, instead of 1 kHz control. It stays on the start's IK branch as the real motion does, so
        its wrist_3 angles are the real ones (unwrapped) to a few mrad; about 10-20 ms per transfer.

        Args:
            q_start: start configuration (n,) (rad).
            T_goal: goal tool pose (4, 4).
            step: tool distance between path points (m).
        """
        q, T = self._inputs(q_start, T_goal)
        lam2 = self.config.damping**2
        T_from = self.robot.fk(q, self.fid)
        out = [q.copy()]
        for _, T_to in self.transfer_waypoints(q, T):
            p0, p1, R0 = T_from[:3, 3], T_to[:3, 3], T_from[:3, :3]
            w = _log3(T_to[:3, :3] @ R0.T)
            n = max(1, int(np.ceil(max(np.linalg.norm(p1 - p0) / step, np.linalg.norm(w) / 0.05))))
            for s in np.linspace(1.0 / n, 1.0, n):
                p_des = p0 + s * (p1 - p0)
                R_des = _exp3_batch((s * w)[None])[0] @ R0
                for _ in range(2):
                    Tq = self.robot.fk(q, self.fid)
                    e = np.concatenate([p_des - Tq[:3, 3], _log3(R_des @ Tq[:3, :3].T)])
                    J = self.robot.jacobian(q)
                    q = q + J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
                out.append(q.copy())
            T_from = T_to
        return np.array(out)

    def wrist_after(self, q_start: np.ndarray, T_goal: np.ndarray) -> float:
        """The wrist_3 angle (rad, unwrapped) at which :meth:`transfer` from ``q_start`` arrives at ``T_goal``.

        The lines turn the tool by the shortest rotation, so the grasp yaw decides where wrist_3 ends (for a
        tool pointing down, tool yaw ``= -q1 - q6 + const`` on one branch); see :meth:`coarse_transfer`.
        """
        return float(self.coarse_transfer(q_start, T_goal)[-1, -1])

    def pick_and_place(
        self, q_start: np.ndarray, T_pick: np.ndarray, T_place: np.ndarray, approach: float = 0.18
    ) -> list[tuple[str, BaselineResult]]:
        """The seed's motions for one block, gripper actions not included.

        Phases: approach (free speed, to ``approach`` m above the pick pose), descend, lift (near speed),
        transfer (via the checkpoint), descend, retreat (near speed). Stops after a failed phase.

        Args:
            q_start: start configuration (n,) (rad), e.g. home.
            T_pick: tool pose (4, 4) at the grasp.
            T_place: tool pose (4, 4) at the release.
            approach: height of the approach poses above the grasp/release poses (m).

        Returns:
            ``(phase, result)`` pairs in order.
        """

        def above(T: np.ndarray) -> np.ndarray:
            out = np.array(T, dtype=float)
            out[2, 3] += approach
            return out

        cfg = self.config
        steps = [
            ("approach", lambda q: self.move_linear(q, above(T_pick), cfg.free_speed)),
            ("descend", lambda q: self.move_linear(q, T_pick, cfg.near_speed)),
            ("lift", lambda q: self.move_linear(q, above(T_pick), cfg.near_speed)),
            ("transfer", lambda q: self.transfer(q, above(T_place))),
            ("descend", lambda q: self.move_linear(q, T_place, cfg.near_speed)),
            ("retreat", lambda q: self.move_linear(q, above(T_place), cfg.near_speed)),
        ]
        out: list[tuple[str, BaselineResult]] = []
        q = np.asarray(q_start, dtype=float)
        for name, fn in steps:
            res = fn(q)
            out.append((name, res))
            if not res.ok:
                break
            q = res.q_end
        return out

    def with_config(self, **changes) -> SeedLinearPlanner:
        """A planner with some settings changed (``SeedLinearConfig`` field names)."""
        return SeedLinearPlanner(self.robot, replace(self.config, **changes))
