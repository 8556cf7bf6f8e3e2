"""``megapick bench perception``: the JSON fields users depend on, the one-core switch, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from megapick.cli import main

FIELDS = (
    "frames",
    "map50",
    "class_accuracy_upright",
    "class_accuracy_any",
    "position_error_median_m",
    "position_error_p95_m",
    "yaw_error_median_deg",
    "face_accuracy",
    "latency_median_ms",
    "latency_p95_ms",
)


@pytest.mark.slow
def test_bench_perception_writes_the_fields(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.json"
    args = ["bench", "perception", "--frames", "2", "--seed", "31350", "--out", str(tmp_path / "img")]
    assert main([*args, "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert all(k in r for k in FIELDS) and r["frames"] == 2
    assert 0.0 <= r["map50"] <= 1.0 and r["latency_median_ms"] > 0 and r["two_cores"] is True
    assert 0.0 <= r["worker_fit_fraction"] <= 1.0
    assert (tmp_path / "img" / "confusion.png").stat().st_size > 0
    # the breakdown by visible fraction counts every scored block once, upright ones also in their column
    vis = r["class_accuracy_by_visibility"]
    assert set(vis) == {"0.4-0.6", "0.6-0.75", "0.75-1"}
    assert all(v["upright_n"] <= v["any_n"] for v in vis.values())
    assert sum(v["any_n"] for v in vis.values()) > 0
    assert all(v["any_accuracy"] is None or 0.0 <= v["any_accuracy"] <= 1.0 for v in vis.values())
    any_ok = sum((v["any_accuracy"] or 0.0) * v["any_n"] for v in vis.values())
    assert any_ok / sum(v["any_n"] for v in vis.values()) == pytest.approx(r["class_accuracy_any"], abs=1e-3)
    one = tmp_path / "one.json"
    assert main([*args, "--one-core", "--json", str(one)]) == 0
    r1 = json.loads(one.read_text())
    assert r1["two_cores"] is False and r1["worker_fit_fraction"] == 0.0
    # the same frames give the same accuracy figures with or without the worker process
    assert all(r1[k] == r[k] for k in FIELDS if not k.startswith("latency"))
    capsys.readouterr()
    assert main(["bench", "perception", "--frames", "0"]) != 0
    err = capsys.readouterr()
    assert "--frames must be at least 1, got 0" in err.out + err.err


def test_a_bar_without_auto_refresh_starts_no_thread() -> None:
    """The timed loop's bar is drawn between frames only: no refresh thread runs beside the timed step."""
    import threading

    from megapick.console import progress

    before = threading.active_count()
    with progress(auto_refresh=False) as bar:
        task = bar.add_task("x", total=2)
        bar.advance(task)
        bar.refresh()
        assert threading.active_count() == before
    with progress() as bar:
        assert threading.active_count() == before + 1  # the default draws from its own thread


@pytest.mark.slow
def test_compare_env_times_two_processes_in_turn(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--compare-env``: the step timed in this environment and with the override, the same frames in turn;
    a malformed override is refused with the expected form."""
    out = tmp_path / "cmp.json"
    args = ["bench", "perception", "--frames", "2", "--seed", "31350", "--compare-env", "GOMP_SPINCOUNT=300000"]
    assert main([*args, "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["frames"] == 2 and r["overrides"] == {"GOMP_SPINCOUNT": "300000"}
    for name in ("this environment", "with GOMP_SPINCOUNT=300000"):
        v = r[name]
        assert 0 < v["latency_median_ms"] <= v["latency_p95_ms"]
        assert all(v[f"{p}_median_ms"] > 0 for p in ("detect", "segment", "classify", "pose"))
    capsys.readouterr()
    assert main(["bench", "perception", "--frames", "2", "--compare-env", "GOMP_SPINCOUNT"]) != 0
    err = capsys.readouterr()
    assert "--compare-env wants NAME=VALUE" in err.out + err.err and "'GOMP_SPINCOUNT'" in err.out + err.err


def test_yaw_error_is_modulo_the_class_symmetry() -> None:
    """The benchmark's yaw error: a half turn is no error for a plain 1x2 but a full one for a chamfer, a
    quarter turn none for a plain 2x2 but one for a 2x2 fillet; a mirrored lying block (the other x side)
    is the same pose for a plain block and a half turn off for a chamfer."""
    import math

    import numpy as np

    from megapick.eval.bench.perception import pose_yaw_error

    deg = math.degrees
    assert deg(pose_yaw_error("X1-Y2-Z2", "upright", 0.3, "upright", 0.3 + math.pi)) == pytest.approx(0.0, abs=1e-6)
    assert deg(pose_yaw_error("X1-Y2-Z2-CHAMFER", "upright", 0.3, "upright", 0.3 + math.pi)) == pytest.approx(180.0)
    assert deg(pose_yaw_error("X2-Y2-Z2", "upright", 0.0, "upright", math.pi / 2 + 0.01)) == pytest.approx(
        0.573, abs=1e-3
    )
    assert deg(pose_yaw_error("X2-Y2-Z2-FILLET", "upright", 0.0, "upright", math.pi / 2)) == pytest.approx(90.0)
    assert deg(pose_yaw_error("X1-Y3-Z2", "upright", -3.0, "upright", -3.0 + 0.02)) == pytest.approx(1.146, abs=1e-3)
    yaws = np.radians(np.arange(0.0, 360.0, 0.5))
    mirrored = {
        c: min(pose_yaw_error(c, "side_x_pos", 0.0, "side_x_neg", b) for b in yaws)
        for c in ("X1-Y2-Z2", "X1-Y2-Z2-CHAMFER")
    }
    assert deg(mirrored["X1-Y2-Z2"]) == pytest.approx(0.0, abs=0.3)
    assert deg(mirrored["X1-Y2-Z2-CHAMFER"]) == pytest.approx(180.0, abs=0.3)
