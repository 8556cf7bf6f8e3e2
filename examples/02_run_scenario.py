"""Run a scenario from Python and read its KPIs, as `megapick run` does from the shell.

Run: python examples/02_run_scenario.py   (a few seconds: pybullet without a window, oracle perception).
Prints one line per block and exits non-zero if the block did not reach its target or the written
kpis.json does not say what the run returned.
"""

import math
import tempfile
from pathlib import Path

from megapick.model.scenario import SCENARIOS_DIR, load_scenario
from megapick.run.kpis import RunRecord, load_kpis, validate_kpis
from megapick.run.pipeline import run_scenario

# The scenario file says which blocks lie where; the reader rejects unknown keys and bad values.
scenario = load_scenario(SCENARIOS_DIR / "assignment1.yaml")

with tempfile.TemporaryDirectory() as folder:
    out = Path(folder)
    # Oracle perception reads the block poses from the simulator, so no detector runs; the seed fixes
    # the layout and every random draw of the planners.
    record = run_scenario(scenario, planner="rrtconnect", perception="oracle", seed=0, out_dir=out)

    # One row per block, straight from the returned record (times in s, errors in mm and degrees).
    print(f"{'block':<12} {'ok':<3} {'detect s':>8} {'move s':>7} {'total s':>8} {'err mm':>7} {'yaw deg':>7}")
    for block in record.blocks:
        print(
            f"{block.id:<12} {'yes' if block.success else 'no':<3} {block.kpi_1_1_detection_s:8.3f}"
            f" {block.kpi_1_2_move_s:7.2f} {block.kpi_2_1_total_s:8.2f}"
            f" {block.placement_error_m * 1e3:7.2f} {math.degrees(block.yaw_error_rad):7.2f}"
        )
    assert record.success, [block.failure for block in record.blocks]

    # The run also wrote kpis.json: check it against the schema and read it back as a record.
    data = load_kpis(out / "kpis.json")
    assert validate_kpis(data) == [], validate_kpis(data)
    again = RunRecord.from_json(out / "kpis.json")
    assert again.to_json() == record.to_json(), "kpis.json differs from the returned record"
    assert data["success"] and data["blocks_placed"] == data["blocks_total"] == scenario.block_count
    print(f"kpis.json: {data['blocks_placed']}/{data['blocks_total']} placed, {data['sim_time_s']:.1f} s simulated")
