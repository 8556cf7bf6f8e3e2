"""Report of one run: ``report.md`` with summary and per-block tables, and PNG plots.

Plots (matplotlib, Agg, no global pyplot state):

- ``joints.png``: joint positions against their limits and joint speeds against the velocity limit,
  over simulated time, with each block's span shaded;
- ``sigma.png``: ``sigma_min`` of the tool Jacobian over time with the singularity margin;
- ``clearance.png``: the arm's distance to the table, ledge and wall over time, the free moves marked;
- ``timeline.png``: per-block timeline on the KPI clock (perception wall time, planning wall time,
  executed motion time, split into the motion phases the executor recorded).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from megapick.model.scenario import Scenario
from megapick.run.clearance import free_move_mask, free_move_windows
from megapick.run.kpis import BlockRecord, RunRecord
from megapick.run.pipeline import run_traced
from megapick.run.traces import RunTraces

log = logging.getLogger(__name__)

# Figures other systems of the course reported per block (../shared/reference/workcell.md): (KPI 1-1, 1-2, 2-1)
PEER_FIGURES: tuple[tuple[str, str, str, str], ...] = (
    ("seed report (YOLO + straight-line differential kinematics, 0.3/0.1 m/s)", "3", "24-25", "27-28"),
    ("a group with YOLOv5 + ICP, Bezier detours", "11-15", "24-25", "35-40"),
    ("a group with analytic IK + joint-space cubic moves", "14", "33", "47"),
)
PHASE_COLORS = {"perception": "#4C72B0", "planning": "#DD8452", "motion": "#55A868"}
MOTION_SHADES = ("#3E8E54", "#6DBB82")
PLANNING_SHADES = ("#DD8452", "#EBA77F")
PERCEPTION_PHASES = ("perception", "perceive", "detect", "detection", "sensing")
PLANNING_PHASES = ("planning", "plan", "ik", "grasp", "grasps", "timing")
END_PHASES = ("end", "done", "idle", "failed", "success")
MAX_PLOT_POINTS = 20000
_BOX = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8}


@dataclass(frozen=True)
class Report:
    """Files written by :func:`write_report`."""

    markdown: Path
    plots: dict[str, Path]


# --- numbers -------------------------------------------------------------------------------------
def _finite(values: Sequence[float]) -> np.ndarray:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    return a[np.isfinite(a)]


def _median(values: Sequence[float]) -> float:
    a = _finite(values)
    return float(np.median(a)) if len(a) else math.nan


def _worst(values: Sequence[float]) -> float:
    a = _finite(values)
    return float(np.max(a)) if len(a) else math.nan


def _fmt(v: float | None, digits: int = 2, scale: float = 1.0) -> str:
    if v is None or not math.isfinite(float(v)):
        return "-"
    return f"{float(v) * scale:.{digits}f}"


def _md_cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _phase_kind(phase: str) -> str:
    p = phase.lower()
    if p in PERCEPTION_PHASES or p.startswith(("percep", "detect", "sensing", "render")):
        return "perception"
    if p in PLANNING_PHASES or p.startswith("plan"):
        return "planning"
    return "motion"


def motion_segments(
    events: Sequence[tuple[float, str, str]], end_time: float | None = None
) -> dict[str, list[tuple[str, float]]]:
    """Durations of the motion phases of each block from the events.

    Each event starts a phase that lasts until the next event (of any block) or ``end_time``.
    Phases named as perception/planning or end markers, and zero-length phases, are left out.

    Returns:
        block id -> list of (phase, duration s) in order.
    """
    ev = sorted(events, key=lambda e: e[0])
    out: dict[str, list[tuple[str, float]]] = {}
    for i, (t, block, phase) in enumerate(ev):
        t_next = ev[i + 1][0] if i + 1 < len(ev) else end_time
        if t_next is None or phase.lower() in END_PHASES or _phase_kind(phase) != "motion":
            continue
        d = float(t_next) - float(t)
        if d > 0:
            out.setdefault(block, []).append((phase, d))
    return out


def block_spans(
    events: Sequence[tuple[float, str, str]], end_time: float | None = None
) -> list[tuple[str, float, float]]:
    """(block id, first event time, end time) of each block in the order they started."""
    ev = sorted(events, key=lambda e: e[0])
    spans: list[tuple[str, float, float]] = []
    for i, (t, block, _) in enumerate(ev):
        t_next = ev[i + 1][0] if i + 1 < len(ev) else (end_time if end_time is not None else t)
        if spans and spans[-1][0] == block:
            spans[-1] = (block, spans[-1][1], float(t_next))
        else:
            spans.append((block, float(t), float(t_next)))
    return spans


# --- plots ---------------------------------------------------------------------------------------
def _figure(w: float, h: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), dpi=100, layout="constrained")


def _decimate(t: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    step = max(1, int(math.ceil(len(t) / MAX_PLOT_POINTS)))
    return (t[::step], *(y[::step] for y in ys))


def _limits(traces: RunTraces) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    lo, hi, vel = traces.q_lower, traces.q_upper, traces.qd_limit
    if lo is None or hi is None or vel is None:
        try:
            from megapick import ROBOT_SRDF, ROBOT_URDF
            from planning.robot import RobotModel

            robot = RobotModel(ROBOT_URDF, ROBOT_SRDF, load_geometry=False)
            lo = robot.lower if lo is None else lo
            hi = robot.upper if hi is None else hi
            vel = robot.velocity if vel is None else vel
        except Exception as exc:  # noqa: BLE001 - plots without limits rather than no plots
            log.warning("joint limits unavailable for the plots: %s", exc)
    return _vec_or_none(lo), _vec_or_none(hi), _vec_or_none(vel)


def _vec_or_none(a: object) -> np.ndarray | None:
    return None if a is None else np.asarray(a, dtype=float).reshape(-1)


def _shade_blocks(ax, spans: list[tuple[str, float, float]], label: bool) -> None:
    for i, (block, t0, t1) in enumerate(spans):
        if t1 <= t0:
            continue
        ax.axvspan(t0, t1, color="0.92" if i % 2 == 0 else "0.97", zorder=0, lw=0)
        if label:
            ax.text(
                (t0 + t1) / 2,
                1.01,
                block,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=7,
                color="0.35",
            )


def plot_joints(traces: RunTraces, path: Path) -> Path:
    """Joint positions against limits (left) and speeds against the velocity limit (right)."""
    lo, hi, vel = _limits(traces)
    t, q, qd = _decimate(traces.t, traces.q, traces.qd)
    n = q.shape[1]
    spans = block_spans(traces.events, float(traces.t[-1]) if len(traces.t) else None)
    fig = _figure(13, 1.7 * n + 1.0)
    axes = fig.subplots(n, 2, sharex=True, squeeze=False)
    for j in range(n):
        name = traces.joint_names[j] if j < len(traces.joint_names) else f"joint {j}"
        ax = axes[j, 0]
        _shade_blocks(ax, spans, label=(j == 0))
        ax.plot(t, q[:, j], color="C0", lw=1.2)
        qmin, qmax = float(np.min(q[:, j])), float(np.max(q[:, j]))
        pad = max(0.15 * (qmax - qmin), 0.1)
        view = (qmin - pad, qmax + pad)
        note = []
        if lo is not None and hi is not None:
            for lim in (lo[j], hi[j]):
                if view[0] - 2 * pad <= lim <= view[1] + 2 * pad:
                    ax.axhline(lim, color="C3", ls="--", lw=1)
                    view = (min(view[0], lim - 0.05), max(view[1], lim + 0.05))
            margin = min(qmin - lo[j], hi[j] - qmax)
            note.append(f"limits [{lo[j]:.2f}, {hi[j]:.2f}], closest {margin:.2f} rad")
        ax.set_ylim(*view)
        ax.set_ylabel(f"{name}\nq (rad)", fontsize=8)
        if note:
            ax.text(
                0.01,
                0.94,
                note[0],
                transform=ax.transAxes,
                fontsize=7,
                va="top",
                bbox=_BOX,
                color="C3" if margin < 0.1 else "0.2",
            )
        ax.grid(alpha=0.3)
        ax = axes[j, 1]
        _shade_blocks(ax, spans, label=(j == 0))
        ax.plot(t, qd[:, j], color="C2", lw=1.2)
        peak = float(np.max(np.abs(qd[:, j]))) if len(qd) else 0.0
        if vel is not None:
            v = float(vel[j])
            ax.axhline(v, color="C3", ls="--", lw=1)
            ax.axhline(-v, color="C3", ls="--", lw=1)
            ax.set_ylim(-1.15 * max(v, peak), 1.15 * max(v, peak))
            ax.text(
                0.01,
                0.94,
                f"peak |qd| {peak:.2f} rad/s = {100 * peak / v:.0f}% of the limit {v:.2f}",
                transform=ax.transAxes,
                fontsize=7,
                va="top",
                bbox=_BOX,
                color="C3" if peak > v else "0.2",
            )
        ax.set_ylabel("qd (rad/s)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("simulated time (s)")
    axes[-1, 1].set_xlabel("simulated time (s)")
    axes[0, 0].set_title("joint positions (limits dashed red)", fontsize=10, pad=14)
    axes[0, 1].set_title("joint speeds (velocity limit dashed red)", fontsize=10, pad=14)
    fig.savefig(path)
    return path


def plot_sigma(traces: RunTraces, path: Path) -> Path:
    """sigma_min over time with the margin; time spent under the margin shaded red."""
    t, s = _decimate(traces.t, traces.sigma)
    spans = block_spans(traces.events, float(traces.t[-1]) if len(traces.t) else None)
    fig = _figure(11, 4.0)
    ax = fig.subplots()
    _shade_blocks(ax, spans, label=True)
    ax.plot(t, s, color="C0", lw=1.3, label="sigma_min of the tool Jacobian")
    m = float(traces.sigma_margin)
    ax.axhline(m, color="C3", ls="--", lw=1, label=f"margin {m:g}")
    ax.fill_between(t, s, m, where=s < m, color="C3", alpha=0.3, interpolate=True, label="below the margin")
    finite = np.isfinite(s)
    if finite.any():
        i = int(np.nanargmin(np.where(finite, s, np.inf)))
        ax.plot(t[i], s[i], "v", color="C3")
        ax.annotate(
            f"min {s[i]:.3f} at {t[i]:.1f} s", (t[i], s[i]), textcoords="offset points", xytext=(6, -12), fontsize=8
        )
        ax.set_ylim(0, max(float(np.nanmax(s)) * 1.1, 2 * m))
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("sigma_min")
    ax.set_title("distance from singularity along the executed motion", fontsize=10, pad=14)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, fontsize=8, frameon=False)
    fig.savefig(path)
    return path


def plot_clearance(traces: RunTraces, path: Path) -> Path:
    """The arm's distance to the table, ledge and wall over time; the free moves (approach, transfer) drawn
    darker, their smallest value marked, the margin they are meant to keep dashed."""
    assert traces.clearance is not None
    end = float(traces.t[-1]) if len(traces.t) else 0.0
    spans = block_spans(traces.events, end if len(traces.t) else None)
    fig = _figure(11, 4.0)
    ax = fig.subplots()
    _shade_blocks(ax, spans, label=True)
    mm = traces.clearance * 1000.0
    ax.plot(traces.t, mm, color="0.6", lw=1.0, label="distance to the table, ledge and wall")
    windows = [w for block in free_move_windows(traces.events, end).values() for w in block]
    free = free_move_mask(traces.t, windows)
    ax.plot(traces.t, np.where(free, mm, np.nan), color="C0", lw=1.5, label="during free moves")
    m = 1000.0 * float(traces.clearance_margin)
    ax.axhline(m, color="C3", ls="--", lw=1, label=f"{m:g} mm")
    if free.any():
        i = int(np.flatnonzero(free)[np.argmin(mm[free])])
        ax.plot(traces.t[i], mm[i], "v", color="C3")
        ax.annotate(
            f"free moves: min {mm[i]:.1f} mm at {traces.t[i]:.1f} s",
            (traces.t[i], mm[i]),
            textcoords="offset points",
            xytext=(6, -12),
            fontsize=8,
        )
    finite = np.isfinite(mm)
    if finite.any():
        ax.set_ylim(min(0.0, float(np.min(mm[finite]))), float(np.max(mm[finite])) * 1.1 + 1.0)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("clearance (mm)")
    ax.set_title("clearance of the arm and gripper along the executed motion", fontsize=10, pad=14)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, fontsize=8, frameon=False)
    fig.savefig(path)
    return path


def _scaled(
    kind: str, total: float, parts: Sequence[tuple[str, float]], clock: float
) -> list[tuple[str, str, float, float]]:
    """Segments of one kind that add up to ``total``: ``parts`` scaled to it, or one bar if there are none."""
    segs: list[tuple[str, str, float, float]] = []
    if not (math.isfinite(total) and total > 0):
        return segs
    psum = sum(d for _, d in parts)
    if not parts or psum <= 0:
        return [(kind, kind, clock, float(total))]
    scale = total / psum
    for label, d in parts:
        segs.append((kind, label, clock, d * scale))
        clock += d * scale
    return segs


def timeline_segments(run: RunRecord, events: Sequence[tuple[float, str, str]] = (), end_time: float | None = None):
    """Per-block bars on the KPI clock: perception, planning, then motion.

    Blocks follow each other in the order they were executed (their first event). Planning is
    split by the block's ``plan_*`` phases and motion by the events (else by the block's motion
    phases); the parts are scaled so each kind adds up to its KPI field.

    Returns:
        list of (block record, list of (kind, phase label, start s, duration s)).
    """
    motions = motion_segments(events, end_time)
    first: dict[str, float] = {}
    for t, block, _ in events:
        first[block] = min(first.get(block, math.inf), float(t))
    # execution order (first event of each block); blocks never executed keep their order, last
    blocks = sorted(run.blocks, key=lambda b: (first.get(b.id, math.inf), run.blocks.index(b)))
    clock = 0.0
    rows = []
    for b in blocks:
        phases = [(k, float(v)) for k, v in b.phases.items() if math.isfinite(v) and v > 0]
        plan_parts = [
            (k.removeprefix("plan_").removeprefix("plan"), v) for k, v in phases if _phase_kind(k) == "planning"
        ]
        motion_parts = motions.get(b.id) or [(k, v) for k, v in phases if _phase_kind(k) == "motion"]
        segs = _scaled("perception", float(b.kpi_1_1_detection_s), [], clock)
        clock += sum(d for *_, d in segs)
        plan = _scaled("planning", float(b.kpi_1_2_planning_s), plan_parts, clock)
        clock += sum(d for *_, d in plan)
        motion = _scaled("motion", float(b.kpi_1_2_motion_s), motion_parts, clock)
        clock += sum(d for *_, d in motion)
        rows.append((b, segs + plan + motion))
    return rows


def plot_timeline(run: RunRecord, traces: RunTraces | None, path: Path) -> Path:
    """Gantt chart of the blocks: perception / planning / motion phases on the KPI clock.

    Colours by kind (perception, planning, motion); the motion phases alternate two greens and are
    named inside the bar where they are wide enough.
    """
    from matplotlib.patches import Patch

    events = traces.events if traces is not None else []
    end = float(traces.t[-1]) if traces is not None and len(traces.t) else None
    rows = timeline_segments(run, events, end)
    clock_end = max((t0 + d for _, segs in rows for _, _, t0, d in segs), default=0.0)
    span = max(clock_end * 1.45, 1.0)
    fig = _figure(12, 1.6 + 0.6 * max(1, len(rows)))
    ax = fig.subplots()
    for i, (b, segs) in enumerate(rows):
        y = len(rows) - 1 - i
        k_motion = k_plan = 0
        for kind, label, t0, d in segs:
            if kind == "motion":
                color = MOTION_SHADES[k_motion % 2]
                k_motion += 1
            elif kind == "planning":
                color = PLANNING_SHADES[k_plan % 2]
                k_plan += 1
            else:
                color = PHASE_COLORS[kind]
            ax.barh(y, d, left=t0, height=0.62, color=color, edgecolor="white", lw=0.5)
            if label != kind and d > (len(label) + 2) * span * 0.0045:  # ~4.5 px per character of 6 pt text
                ax.text(t0 + d / 2, y, label.replace("_", " "), ha="center", va="center", fontsize=6, color="white")
        end_t = segs[-1][2] + segs[-1][3] if segs else 0.0
        if b.success:
            text = f" {b.kpi_2_1_total_s:.1f} s"
        else:
            reason = b.failure or "no reason recorded"
            text = f" {b.kpi_2_1_total_s:.1f} s  FAILED: {reason[:48]}{'...' if len(reason) > 48 else ''}"
        ax.text(end_t, y, text, va="center", fontsize=8, color="0.15" if b.success else "C3")
    ax.set_yticks(range(len(rows)), [f"{b.id}\n{b.cls}" for b, _ in reversed(rows)], fontsize=8)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.set_xlim(0, span)
    ax.set_xlabel("KPI clock (s): perception and planning wall time + executed (simulated) motion time")
    ax.set_title(
        f"per-block timeline: {run.scenario} / {run.planner} / {run.perception} / seed {run.seed}", fontsize=10
    )
    ax.grid(axis="x", alpha=0.3)
    legend = [
        Patch(color=PHASE_COLORS["perception"], label="perception (KPI 1-1)"),
        Patch(color=PLANNING_SHADES[0], label="planning (KPI 1-2, wall time)"),
        Patch(color=MOTION_SHADES[0], label="motion (KPI 1-2, sim time)"),
    ]
    fig.legend(handles=legend, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    fig.savefig(path)
    return path


# --- markdown ------------------------------------------------------------------------------------
def _construction_lines(run: RunRecord) -> list[str]:
    """The construction's section: the design beside what was built, and every brick's pose error."""
    c = run.construction
    if c is None:
        return []
    lines = [
        f"## Construction: {_md_cell(str(c['design']))}",
        "",
        f"{c['bricks_placed']} of {c['bricks_total']} bricks placed; "
        f"{'standing' if c['standing'] else 'NOT standing'} after {_fmt(c['stand_time_s'], 1)} s; "
        f"{'standing' if c['standing_after_jolt'] else 'NOT standing'} after a {_fmt(c['jolt_speed_m_s'], 2)} m/s "
        f"jolt of the table (the structure slid {_fmt(c['jolt_slide_m'], 1, 1000)} mm as a whole); "
        f"build order planned in {_fmt(c['build_order_s'], 3)} s.",
        "",
    ]
    if c.get("picture"):
        lines += [f"![design and built structure]({c['picture']})", ""]
    lines += [
        "| brick | class | level | block | error (mm) | yaw (deg) | height (mm) | after the jolt (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in c["bricks"]:
        jolt = r.get("after_jolt") or {}
        lines.append(
            f"| {r['id']} | {r['class']} | {r['level']} | {_md_cell(str(r['block'] or '-'))} "
            f"| {_fmt(r['position_error_m'], 2, 1000)} | {_fmt(r['yaw_error_rad'], 2, 180 / math.pi)} "
            f"| {_fmt(r['z_error_m'], 2, 1000)} | {_fmt(jolt.get('position_error_m'), 2, 1000)} |"
        )
    return lines + [""]


def _summary_lines(run: RunRecord) -> list[str]:
    ok = [b for b in run.blocks if b.success]
    cycle = float(sum(_finite([b.kpi_2_1_total_s for b in run.blocks])))
    result = "SUCCESS" if run.success else "FAILED"
    lines = [
        f"# Run report: {run.scenario}",
        "",
        f"**{result}**: {run.blocks_placed} of {run.blocks_total} blocks placed"
        + (f"; the run stopped: {run.failure}" if run.failure else ""),
        "",
        "| | |",
        "|---|---|",
        f"| scenario | {_md_cell(run.scenario)} |",
        f"| planner | {_md_cell(run.planner)} |",
        f"| perception | {_md_cell(run.perception)} |",
        f"| seed | {run.seed} |",
        f"| blocks placed | {run.blocks_placed} / {run.blocks_total} |",
        f"| simulated time | {_fmt(run.sim_time_s, 1)} s |",
        f"| wall time | {_fmt(run.wall_time_s, 1)} s |",
        f"| KPI 1-1 detection, median per block | {_fmt(_median([b.kpi_1_1_detection_s for b in run.blocks]), 3)} s |",
        f"| KPI 1-2 move, median per placed block | {_fmt(_median([b.kpi_1_2_move_s for b in ok]), 2)} s |",
        f"| of which planning (median) | {_fmt(_median([b.kpi_1_2_planning_s for b in ok]), 2)} s |",
        f"| KPI 2-1 total, median per placed block | {_fmt(_median([b.kpi_2_1_total_s for b in ok]), 2)} s |",
        f"| cycle time, every block (sum of KPI 2-1) | {_fmt(cycle, 1)} s |",
        f"| placement error, worst placed block | {_fmt(_worst([b.placement_error_m for b in ok]), 1, 1000)} mm |",
        f"| yaw error, worst placed block | {_fmt(_worst([b.yaw_error_rad for b in ok]), 2, 180 / math.pi)} deg |",
        f"| smallest sigma_min | {_fmt(-_worst([-b.min_sigma for b in run.blocks]), 3)} |",
        f"| smallest clearance of a free move | "
        f"{_fmt(-_worst([-b.min_clearance_m for b in run.blocks]), 1, 1000)} mm |",
        f"| collisions | {sum(b.collisions for b in run.blocks)} |",
        f"| retries | {sum(b.retries for b in run.blocks)} |",
        "",
        "## Compared with the seed and the course's peers (their own figures, per block)",
        "",
        "| system | KPI 1-1 detection (s) | KPI 1-2 move (s) | KPI 2-1 total (s) |",
        "|---|---|---|---|",
        f"| **this run** ({_md_cell(run.planner)}, {_md_cell(run.perception)}; median) | "
        f"{_fmt(_median([b.kpi_1_1_detection_s for b in run.blocks]), 2)} | "
        f"{_fmt(_median([b.kpi_1_2_move_s for b in ok]), 2)} | {_fmt(_median([b.kpi_2_1_total_s for b in ok]), 2)} |",
    ]
    lines += [f"| {name} | {a} | {b} | {c} |" for name, a, b, c in PEER_FIGURES]
    lines += [
        "",
        "The peers' totals for the two groups are the sums of their reported detection and move times.",
        "Whole runs they reported: 5 blocks of assignment 2 in 1 min 38 s (the YOLOv5 + ICP group), 3 blocks in",
        "184 s (the analytic IK group); compare with the cycle time above.",
        "KPI 1-2 here counts planning wall time plus simulated motion time (see docs/kpis.md).",
    ]
    return lines


def _block_lines(run: RunRecord) -> list[str]:
    head = (
        "| block | class | detected | result | KPI 1-1 (s) | planning (s) | motion (s) | KPI 1-2 (s) | KPI 2-1 (s) "
        "| position error (mm) | yaw error (deg) | path (rad) | min sigma | min clearance (mm) | stack level "
        "| collisions | retries |"
    )
    lines = ["## Blocks", "", head, "|" + "---|" * 17]
    for b in run.blocks:
        lines.append(
            "| "
            + " | ".join(
                [
                    _md_cell(b.id),
                    _md_cell(b.cls),
                    _md_cell(b.detected_class or "-"),
                    "ok" if b.success else "**failed**",
                    _fmt(b.kpi_1_1_detection_s, 3),
                    _fmt(b.kpi_1_2_planning_s, 2),
                    _fmt(b.kpi_1_2_motion_s, 2),
                    _fmt(b.kpi_1_2_move_s, 2),
                    _fmt(b.kpi_2_1_total_s, 2),
                    _fmt(b.placement_error_m, 1, 1000),
                    _fmt(b.yaw_error_rad, 2, 180 / math.pi),
                    _fmt(b.path_length_rad, 2),
                    _fmt(b.min_sigma, 3),
                    _fmt(b.min_clearance_m, 1, 1000),
                    str(b.stack_level) if b.stack_level >= 0 else "-",
                    str(b.collisions),
                    str(b.retries),
                ]
            )
            + " |"
        )
    failed: list[BlockRecord] = [b for b in run.blocks if not b.success]
    if failed:
        lines += ["", "## Failures", ""]
        lines += [
            f"- **{_md_cell(b.id)}** ({_md_cell(b.cls)}): {_md_cell(b.failure or 'no reason recorded')}" for b in failed
        ]
    return lines


def write_report(run: RunRecord, traces: RunTraces | None, out_dir: str | Path) -> Report:
    """Write ``report.md`` and the plots of one run into ``out_dir``.

    Args:
        run: the run's KPI record.
        traces: joint / sigma traces and phase events (``None`` or empty: only the timeline is drawn).
        out_dir: folder to write into (created).

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plots: dict[str, Path] = {}
    has_traces = traces is not None and len(traces.t) > 1
    if has_traces:
        plots["joints"] = plot_joints(traces, out / "joints.png")
        plots["sigma"] = plot_sigma(traces, out / "sigma.png")
        if traces.clearance is not None:
            plots["clearance"] = plot_clearance(traces, out / "clearance.png")
    if run.blocks:
        plots["timeline"] = plot_timeline(run, traces, out / "timeline.png")
    lines = _summary_lines(run) + [""] + _construction_lines(run) + _block_lines(run) + ["", "## Plots", ""]
    captions = {
        "timeline": "Per-block timeline (perception, planning, motion phases)",
        "joints": "Joint positions and speeds against their limits",
        "sigma": "sigma_min over time with the margin",
        "clearance": "Clearance to the table, ledge and wall over time",
    }
    for key in ("timeline", "joints", "sigma", "clearance"):
        if key in plots:
            lines += [f"### {captions[key]}", "", f"![{captions[key]}]({plots[key].name})", ""]
    if not has_traces:
        lines += ["(no joint traces were recorded for this run)", ""]
    md = out / "report.md"
    md.write_text("\n".join(lines), encoding="utf-8")
    log.info("report written to %s (%d plots)", md, len(plots))
    return Report(md, plots)


def run_and_report(scenario: Scenario, *, out_dir: str | Path, **kwargs: Any) -> RunRecord:
    """Run ``scenario`` (:func:`megapick.run.pipeline.run_traced`, same keyword arguments) and write its
    ``kpis.json``, ``report.md`` and plots into ``out_dir``.

    Returns:
        The run's KPI record.
    """
    record, traces = run_traced(scenario, out_dir=out_dir, **kwargs)
    write_report(record, traces, out_dir)
    return record
