"""Where a knocked-over block comes to rest: another stable pose about where it stood, clear of the rest."""

from __future__ import annotations

import numpy as np
import pytest

from megapick.model.catalog import CATALOG, block_pose
from megapick.model.detected_block import resting_from_rotation
from megapick.model.workcell import TABLE_TOP_Z, table_area
from megapick.run.knock_over import GAP, QUARTER_TURN, footprint, knocked_over_pose


def _draws(*values):
    it = iter(values)
    return lambda lo, hi: lo + next(it) * (hi - lo)


@pytest.mark.parametrize("cls_name", sorted(CATALOG))
def test_a_standing_block_tips_onto_a_stable_side_where_it_stood(cls_name):
    cls = CATALOG[cls_name]
    p0, R0 = block_pose(cls, 0.6, 0.5, 0.4)
    fell = knocked_over_pose(cls_name, p0, R0, [], table_area(), TABLE_TOP_Z, _draws(0.3, 0.7))
    stable = {p.name for p in cls.resting_poses} & set(QUARTER_TURN["upright"])  # never upside down: a half turn
    if not stable:  # a low plate: its sides do not hold it, it rocks back
        assert fell is None and cls.size[2] < 0.04  # studs included: 38 mm against 57 mm
        return
    assert fell is not None
    p, R, name = fell
    assert name in stable
    assert resting_from_rotation(cls_name, R)[0] == name
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    lo, hi = footprint(cls_name, p, R)
    np.testing.assert_allclose((lo + hi) / 2, [0.6, 0.5], atol=1e-6)  # the footprint keeps its centre
    # its lowest corner is just above the table: it settles, it does not drop or start inside
    X, Y, Z = cls.size
    corners = np.array([[sx * X / 2, sy * Y / 2, sz * Z] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])
    assert (corners @ R.T + p)[:, 2].min() == pytest.approx(TABLE_TOP_Z + 0.001, abs=2e-4)


def test_it_keeps_clear_of_the_other_blocks_and_the_table_edge():
    cls_name = "X2-Y2-Z2"  # 62 x 62 x 37.5 mm: lying, its footprint grows to 62 x 37.5 or 37.5 x 62
    p0, R0 = block_pose(CATALOG[cls_name], 0.6, 0.5, 0.0)
    lo0, hi0 = footprint(cls_name, p0, R0)
    # a block 3 mm beyond its side along x: every lying pose of this footprint reaches it along one axis only
    wall = (np.array([hi0[0] + 0.003, 0.3]), np.array([hi0[0] + 0.05, 0.7]))
    for k in range(8):
        fell = knocked_over_pose(cls_name, p0, R0, [wall], table_area(), TABLE_TOP_Z, _draws(k / 8, k / 8))
        if fell is not None:
            lo, hi = footprint(cls_name, *fell[:2])
            assert hi[0] + GAP <= wall[0][0] + 1e-9
    # boxed in on every side: nowhere to fall
    cage = [(lo0 - 0.1, np.array([hi0[0] + 0.1, lo0[1] - 0.003]))]
    cage += [(np.array([lo0[0] - 0.1, hi0[1] + 0.003]), hi0 + 0.1)]
    cage += [(np.array([lo0[0] - 0.1, lo0[1]]), np.array([lo0[0] - 0.003, hi0[1]]))]
    cage += [(np.array([hi0[0] + 0.003, lo0[1]]), np.array([hi0[0] + 0.1, hi0[1]]))]
    assert knocked_over_pose(cls_name, p0, R0, cage, table_area(), TABLE_TOP_Z, _draws(0.1, 0.0)) is None
    # at the table's edge, a pose that would hang over it is not taken
    (x0, x1), _ = table_area()
    pe, Re = block_pose(CATALOG[cls_name], x1 - 0.035, 0.5, 0.0)
    for k in range(8):
        fell = knocked_over_pose(cls_name, pe, Re, [], table_area(), TABLE_TOP_Z, _draws(k / 8, k / 8))
        assert fell is None or footprint(cls_name, *fell[:2])[1][0] <= x1


def test_a_block_already_lying_tips_onto_a_face_next_to_the_one_it_lies_on():
    cls = CATALOG["X1-Y2-Z2"]
    p0, R0 = block_pose(cls, 0.6, 0.5, 0.0, "side_x_pos")
    seen = set()
    for k in range(8):
        fell = knocked_over_pose("X1-Y2-Z2", p0, R0, [], table_area(), TABLE_TOP_Z, _draws(k / 8, 0.0))
        assert fell is not None
        seen.add(fell[2])
    assert seen == {"upright", "upside_down", "side_y_pos", "side_y_neg"}  # never side_x_neg: a half turn
