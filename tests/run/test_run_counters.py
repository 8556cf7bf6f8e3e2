"""The run's counters become the ``extras`` of kpis.json: counts that happened, nothing invented."""

from __future__ import annotations

from megapick.run.kpis import RunRecord
from megapick.run.pipeline import RunCounters


def test_a_quiet_run_writes_only_the_always_present_counts() -> None:
    assert RunCounters(warm_up_s=0.4).as_extras() == {"false_detections": 0, "video": None, "warm_up_s": 0.4}


def test_counts_that_happened_are_written_and_survive_the_json_round_trip(tmp_path) -> None:
    c = RunCounters(false_detections=1, arm_detections=2, back_offs=1, video="run.mp4")
    c.retry_reasons.setdefault("b1", []).append("fingers still moving after 1.50 s")
    extras = c.as_extras()
    assert extras["arm_detections"] == 2 and extras["back_offs"] == 1
    assert extras["retry_reasons"] == {"b1": ["fingers still moving after 1.50 s"]}
    c.retry_reasons["b1"].append("later")  # the written extras are a copy, not a view
    assert extras["retry_reasons"]["b1"] == ["fingers still moving after 1.50 s"]
    run = RunRecord("s", "rrtconnect", "oracle", 0, blocks_total=0, extras=extras)
    run.to_json(tmp_path / "kpis.json")
    assert RunRecord.from_json(tmp_path / "kpis.json").extras == extras
