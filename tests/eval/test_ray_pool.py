"""The sweep on Ray: a local Ray head on this machine runs the same jobs as the local pool, with the same rows."""

from __future__ import annotations

import dataclasses
import os

import pytest
import ray

from megapick.errors import MegapickError
from megapick.eval.sweep import WALL_COLUMNS, JobStatus, Sweep, SweepConfig, read_results
from tests.eval.test_sweep import _config


@pytest.fixture(scope="module")
def ray_head():
    """A local Ray head with 2 CPUs; the repository on the workers' path (the fake job runners live in tests/)."""
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
        object_store_memory=128 * 1024 * 1024,
        runtime_env={"env_vars": {"PYTHONPATH": os.getcwd()}},
        _system_config={"worker_niceness": 0},
    )
    yield
    ray.shutdown()


def _rows(csv):
    rows = [{k: v for k, v in r.items() if k not in WALL_COLUMNS} for r in read_results(csv)]
    return sorted(rows, key=lambda r: (r["job"], r["block"]))


def _on_ray(config: SweepConfig) -> SweepConfig:
    return dataclasses.replace(config, backend="ray")


def _both(tmp_path, job, **kw):
    """The same sweep on the local pool (2 workers) and on Ray."""
    for sub in ("local", "ray"):
        (tmp_path / sub).mkdir()
    local = Sweep(_config(tmp_path / "local", job, workers=2, **kw)).run()
    on_ray = Sweep(_on_ray(_config(tmp_path / "ray", job, workers=2, **kw))).run()
    return local, on_ray


def test_ray_gives_the_local_pools_rows(tmp_path, ray_head):
    local, on_ray = _both(tmp_path, "tests.eval.test_sweep:fake_job")
    assert on_ray.total == local.total == 8 and on_ray.done == 8 and on_ray.crashed == 0
    a, b = _rows(local.csv), _rows(on_ray.csv)
    assert len(a) == 24 and a == b
    assert ray.is_initialized()  # a Ray instance started by the caller is left running


def test_ray_records_a_dying_worker_like_the_local_pool(tmp_path, ray_head):
    local, on_ray = _both(
        tmp_path, "tests.eval.test_sweep:worker_killing_job", planners=("fast", "die"), seeds=range(2)
    )
    assert local.crashed == on_ray.crashed == 2
    rows = _rows(on_ray.csv)
    died = [r for r in rows if r["planner"] == "die"]
    assert died and all(r["failure"] == "crashed: the worker process died" for r in died)
    fast = [r for r in rows if r["planner"] == "fast"]
    assert fast and all(r["job_status"] == JobStatus.OK.value for r in fast)
    assert [r for r in _rows(local.csv) if r["planner"] == "fast"] == fast


def test_ray_records_a_raising_job_like_the_local_pool(tmp_path, ray_head):
    local, on_ray = _both(tmp_path, "tests.eval.test_sweep:crashy_job", planners=("fast", "broken"), seeds=range(2))
    assert local.crashed == on_ray.crashed == 2
    assert _rows(local.csv) == _rows(on_ray.csv)
    assert any("planner exploded" in (r["failure"] or "") for r in _rows(on_ray.csv))


def test_a_ray_sweep_resumes(tmp_path, ray_head):
    config = _on_ray(_config(tmp_path, "tests.eval.test_sweep:fake_job", workers=2))
    first = Sweep(config).run()
    again = Sweep(config).run()
    assert first.done == 8 and again.skipped == 8 and again.done == 0
    assert len(read_results(again.csv)) == 24


def test_backend_misuse_is_refused(tmp_path):
    base = _config(tmp_path, "tests.eval.test_sweep:fake_job")
    with pytest.raises(MegapickError, match="unknown backend"):
        dataclasses.replace(base, backend="dask")
    with pytest.raises(MegapickError, match="Ray backend only"):
        dataclasses.replace(base, address="head:6379")
    with pytest.raises(MegapickError, match="workers >= 1"):
        dataclasses.replace(base, backend="ray", workers=0)
