"""Run report: report.md tables and the PNG plots, from synthetic records and traces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from megapick.errors import MegapickError
from megapick.eval.report import RunTraces, block_spans, motion_segments, timeline_segments, write_report
from megapick.run.kpis import BlockRecord, RunRecord

PHASES = ("approach", "descend", "close", "lift", "transfer", "descend_place", "open", "retreat")


def synthetic(n_blocks: int = 3, rate: float = 240.0, seed: int = 0) -> tuple[RunRecord, RunTraces]:
    """A plausible run: smooth joint moves per block, sigma dipping once below the margin, one failed block."""
    rng = np.random.default_rng(seed)
    t_all, q_all, qd_all, s_all, events = [], [], [], [], []
    blocks = []
    t0 = 0.0
    q = np.array([-0.32, -0.78, -2.56, -1.63, -1.57, 3.49])
    for b in range(n_blocks):
        durations = rng.uniform(0.3, 1.5, len(PHASES))
        motion = float(durations.sum())
        for ph, d in zip(PHASES, durations, strict=True):
            events.append((t0, f"b{b}", ph))
            t0 += d
        t = np.arange(t0 - motion, t0, 1 / rate)
        goal = q + rng.uniform(-1.0, 1.0, 6)
        s = (t - t[0]) / motion
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / motion
        t_all.append(t)
        q_all.append(q + np.outer(blend, goal - q))
        qd_all.append(np.outer(dblend, goal - q))
        s_all.append(0.06 + 0.035 * np.cos(2 * np.pi * s) - (0.015 if b == 1 else 0.0) * np.sin(np.pi * s) ** 8)
        q = goal
        ok = b != n_blocks - 1
        blocks.append(
            BlockRecord(
                id=f"b{b}",
                cls=["X1-Y2-Z2", "X2-Y2-Z2-FILLET", "X1-Y4-Z1"][b % 3],
                detected_class=["X1-Y2-Z2", "X2-Y2-Z2-FILLET", "X1-Y4-Z1"][b % 3],
                success=ok,
                failure=None if ok else "block slipped during the transfer",
                kpi_1_1_detection_s=0.2 + 0.05 * b,
                kpi_1_2_planning_s=0.6 + 0.1 * b,
                kpi_1_2_motion_s=motion,
                placement_error_m=0.0012 * (b + 1) if ok else math.nan,
                yaw_error_rad=0.005 * b if ok else math.nan,
                path_length_rad=float(np.abs(goal).sum()),
                min_sigma=float(s_all[-1].min()),
                retries=0 if ok else 2,
                stack_level=0 if ok else -1,
            )
        )
    events.append((t0, f"b{n_blocks - 1}", "end"))
    traces = RunTraces(np.concatenate(t_all), np.vstack(q_all), np.vstack(qd_all), np.concatenate(s_all), events)
    run = RunRecord(
        "assignment2",
        "rrtconnect",
        "oracle",
        4,
        blocks_total=n_blocks,
        sim_time_s=t0,
        wall_time_s=t0 * 0.8,
        blocks=blocks,
    )
    return run, traces


def test_report_writes_tables_and_plots(tmp_path):
    run, traces = synthetic()
    rep = write_report(run, traces, tmp_path / "out")
    text = rep.markdown.read_text()
    assert set(rep.plots) == {"joints", "sigma", "timeline"}
    for p in rep.plots.values():
        assert p.is_file() and p.stat().st_size > 10_000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({p.name})" in text
    assert "**FAILED**: 2 of 3 blocks placed" in text
    assert "24-25" in text and "27-28" in text  # the seed's figures for comparison
    assert "block slipped during the transfer" in text
    cycle = sum(b.kpi_2_1_total_s for b in run.blocks)
    assert f"| cycle time, every block (sum of KPI 2-1) | {cycle:.1f} s |" in text
    # one row per block in the per-block table, with the KPI 1-2 value of the record
    for b in run.blocks:
        row = next(line for line in text.splitlines() if line.startswith(f"| {b.id} |"))
        assert f"{b.kpi_1_2_move_s:.2f}" in row and f"{b.kpi_2_1_total_s:.2f}" in row


def test_report_without_traces_still_has_the_timeline(tmp_path):
    run, _ = synthetic(2)
    rep = write_report(run, None, tmp_path)
    assert set(rep.plots) == {"timeline"}
    assert "no joint traces" in rep.markdown.read_text()


def test_timeline_segments_add_up_to_the_kpis():
    run, traces = synthetic(3)
    rows = timeline_segments(run, traces.events, float(traces.t[-1]))
    clock = 0.0
    for b, segs in rows:
        assert segs[0][2] == pytest.approx(clock, abs=1e-9)  # blocks follow each other on the KPI clock
        total = sum(d for _, _, _, d in segs)
        assert total == pytest.approx(b.kpi_2_1_total_s, abs=1e-9)
        motion = sum(d for kind, _, _, d in segs if kind == "motion")
        assert motion == pytest.approx(b.kpi_1_2_motion_s, abs=1e-9)
        assert [lab for kind, lab, _, _ in segs if kind == "motion"] == list(PHASES)
        clock += total


def test_timeline_follows_the_execution_order():
    run, traces = synthetic(3)
    run.blocks.reverse()  # records in another order than executed
    rows = timeline_segments(run, traces.events, float(traces.t[-1]))
    assert [b.id for b, _ in rows] == ["b0", "b1", "b2"]
    starts = [segs[0][2] for _, segs in rows]
    assert starts == sorted(starts)


def test_motion_segments_and_block_spans():
    ev = [(0.0, "a", "approach"), (1.0, "a", "lift"), (1.5, "a", "planning"), (1.5, "b", "approach"), (3.0, "b", "end")]
    seg = motion_segments(ev)
    assert seg == {"a": [("approach", 1.0), ("lift", 0.5)], "b": [("approach", 1.5)]}
    assert block_spans(ev) == [("a", 0.0, 1.5), ("b", 1.5, 3.0)]


def test_traces_round_trip_and_misuse(tmp_path):
    _, traces = synthetic(2)
    traces.save(tmp_path / "t.npz")
    back = RunTraces.load(tmp_path / "t.npz")
    assert np.array_equal(back.q, traces.q) and back.events == traces.events
    with pytest.raises(MegapickError, match="disagree in length"):
        RunTraces(np.zeros(5), np.zeros((5, 6)), np.zeros((5, 6)), np.zeros(4))


def test_planning_is_split_by_plan_phases_and_render_time_is_not_motion():
    b = BlockRecord(
        id="x",
        cls="X1-Y1-Z2",
        success=True,
        kpi_1_1_detection_s=0.01,
        kpi_1_2_planning_s=2.0,
        kpi_1_2_motion_s=3.0,
        phases={"perception_render": 2.3, "plan_grasp": 0.5, "plan_transfer": 1.5, "approach": 1.0, "lift": 1.0},
    )
    run = RunRecord("s", "p", "oracle", 0, blocks_total=1, blocks=[b])
    ((_, segs),) = timeline_segments(run)
    plan = [(lab, d) for kind, lab, _, d in segs if kind == "planning"]
    motion = [(lab, d) for kind, lab, _, d in segs if kind == "motion"]
    assert [lab for lab, _ in plan] == ["grasp", "transfer"]
    assert sum(d for _, d in plan) == pytest.approx(2.0, abs=1e-12)
    assert [lab for lab, _ in motion] == ["approach", "lift"]  # the render time is not motion
    assert sum(d for _, d in motion) == pytest.approx(3.0, abs=1e-12)


def test_report_plots_the_clearance_when_it_was_measured(tmp_path):
    import dataclasses

    run, traces = synthetic()
    clearance = 0.1 + 0.05 * np.sin(traces.t)
    traces = dataclasses.replace(traces, clearance=clearance)
    run.blocks[0].min_clearance_m = 0.0423
    rep = write_report(run, traces, tmp_path / "out")
    assert set(rep.plots) == {"joints", "sigma", "timeline", "clearance"}
    assert rep.plots["clearance"].stat().st_size > 10_000
    text = rep.markdown.read_text()
    assert "| smallest clearance of a free move | 42.3 mm |" in text
    # saved and loaded with the traces
    traces.save(tmp_path / "t.npz")
    back = RunTraces.load(tmp_path / "t.npz")
    assert back.clearance is not None and np.allclose(back.clearance, clearance)
    with pytest.raises(MegapickError, match="clearance has 3 samples"):
        dataclasses.replace(traces, clearance=np.zeros(3))
