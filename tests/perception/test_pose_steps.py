"""The steps of one detection's pose fit on their own: the block pixels of a window, the hypotheses
chosen for the silhouette fit and the choice among their fits, the shape's yaw from its long axis, and
the angle convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.pose import PoseConfig, RestShape, wrap_angle
from perception.pose.block_pixels import find_block_pixels, runs_into_occluder
from perception.pose.hypotheses import Hypothesis, alike_hypotheses, choose_fit, larger_rival, same_size
from perception.pose.silhouette_fit import ShapeFit
from tests.perception.test_pose import TABLE_Z, camera

SHORT = RestShape("upright", (0.031, 0.063), 0.057)
CHAMFER = RestShape("upright", (0.031, 0.0635), 0.057)  # the same size to the depth (0.5 mm longer)
LONG = RestShape("upright", (0.031, 0.127), 0.057)
LYING = RestShape("side_x_pos", (0.057, 0.063), 0.031, (0.0155, 0.0, 0.0))


def test_wrap_angle_is_in_minus_pi_to_pi() -> None:
    """[-pi, pi): pi and its odd multiples go to -pi; other angles keep their value modulo 2 pi."""
    assert wrap_angle(math.pi) == -math.pi
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(3 * math.pi) == -math.pi
    assert wrap_angle(0.0) == 0.0
    rng = np.random.default_rng(4)
    for a in rng.uniform(-20.0, 20.0, 500):
        w = wrap_angle(float(a))
        assert -math.pi <= w < math.pi
        assert abs(math.remainder(w - a, 2 * math.pi)) < 1e-12


def test_yaw_for_long_axis_and_back() -> None:
    """A shape longer along its own y turns a quarter less to lay its long side along a direction."""
    assert SHORT.yaw_for_long_axis(0.7) == pytest.approx(0.7 - math.pi / 2)
    assert LYING.yaw_for_long_axis(0.7) == pytest.approx(0.7 - math.pi / 2)
    wide = RestShape("upright", (0.063, 0.031), 0.057)
    assert wide.yaw_for_long_axis(0.7) == 0.7
    for shape in (SHORT, wide):
        assert shape.long_axis_of_yaw(shape.yaw_for_long_axis(0.7)) == pytest.approx(0.7, abs=1e-15)


def _hyp(shape: RestShape, prior: float, dims: float, cls: str = "c") -> Hypothesis:
    return Hypothesis(score=prior + dims, prior=prior, cls=cls, shape=shape)


def test_alike_hypotheses_and_the_larger_rival() -> None:
    """The fit tries the best hypothesis' size only, unless far less likely a priori, and at most
    ``max_hypotheses`` of them; the rival is the best larger size of the same face group within
    ``size_nats``."""
    assert same_size(CHAMFER, SHORT) and not same_size(LONG, SHORT) and not same_size(LYING, SHORT)
    ranked = [
        _hyp(SHORT, -0.5, -0.1, "1x2"),
        _hyp(LONG, -1.0, -0.4, "1x4"),
        _hyp(CHAMFER, -1.0, -0.1, "1x2-chamfer"),
        _hyp(CHAMFER, -4.0, 0.0, "1x2-far"),
        _hyp(LYING, -0.2, -2.0, "1x2-lying"),
    ]
    cfg = PoseConfig(prune_nats=2.3)
    assert [h.cls for h in alike_hypotheses(ranked, cfg)] == ["1x2", "1x2-chamfer"]
    assert [h.cls for h in alike_hypotheses(ranked, PoseConfig(prune_nats=5.0))] == ["1x2", "1x2-chamfer", "1x2-far"]
    assert [h.cls for h in alike_hypotheses(ranked, PoseConfig(max_hypotheses=1))] == ["1x2"]
    assert larger_rival(ranked, 1.5).cls == "1x4"
    assert larger_rival(ranked, 0.5) is None  # 1.4 nats below: too far (the case that must fail)


def _fit(shape: RestShape, x: float, yaw: float, iou: float) -> ShapeFit:
    return ShapeFit(shape=shape, xy=np.array([x, 0.5]), yaw=yaw, iou=iou, charged_iou=iou)


def test_choose_fit_starts_warm_from_the_best_and_reuses_a_cold_fit() -> None:
    """The first hypothesis is fitted from the measured start (or taken from ``fits``), the others
    from the best fit so far; the best score (prior and IoU) wins; a larger rival wins only by its
    total with the dimensions' part."""
    results = {
        "1x2": _fit(SHORT, 0.40, 0.2, 0.90),
        "1x2-chamfer": _fit(CHAMFER, 0.41, 0.25, 0.93),
        "1x4": _fit(LONG, 0.45, 0.3, 0.99),
    }
    calls = []

    def fit_shape(shape: RestShape, xy0: np.ndarray, long_yaw: float, warm: bool) -> ShapeFit:
        name = {id(SHORT): "1x2", id(CHAMFER): "1x2-chamfer", id(LONG): "1x4"}[id(shape)]
        calls.append((name, float(xy0[0]), long_yaw, warm))
        return results[name]

    alike = [_hyp(SHORT, -0.5, -0.1, "1x2"), _hyp(CHAMFER, -0.5, -0.1, "1x2-chamfer")]
    start = (np.array([0.39, 0.5]), 1.0)
    fits: dict = {}
    best = choose_fit(alike, None, fit_shape, start, 0.02, fits)
    assert calls == [("1x2", 0.39, 1.0, False), ("1x2-chamfer", 0.40, SHORT.long_axis_of_yaw(0.2), True)]
    assert best.cls == "1x2-chamfer" and best.iou == 0.93
    assert best.score == pytest.approx(0.93 / 0.02 - 0.5) and best.dim_score == pytest.approx(-0.1)
    assert fits == {("1x2", "upright"): results["1x2"]}
    calls.clear()
    choose_fit(alike, None, fit_shape, start, 0.02, fits)
    assert [c[0] for c in calls] == ["1x2-chamfer"]  # the cold fit came from ``fits``
    # the rival's better silhouette (0.06 IoU = 3 nats) against its dimensions (-4 nats): it loses ...
    calls.clear()
    lost = choose_fit(alike, _hyp(LONG, -0.5, -4.0, "1x4"), fit_shape, start, 0.02)
    assert lost.cls == "1x2-chamfer" and calls[-1] == ("1x4", 0.39, 1.0, False)
    # ... and with dimensions that fit nearly as well it wins
    won = choose_fit(alike, _hyp(LONG, -0.5, -0.5, "1x4"), fit_shape, start, 0.02)
    assert won.cls == "1x4" and won.total > lost.total


def _window(hide: bool) -> tuple[np.ndarray, np.ndarray]:
    """World points (40, 50, 3) of a window: the table, a 30 mm block on pixels [10:25, 12:30], and
    (``hide``) a patch without depth beside it; and the window's owned pixels (all)."""
    v, u = np.mgrid[0:40, 0:50].astype(float)
    pts = np.stack([0.4 + 0.001 * u, 0.5 + 0.001 * v, np.full(u.shape, TABLE_Z)], axis=-1)
    pts[10:25, 12:30, 2] += 0.03
    if hide:
        pts[8:27, 30:36] = np.nan
    return pts, np.ones((40, 50), bool)


def test_block_pixels_of_a_window() -> None:
    """The raised pixels are the block's; a window of bare table has none (None); a segmenter's mask is
    taken whatever the heights say."""
    pts, owned = _window(hide=False)
    cfg = PoseConfig()
    px = find_block_pixels(pts, TABLE_Z, owned, None, cfg)
    expected = np.zeros((40, 50), bool)
    expected[10:25, 12:30] = True
    expected[[10, 10, 24, 24], [12, 29, 12, 29]] = False  # the 3x3 median takes the corners off
    assert np.array_equal(px.mask, expected) and px.count == 266 and px.points.shape == (266, 3)
    assert not px.dont_care[px.mask].any()
    assert np.allclose(px.block_heights, 0.03)
    flat = pts.copy()
    flat[..., 2] = TABLE_Z
    assert find_block_pixels(flat, TABLE_Z, owned, None, cfg) is None
    given = np.zeros((40, 50), bool)
    given[0:6, 0:6] = True
    seg = find_block_pixels(flat, TABLE_Z, np.zeros((40, 50), bool), given, cfg)
    assert seg.count == 36 and seg.owned[given].all()


def test_block_pixels_running_into_an_occluder() -> None:
    """A patch without depth touching the block's pixels is an occluder; the same block in the open is
    not touched by one (the case that must fail)."""
    cam = camera()
    cfg = PoseConfig()
    pts, owned = _window(hide=True)
    assert runs_into_occluder(find_block_pixels(pts, TABLE_Z, owned, None, cfg), cam, cfg)
    pts, owned = _window(hide=False)
    assert not runs_into_occluder(find_block_pixels(pts, TABLE_Z, owned, None, cfg), cam, cfg)
