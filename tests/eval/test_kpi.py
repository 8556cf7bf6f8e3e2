"""KPI records: derived sums, JSON round trip with NaN as null, and validation that must fail."""

from __future__ import annotations

import copy
import json
import math

import pytest

from megapick.errors import MegapickError
from megapick.run.kpis import BLOCK_FIELDS, KPI_FIELDS, BlockRecord, RunRecord, block_rows, dumps, validate_kpis


def _run() -> RunRecord:
    ok = BlockRecord(
        id="b0",
        cls="X1-Y2-Z2",
        detected_class="X1-Y2-Z2",
        success=True,
        kpi_1_1_detection_s=0.12,
        kpi_1_2_planning_s=0.8,
        kpi_1_2_motion_s=3.4,
        placement_error_m=0.0021,
        yaw_error_rad=0.01,
        path_length_rad=5.2,
        min_sigma=0.08,
        stack_level=0,
        target_position=(0.79, 0.774, 0.87),
        phases={"approach": 1.1, "transfer": 2.3},
    )
    bad = BlockRecord(
        id="b1",
        cls="X1-Y4-Z1",
        detected_class=None,
        kpi_1_1_detection_s=0.1,
        kpi_1_2_planning_s=5.0,
        failure="no IK solution at the target",
        retries=2,
    )
    return RunRecord(
        "assignment2", "rrtconnect", "oracle", 3, blocks_total=2, sim_time_s=9.5, wall_time_s=14.0, blocks=[ok, bad]
    )


def test_derived_sums_and_counts():
    run = _run()
    b = run.blocks[0]
    assert b.kpi_1_2_move_s == pytest.approx(0.8 + 3.4, abs=1e-12)
    assert b.kpi_2_1_total_s == pytest.approx(0.12 + 0.8 + 3.4, abs=1e-12)
    assert b.planning_time_s == b.kpi_1_2_planning_s
    assert run.blocks_placed == 1
    assert not run.success
    run.blocks[1].success, run.blocks[1].failure = True, None
    assert run.success and run.blocks_placed == 2
    run.failure = "crashed"
    assert not run.success


def test_json_round_trip_writes_nan_as_null(tmp_path):
    run = _run()
    path = tmp_path / "sub" / "kpis.json"
    text = run.to_json(path)
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(path.read_text())
    assert set(KPI_FIELDS) <= set(data)
    for b in data["blocks"]:
        assert set(BLOCK_FIELDS) <= set(b)
    assert data["blocks"][1]["placement_error_m"] is None  # NaN -> null
    assert data["blocks"][1]["failure"] == "no IK solution at the target"
    assert validate_kpis(data) == []
    back = RunRecord.from_json(path)
    assert dumps(back.to_dict()) == text
    assert math.isnan(back.blocks[1].placement_error_m)
    assert back.blocks[0].target_position == pytest.approx((0.79, 0.774, 0.87), abs=1e-12)
    assert RunRecord.from_json(text).blocks_placed == 1  # from JSON text too


def test_validate_rejects_missing_field():
    data = json.loads(_run().to_json())
    d = copy.deepcopy(data)
    del d["blocks"][0]["kpi_1_1_detection_s"]
    problems = validate_kpis(d)
    assert any("missing key 'kpi_1_1_detection_s'" in p for p in problems)
    d = copy.deepcopy(data)
    del d["wall_time_s"]
    assert any("missing key 'wall_time_s'" in p for p in validate_kpis(d))


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("kpi_1_2_move_s", 99.0, "kpi_1_2_move_s"),
        ("kpi_2_1_total_s", 4.3200001 + 1e-4, "kpi_2_1_total_s"),
        ("kpi_1_2_motion_s", 3.4 + 2e-6, "kpi_1_2_move_s"),
    ],
)
def test_validate_rejects_inconsistent_sums(key, value, fragment):
    d = json.loads(_run().to_json())
    d["blocks"][0][key] = value
    problems = validate_kpis(d)
    assert any(fragment in p and "!=" in p for p in problems), problems


def test_validate_accepts_sums_within_tolerance():
    d = json.loads(_run().to_json())
    d["blocks"][0]["kpi_2_1_total_s"] += 5e-7
    assert validate_kpis(d) == []


def test_validate_rejects_wrong_counts_and_types():
    data = json.loads(_run().to_json())
    d = copy.deepcopy(data)
    d["blocks_placed"] = 2
    assert any("blocks_placed" in p for p in validate_kpis(d))
    d = copy.deepcopy(data)
    d["success"] = True
    assert any("success is True" in p for p in validate_kpis(d))
    d = copy.deepcopy(data)
    d["blocks"][0]["collisions"] = True  # a bool is not a count
    assert any("'collisions' must be int" in p for p in validate_kpis(d))
    d = copy.deepcopy(data)
    d["blocks"][0]["retries"] = -1
    assert any("negative" in p for p in validate_kpis(d))
    d = copy.deepcopy(data)
    d["blocks"][1]["failure"] = None  # failed without a reason
    assert any("no failure reason" in p for p in validate_kpis(d))
    d = copy.deepcopy(data)
    d["blocks"].pop()
    assert any("blocks_total is 2 but there are 1" in p for p in validate_kpis(d))
    assert validate_kpis([1, 2]) != []


def test_block_record_misuse_raises():
    with pytest.raises(MegapickError, match="failure reason"):
        BlockRecord(id="b", cls="X1-Y1-Z2", success=True, failure="slipped")
    with pytest.raises(MegapickError, match="non-empty"):
        BlockRecord(id="", cls="X1-Y1-Z2")
    with pytest.raises(MegapickError, match="no block 'zz'"):
        _run().block("zz")


def test_block_rows_flatten_for_csv():
    rows = block_rows(_run())
    assert [r["block"] for r in rows] == ["b0", "b1"]
    assert rows[0]["scenario"] == "assignment2" and rows[0]["seed"] == 3
    assert rows[0]["planning_time_s"] == pytest.approx(0.8, abs=1e-12)
    assert rows[1]["failure"] == "no IK solution at the target"
