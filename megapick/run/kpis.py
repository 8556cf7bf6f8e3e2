"""KPI records of one run: per-block timings and errors, serialised to ``kpis.json``.

The KPI definitions follow the seed's report (see ``docs/kpis.md``):

- KPI 1-1 ``kpi_1_1_detection_s``: wall time of perception for the block (every camera frame
  processed for it, retries included).
- KPI 1-2 ``kpi_1_2_move_s``: from recognition until the block is released at its target: the
  planning wall time ``kpi_1_2_planning_s`` plus the executed (simulated) motion time
  ``kpi_1_2_motion_s``.
- KPI 2-1 ``kpi_2_1_total_s``: KPI 1-1 plus KPI 1-2.

The two sums are derived properties of :class:`BlockRecord`, so a record is consistent by
construction; :func:`validate_kpis` checks files written by anyone (or edited by hand).
JSON is written with NaN and infinities as ``null``.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from megapick.errors import MegapickError
from planning.trajopt import TrajOptResult, TrajOptStatus

log = logging.getLogger(__name__)

SUM_TOLERANCE = 1e-6  # s: allowed mismatch of the KPI sums in a kpis.json

# run-level keys of kpis.json, in the order they are written
KPI_FIELDS: tuple[str, ...] = (
    "scenario",
    "planner",
    "perception",
    "seed",
    "success",
    "blocks_placed",
    "blocks_total",
    "sim_time_s",
    "wall_time_s",
    "blocks",
)
# per-block keys of kpis.json (required), in the order they are written
BLOCK_FIELDS: tuple[str, ...] = (
    "id",
    "class",
    "detected_class",
    "success",
    "failure",
    "kpi_1_1_detection_s",
    "kpi_1_2_move_s",
    "kpi_1_2_planning_s",
    "kpi_1_2_motion_s",
    "kpi_2_1_total_s",
    "placement_error_m",
    "yaw_error_rad",
    "path_length_rad",
    "min_sigma",
    "collisions",
    "retries",
)
# per-block extras (optional in a kpis.json, always written by BlockRecord)
BLOCK_EXTRAS: tuple[str, ...] = (
    "planning_time_s",
    "start_resting",
    "regrasps",
    "steps",
    "stack_level",
    "target_position",
    "target_yaw",
    "final_position",
    "final_yaw",
    "phases",
    "brick",
    "spare",
    "min_clearance_m",
)

_RUN_TYPES: dict[str, tuple[type, ...]] = {
    "scenario": (str,),
    "planner": (str,),
    "perception": (str,),
    "seed": (int,),
    "success": (bool,),
    "blocks_placed": (int,),
    "blocks_total": (int,),
    "sim_time_s": (float, int, type(None)),
    "wall_time_s": (float, int, type(None)),
    "blocks": (list,),
}
_FLOAT = (float, int, type(None))  # a number or null (null = not measured)
_BLOCK_TYPES: dict[str, tuple[type, ...]] = {
    "id": (str,),
    "class": (str,),
    "detected_class": (str, type(None)),
    "success": (bool,),
    "failure": (str, type(None)),
    "kpi_1_1_detection_s": _FLOAT,
    "kpi_1_2_move_s": _FLOAT,
    "kpi_1_2_planning_s": _FLOAT,
    "kpi_1_2_motion_s": _FLOAT,
    "kpi_2_1_total_s": _FLOAT,
    "placement_error_m": _FLOAT,
    "yaw_error_rad": _FLOAT,
    "path_length_rad": _FLOAT,
    "min_sigma": _FLOAT,
    "collisions": (int,),
    "retries": (int,),
}
_NONNEGATIVE = (
    "kpi_1_1_detection_s",
    "kpi_1_2_move_s",
    "kpi_1_2_planning_s",
    "kpi_1_2_motion_s",
    "kpi_2_1_total_s",
    "placement_error_m",
    "path_length_rad",
    "collisions",
    "retries",
)


def _f(x: Any) -> float:
    """A float from a JSON value: ``None`` -> NaN."""
    return math.nan if x is None else float(x)


def _vec(x: Any) -> tuple[float, ...] | None:
    if x is None:
        return None
    return tuple(float(v) for v in np.asarray(x, dtype=float).ravel())


@dataclass
class BlockRecord:
    """KPIs of one block (``kpis.json`` ``blocks[i]``).

    Times in seconds, lengths in metres, angles in radians. NaN means "not measured" (written as
    ``null``), e.g. the placement error of a block that was never released.

    Attributes:
        id: block id of the scenario.
        cls: true class name (``"class"`` in JSON).
        detected_class: class the perception reported (``None`` if the block was never detected).
        success: the block was verified at its target within the scenario's tolerances.
        failure: ``None`` on success, else the reason (e.g. ``"no IK solution at the target"``).
        kpi_1_1_detection_s: perception wall time for this block (KPI 1-1), s.
        kpi_1_2_planning_s: planning wall time (IK, grasp choice, paths, timing), s.
        kpi_1_2_motion_s: executed motion time in simulation, s.
        placement_error_m: horizontal distance of the block from its target after release, m.
        yaw_error_rad: |yaw - target yaw| after release, modulo the class symmetry, rad.
        path_length_rad: joint-space length of the executed path (sum of |dq|), rad.
        min_sigma: smallest sigma_min of the tool Jacobian along the executed motion.
        min_clearance_m: smallest distance of the arm and gripper to the table, ledge and wall along the block's
            executed free moves (approach, transfer), m; NaN when it had none.
        collisions: number of unexpected contacts during the motion (robot with table, ledge, other blocks).
        retries: number of retries (re-perception after a failed step).
        stack_level: 0 on the table, 1 on one block, ... (``-1`` when not placed).
        target_position: (3,) bottom-face centre of the destination, world (m), or ``None``.
        target_yaw: destination yaw (rad).
        final_position: (3,) measured bottom-face centre after release, or ``None``.
        final_yaw: measured yaw after release (rad).
        phases: durations (s) of the named phases, e.g. ``{"approach": 1.2, "descend": 0.4, ...}``.
        start_resting: the resting pose the block lay in at the start (as spawned).
        regrasps: put-downs on a free spot in another resting pose before the final place (each followed by a
            new grasp).
        steps: every carry of the block in order, as text (``side_x_pos -> side_y_pos at a free spot (x, y):
            measured side_y_pos``, ``side_y_pos -> upright at the target``).
        brick: the id of the construction's brick the block built, or None.
        spare: a spare block of a construction, which the design did not need (not counted in ``blocks_total``).
    """

    id: str
    cls: str
    detected_class: str | None = None
    success: bool = False
    failure: str | None = None
    kpi_1_1_detection_s: float = 0.0
    kpi_1_2_planning_s: float = 0.0
    kpi_1_2_motion_s: float = 0.0
    placement_error_m: float = math.nan
    yaw_error_rad: float = math.nan
    path_length_rad: float = 0.0
    min_sigma: float = math.nan
    min_clearance_m: float = math.nan
    collisions: int = 0
    retries: int = 0
    stack_level: int = -1
    target_position: tuple[float, ...] | None = None
    target_yaw: float = math.nan
    final_position: tuple[float, ...] | None = None
    final_yaw: float = math.nan
    phases: dict[str, float] = field(default_factory=dict)
    start_resting: str = "upright"
    regrasps: int = 0
    steps: list[str] = field(default_factory=list)
    brick: str | None = None
    spare: bool = False

    def __post_init__(self) -> None:
        self.target_position = _vec(self.target_position)
        self.final_position = _vec(self.final_position)
        if not isinstance(self.id, str) or not self.id:
            raise MegapickError(f"BlockRecord.id must be a non-empty string, got {self.id!r}")
        if self.success and self.failure is not None:
            raise MegapickError(f"block {self.id}: a successful block has no failure reason, got {self.failure!r}")

    # derived KPIs ---------------------------------------------------------------------------
    @property
    def kpi_1_2_move_s(self) -> float:
        """KPI 1-2: planning wall time plus executed motion time (s)."""
        return float(self.kpi_1_2_planning_s) + float(self.kpi_1_2_motion_s)

    @property
    def kpi_2_1_total_s(self) -> float:
        """KPI 2-1: KPI 1-1 plus KPI 1-2 (s)."""
        return float(self.kpi_1_1_detection_s) + self.kpi_1_2_move_s

    @property
    def planning_time_s(self) -> float:
        """Alias of ``kpi_1_2_planning_s`` (the results.csv column name)."""
        return float(self.kpi_1_2_planning_s)

    def fail(self, reason: str) -> None:
        """Mark the block failed with ``reason`` (keeps the first reason when called again)."""
        self.success = False
        if self.failure is None:
            self.failure = str(reason)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this block (NaN kept as float NaN; :func:`dumps` writes it as null)."""
        return {
            "id": self.id,
            "class": self.cls,
            "detected_class": self.detected_class,
            "success": bool(self.success),
            "failure": self.failure,
            "kpi_1_1_detection_s": float(self.kpi_1_1_detection_s),
            "kpi_1_2_move_s": self.kpi_1_2_move_s,
            "kpi_1_2_planning_s": float(self.kpi_1_2_planning_s),
            "kpi_1_2_motion_s": float(self.kpi_1_2_motion_s),
            "kpi_2_1_total_s": self.kpi_2_1_total_s,
            "placement_error_m": float(self.placement_error_m),
            "yaw_error_rad": float(self.yaw_error_rad),
            "path_length_rad": float(self.path_length_rad),
            "min_sigma": float(self.min_sigma),
            "collisions": int(self.collisions),
            "retries": int(self.retries),
            "planning_time_s": self.planning_time_s,
            "stack_level": int(self.stack_level),
            "target_position": list(self.target_position) if self.target_position is not None else None,
            "target_yaw": float(self.target_yaw),
            "final_position": list(self.final_position) if self.final_position is not None else None,
            "final_yaw": float(self.final_yaw),
            "phases": {str(k): float(v) for k, v in self.phases.items()},
            "start_resting": self.start_resting,
            "regrasps": int(self.regrasps),
            "steps": list(self.steps),
            "brick": self.brick,
            "spare": bool(self.spare),
            "min_clearance_m": float(self.min_clearance_m),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BlockRecord:
        """Build a record from its JSON object (derived sums are recomputed, not read)."""
        try:
            return cls(
                id=str(d["id"]),
                cls=str(d["class"]),
                detected_class=d.get("detected_class"),
                success=bool(d["success"]),
                failure=d.get("failure"),
                kpi_1_1_detection_s=_f(d.get("kpi_1_1_detection_s")),
                kpi_1_2_planning_s=_f(d.get("kpi_1_2_planning_s")),
                kpi_1_2_motion_s=_f(d.get("kpi_1_2_motion_s")),
                placement_error_m=_f(d.get("placement_error_m")),
                yaw_error_rad=_f(d.get("yaw_error_rad")),
                path_length_rad=_f(d.get("path_length_rad")),
                min_sigma=_f(d.get("min_sigma")),
                collisions=int(d.get("collisions") or 0),
                retries=int(d.get("retries") or 0),
                stack_level=int(d.get("stack_level", -1)),
                target_position=d.get("target_position"),
                target_yaw=_f(d.get("target_yaw")),
                final_position=d.get("final_position"),
                final_yaw=_f(d.get("final_yaw")),
                phases={str(k): _f(v) for k, v in (d.get("phases") or {}).items()},
                start_resting=str(d.get("start_resting") or "upright"),
                regrasps=int(d.get("regrasps") or 0),
                steps=[str(x) for x in d.get("steps") or ()],
                brick=d.get("brick"),
                spare=bool(d.get("spare", False)),
                min_clearance_m=_f(d.get("min_clearance_m")),
            )
        except KeyError as exc:
            raise MegapickError(f"block record lacks the key {exc.args[0]!r}: {dict(d)!r}") from exc


@dataclass
class RunRecord:
    """KPIs of one run (the top level of ``kpis.json``).

    ``blocks_placed`` and ``success`` are derived from ``blocks``: a run succeeds when it has a
    record for every one of its ``blocks_total`` blocks, every one succeeded, and the run itself
    did not fail (``failure`` is ``None``).

    Attributes:
        scenario: scenario name.
        planner: motion planner name (``"rrtconnect"``, ``"seed-linear"``, ...).
        perception: ``"oracle"`` or ``"detector"``.
        seed: the layout / run seed.
        blocks_total: number of blocks in the scenario's layout.
        sim_time_s: simulated time of the run, s.
        wall_time_s: wall time of the run, s.
        blocks: one record per block of the layout, failed ones included.
        failure: ``None``, or why the run as a whole stopped (e.g. a crash).
        extras: free-form additional facts (planner config, versions, ...), JSON-serialisable.
        construction: for a scenario that builds a design, the structure against its design (docs/kpis.md:
            ``design``, ``bricks_placed``, ``standing``, ``standing_after_jolt``, ``holds_under_push``, ``ok``,
            per-brick pose errors), else None.
    """

    scenario: str
    planner: str
    perception: str
    seed: int
    blocks_total: int
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    blocks: list[BlockRecord] = field(default_factory=list)
    failure: str | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    construction: dict[str, Any] | None = None

    @property
    def blocks_placed(self) -> int:
        """Number of blocks verified at their targets."""
        return sum(1 for b in self.blocks if b.success)

    @property
    def success(self) -> bool:
        """Every block of the layout reached its target and the run did not fail; for a construction, also every
        brick seated and the structure standing, and standing after the jolt (``construction["ok"]``)."""
        built = self.construction is None or bool(self.construction.get("ok", False))
        return self.failure is None and self.blocks_total > 0 and self.blocks_placed == self.blocks_total and built

    def block(self, block_id: str) -> BlockRecord:
        """The record of ``block_id``; ``MegapickError`` naming the known ids if there is none."""
        for b in self.blocks:
            if b.id == block_id:
                return b
        raise MegapickError(f"run has no block {block_id!r}; blocks: {[b.id for b in self.blocks]}")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "scenario": self.scenario,
            "planner": self.planner,
            "perception": self.perception,
            "seed": int(self.seed),
            "success": self.success,
            "blocks_placed": self.blocks_placed,
            "blocks_total": int(self.blocks_total),
            "sim_time_s": float(self.sim_time_s),
            "wall_time_s": float(self.wall_time_s),
            "blocks": [b.to_dict() for b in self.blocks],
            "failure": self.failure,
        }
        if self.construction is not None:
            d["construction"] = self.construction
        if self.extras:
            d["extras"] = self.extras
        return d

    def to_json(self, path: str | Path | None = None) -> str:
        """The JSON text (NaN as null); also written to ``path`` when given (folders are created)."""
        text = dumps(self.to_dict())
        if path is not None:
            p = Path(path)
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text + "\n", encoding="utf-8")
        return text

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunRecord:
        try:
            return cls(
                scenario=str(d["scenario"]),
                planner=str(d["planner"]),
                perception=str(d["perception"]),
                seed=int(d["seed"]),
                blocks_total=int(d["blocks_total"]),
                sim_time_s=_f(d.get("sim_time_s")),
                wall_time_s=_f(d.get("wall_time_s")),
                blocks=[BlockRecord.from_dict(b) for b in d.get("blocks", [])],
                failure=d.get("failure"),
                extras=dict(d.get("extras") or {}),
                construction=d.get("construction"),
            )
        except KeyError as exc:
            raise MegapickError(f"run record lacks the key {exc.args[0]!r}") from exc

    @classmethod
    def from_json(cls, source: str | Path) -> RunRecord:
        """Read a record from a ``kpis.json`` path or from JSON text.

        Raises:
            MegapickError: unreadable JSON or a missing key.
        """
        text = str(source)
        p = None if isinstance(source, str) and text.lstrip().startswith("{") else Path(text)
        if p is not None:
            try:
                text = p.read_text(encoding="utf-8")
            except OSError as exc:
                raise MegapickError(f"cannot read KPI file {p}: {exc}") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MegapickError(f"{p or 'KPI text'}: not valid JSON ({exc})") from exc
        return cls.from_dict(data)


def _clean(x: Any) -> Any:
    """JSON-ready copy: numpy scalars/arrays to Python, NaN/inf to None, tuples to lists."""
    if isinstance(x, Mapping):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return [_clean(v) for v in x.tolist()]
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Path):
        return str(x)
    return x


def dumps(data: Any) -> str:
    """Strict JSON text of ``data`` with NaN and infinities written as ``null``."""
    return json.dumps(_clean(data), indent=2, allow_nan=False)


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    return float(x)


def _type_problem(where: str, key: str, value: Any, types: tuple[type, ...]) -> str | None:
    ok = isinstance(value, types)
    if isinstance(value, bool) and bool not in types:
        ok = False  # bool is an int in Python, not in kpis.json
    if ok:
        return None
    names = " or ".join("null" if t is type(None) else t.__name__ for t in types)
    return f"{where}: '{key}' must be {names}, got {value!r}"


def validate_kpis(d: Any) -> list[str]:
    """Check a parsed ``kpis.json`` against its documented fields (``docs/kpis.md``).

    Checks: every run-level key of ``KPI_FIELDS`` and block key of ``BLOCK_FIELDS`` is present with
    the documented type (numbers may be ``null`` = not measured); durations, errors and counts are
    non-negative; ``kpi_1_2_move_s == kpi_1_2_planning_s + kpi_1_2_motion_s`` and
    ``kpi_2_1_total_s == kpi_1_1_detection_s + kpi_1_2_move_s`` within 1e-6 s; a successful block
    has no failure reason and a failed one has one; ``blocks_placed`` equals the number of
    successful blocks; there is one block record per block (``blocks_total``) with unique ids; and
    ``success`` is true exactly when every block was placed.

    Args:
        d: the parsed JSON object.

    Returns:
        Human-readable problems, empty when the record is valid.
    """
    if not isinstance(d, Mapping):
        return [f"kpis.json must be an object, got {type(d).__name__}"]
    problems: list[str] = []
    for key in KPI_FIELDS:
        if key not in d:
            problems.append(f"run: missing key '{key}'")
            continue
        p = _type_problem("run", key, d[key], _RUN_TYPES[key])
        if p:
            problems.append(p)
    blocks = d.get("blocks")
    if not isinstance(blocks, list):
        return problems
    ids: list[str] = []
    n_success = 0
    for i, b in enumerate(blocks):
        where = f"blocks[{i}]"
        if not isinstance(b, Mapping):
            problems.append(f"{where}: must be an object, got {type(b).__name__}")
            continue
        where = f"blocks[{i}] ({b.get('id', '?')})"
        bad_type = False
        for key in BLOCK_FIELDS:
            if key not in b:
                problems.append(f"{where}: missing key '{key}'")
                bad_type = True
                continue
            p = _type_problem(where, key, b[key], _BLOCK_TYPES[key])
            if p:
                problems.append(p)
                bad_type = True
        if isinstance(b.get("id"), str):
            ids.append(b["id"])
        for key in _NONNEGATIVE:
            v = _num(b.get(key))
            if v is not None and v < 0:
                problems.append(f"{where}: '{key}' must not be negative, got {v}")
        if b.get("success") is True:
            n_success += 1
            if b.get("failure") is not None:
                problems.append(f"{where}: successful block has a failure reason {b.get('failure')!r}")
        elif b.get("success") is False and not b.get("failure"):
            problems.append(f"{where}: failed block has no failure reason")
        if bad_type:
            continue
        det, plan, mot = (_num(b[k]) for k in ("kpi_1_1_detection_s", "kpi_1_2_planning_s", "kpi_1_2_motion_s"))
        move, total = _num(b["kpi_1_2_move_s"]), _num(b["kpi_2_1_total_s"])
        if None not in (plan, mot, move) and abs(move - (plan + mot)) > SUM_TOLERANCE:
            problems.append(f"{where}: kpi_1_2_move_s {move} != kpi_1_2_planning_s + kpi_1_2_motion_s = {plan + mot}")
        if None not in (det, move, total) and abs(total - (det + move)) > SUM_TOLERANCE:
            problems.append(f"{where}: kpi_2_1_total_s {total} != kpi_1_1_detection_s + kpi_1_2_move_s = {det + move}")
        alias = _num(b.get("planning_time_s"))
        if alias is not None and plan is not None and abs(alias - plan) > SUM_TOLERANCE:
            problems.append(f"{where}: planning_time_s {alias} != kpi_1_2_planning_s {plan}")
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        problems.append(f"run: duplicate block ids {dup}")
    placed, total = d.get("blocks_placed"), d.get("blocks_total")
    if isinstance(placed, int) and not isinstance(placed, bool) and placed != n_success:
        problems.append(f"run: blocks_placed is {placed} but {n_success} block(s) have success true")
    if isinstance(total, int) and not isinstance(total, bool) and total != len(blocks):
        problems.append(f"run: blocks_total is {total} but there are {len(blocks)} block records")
    if isinstance(d.get("success"), bool) and isinstance(total, int):
        expected = n_success == total and total > 0 and not d.get("failure")
        if d["success"] != expected:
            problems.append(
                f"run: success is {d['success']} but {n_success} of {total} blocks were placed"
                + (f" and the run failed ({d.get('failure')})" if d.get("failure") else "")
            )
    return problems


def load_kpis(path: str | Path) -> dict[str, Any]:
    """Parse a ``kpis.json`` (``null`` numbers stay ``None``); ``MegapickError`` if unreadable."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise MegapickError(f"cannot read KPI file {p}: {exc}") from exc


def block_rows(run: RunRecord | Mapping[str, Any], columns: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Flatten a run into one dict per block (run-level facts repeated), as for ``results.csv``."""
    d = run.to_dict() if isinstance(run, RunRecord) else dict(run)
    rows = []
    for b in d.get("blocks", []):
        row = {
            "scenario": d.get("scenario"),
            "planner": d.get("planner"),
            "perception": d.get("perception"),
            "seed": d.get("seed"),
            "block": b.get("id"),
            **{k: v for k, v in b.items() if k not in ("id", "phases", "target_position", "final_position")},
            "run_success": d.get("success"),
            "run_sim_time_s": d.get("sim_time_s"),
            "run_wall_time_s": d.get("wall_time_s"),
        }
        if "planning_time_s" not in row:
            row["planning_time_s"] = b.get("kpi_1_2_planning_s")
        if columns is not None:
            row = {c: row.get(c) for c in columns}
        rows.append(row)
    return rows


def trajopt_summary(results: list[TrajOptResult]) -> dict[str, Any]:
    """``extras.trajopt`` of ``kpis.json``: the free moves optimised, by outcome, the optimiser's wall time,
    the motion time it saved, and why moves were not improved (figures in the reasons written as ``#``)."""
    solve = np.array([r.solve_s for r in results]) if results else np.zeros(0)
    reasons: dict[str, int] = {}
    for r in results:
        if not r.improved:
            key = re.sub(r"\d+(\.\d+)?", "#", r.reason)[:100]  # reasons that differ only in their figures count as one
            reasons[key] = reasons.get(key, 0) + 1
    return {
        "moves": len(results),
        "by_status": {s.value: sum(r.status is s for r in results) for s in TrajOptStatus},
        "solve_s_median": float(np.median(solve)) if len(solve) else None,
        "solve_s_max": float(solve.max()) if len(solve) else None,
        "saved_s": float(sum(r.warm_duration - r.duration for r in results if r.improved)),
        "kept_because": reasons,
    }


# fields of a kpis.json that hold wall time (docs/kpis.md); every ``plan_*`` phase is wall time too
WALL_TIME_RUN = ("wall_time_s",)
WALL_TIME_EXTRAS = ("warm_up_s",)
WALL_TIME_BLOCK = ("kpi_1_1_detection_s", "kpi_1_2_planning_s", "kpi_1_2_move_s", "kpi_2_1_total_s", "planning_time_s")
WALL_TIME_PHASES = ("perception_render",)


def without_wall_times(kpis: Mapping[str, Any]) -> dict[str, Any]:
    """A ``kpis.json`` object without its wall-time fields: what the simulation and the decisions produced, which
    the same scenario, seed and planner must reproduce in any process and under any load."""
    out = {k: v for k, v in kpis.items() if k not in WALL_TIME_RUN}
    out["extras"] = {k: v for k, v in kpis.get("extras", {}).items() if k not in WALL_TIME_EXTRAS}
    blocks = []
    for block in kpis["blocks"]:
        b = {k: v for k, v in block.items() if k not in WALL_TIME_BLOCK}
        b["phases"] = {
            k: v for k, v in block["phases"].items() if k not in WALL_TIME_PHASES and not k.startswith("plan_")
        }
        blocks.append(b)
    out["blocks"] = blocks
    return out
