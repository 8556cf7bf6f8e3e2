"""The worker process that shares a frame's pose fits (perception/worker.py): same results as in the
calling process, the work really shared, nothing lost when the worker fails or dies."""

from __future__ import annotations

import functools
import logging
import operator
import time

import numpy as np
import pytest

from perception.errors import PerceptionError
from perception.pose import PoseEstimator, PoseStatus, default_rest_shapes
from perception.worker import SplitRunner
from tests.perception.test_pose import DIMS, NAMES, TABLE_Z, box_pose, camera, detection_for, render_depth


@pytest.fixture
def runner():
    made = []

    def make(fn, **kw):
        r = SplitRunner(fn, **kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def test_jobs_are_shared_and_results_kept_in_order(runner) -> None:
    r = runner(time.sleep)
    assert r.wait_ready(60.0)
    assert r.map([0.03] * 8) == [None] * 8
    assert 1 <= r.last_stats["worker_jobs"] <= 7  # both processes worked
    halve = runner(functools.partial(operator.truediv, 1.0))
    assert halve.wait_ready(60.0)
    jobs = [float(k) for k in range(1, 40)]
    assert halve.map(jobs) == [1.0 / k for k in jobs]
    assert halve.map(jobs[:5]) == [1.0 / k for k in jobs[:5]]  # a second batch on the same worker


def test_a_failing_job_raises_in_the_caller(runner) -> None:
    r = runner(functools.partial(operator.truediv, 1.0))
    assert r.wait_ready(60.0)
    with pytest.raises(ZeroDivisionError):
        r.map([1.0, 2.0, 0.0, 4.0, 5.0, 8.0])
    assert r.map([1.0, 4.0, 8.0]) == [1.0, 0.25, 0.125]  # the worker is still used afterwards
    assert r.ready


def test_a_dead_worker_loses_nothing(runner, caplog: pytest.LogCaptureFixture) -> None:
    r = runner(abs)
    assert r.wait_ready(60.0)
    r._proc.kill()
    r._proc.wait()
    with caplog.at_level(logging.WARNING, logger="perception.worker"):
        assert r.map([-3, 4, -5, 6]) == [3, 4, 5, 6]
    assert not r.ready
    assert any("calling process does all the work" in m for m in caplog.messages)
    assert r.map([-1, -2]) == [1, 2]


def test_disabled_and_unpicklable(runner) -> None:
    r = runner(abs, enabled=False)
    assert r.map([-1, 2]) == [1, 2] and r._proc is None and not r.ready
    with pytest.raises(PerceptionError, match="cannot be sent"):
        runner(lambda j: j).map([1, 2])


def _scene(n: int, seed: int):
    rng = np.random.default_rng(seed)
    cam = camera()
    blocks, dets = [], []
    for k in range(n):
        cls = NAMES[k % len(NAMES)]
        o, R = box_pose(cls, 0.25 + 0.15 * k, 0.35 + 0.1 * (k % 3), 0.4 * k, "upright")
        blocks.append((cls, o, R))
        dets.append(detection_for(cam, cls, o, R, "upright"))
    return cam, render_depth(cam, blocks, 0.005, rng), dets


def test_pose_fits_in_the_worker_are_the_same(runner) -> None:
    est = PoseEstimator(default_rest_shapes(DIMS))
    cam, depth, dets = _scene(5, 11)
    tasks = est.tasks(dets, None, cam, TABLE_Z, NAMES, depth=depth)
    here = [est.fit(t) for t in tasks]
    r = runner(est.fit)
    assert r.wait_ready(60.0)
    there = r.map(tasks)
    assert r.last_stats["worker_jobs"] >= 1 and r.last_stats["worker_cpu_s"] > 0
    assert all(a.ok for a in here)
    for a, b in zip(here, there, strict=True):
        assert (a.cls, a.resting, a.yaw, a.iou) == (b.cls, b.resting, b.yaw, b.iou)
        assert np.array_equal(a.position, b.position)
    assert len(est.merge(there)) == 5


def test_weak_detections_are_confirmed_by_their_fit() -> None:
    est = PoseEstimator(default_rest_shapes(DIMS))
    cam, depth, dets = _scene(2, 12)
    (good,) = est.tasks(dets[:1], None, cam, TABLE_Z, NAMES, depth=depth, confirm_iou=0.8)
    r = est.fit(good)
    assert r.ok and r.iou >= 0.8
    (strict,) = est.tasks(dets[:1], None, cam, TABLE_Z, NAMES, depth=depth, confirm_iou=0.999)
    r = est.fit(strict)
    assert r.status is PoseStatus.NOT_CONFIRMED and not r.ok and "0.999" in r.reason
    # a box on the empty table next to the blocks: nothing there to confirm
    b = dets[1].box
    empty = type(dets[1])(
        (b[0] + 300, b[1], b[2] + 300, b[3]), dets[1].cls, 0.25, dets[1].class_probs, dets[1].face_probs
    )
    (none,) = est.tasks([empty], None, cam, TABLE_Z, NAMES, depth=depth, confirm_iou=0.8)
    assert not est.fit(none).ok
    with pytest.raises(PerceptionError, match="confirm_iou"):
        est.tasks(dets[:1], None, cam, TABLE_Z, NAMES, depth=depth, confirm_iou=1.5)


def test_a_confirmed_weak_detection_gets_the_full_fit_without_refitting(monkeypatch) -> None:
    """The full fit after the quick check gives what the plain fit gives, and the hypothesis the quick
    check fitted is not fitted again."""
    est = PoseEstimator(default_rest_shapes(DIMS))
    cam, depth, dets = _scene(1, 13)
    (plain,) = est.tasks(dets, None, cam, TABLE_Z, NAMES, depth=depth)
    (weak,) = est.tasks(dets, None, cam, TABLE_Z, NAMES, depth=depth, confirm_iou=0.8)
    calls = []
    refine = PoseEstimator._refine

    def counted(self, *a, **k):
        calls.append(k.get("warm", False))
        return refine(self, *a, **k)

    monkeypatch.setattr(PoseEstimator, "_refine", counted)
    a = est.fit(plain)
    n_plain = len(calls)
    calls.clear()
    b = est.fit(weak)
    assert a.ok and b.ok and (a.cls, a.resting, a.yaw, a.iou) == (b.cls, b.resting, b.yaw, b.iou)
    assert np.array_equal(a.position, b.position)
    assert len(calls) == n_plain  # quick (one cold fit) + the full one's others, not quick + full


@pytest.mark.slow
def test_block_perception_on_two_cores_gives_the_same_blocks() -> None:
    from megapick.data.dataset import DatasetConfig, Generator
    from megapick.model import workcell
    from megapick.model.catalog import CATALOG
    from perception.blocks import BlockPerception

    dims = {n: tuple(c.size) for n, c in CATALOG.items()}
    one = BlockPerception(dims, workspace=workcell.table_area(), two_cores=False)
    two = BlockPerception(dims, workspace=workcell.table_area())
    try:
        assert two.fits.wait_ready(60.0)
        shared = 0
        with Generator(27182, DatasetConfig(min_blocks=5, max_blocks=9)) as gen:
            for i in range(3):
                s = gen.frame(i)
                a = one.perceive(s.rgb, s.depth, s.camera, s.table_z)
                b = two.perceive(s.rgb, s.depth, s.camera, s.table_z)
                shared += two.last_timing["pose_worker_fits"]
                assert len(a) == len(b) >= 3
                for x, y in zip(a, b, strict=True):
                    assert (x.cls, x.resting, x.yaw) == (y.cls, y.resting, y.yaw)
                    assert np.array_equal(x.position, y.position)
        assert shared >= 3
    finally:
        two.close()
