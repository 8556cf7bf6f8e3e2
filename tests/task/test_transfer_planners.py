"""The application's named transfer planners map onto the planning library and refuse a bad entry."""

from __future__ import annotations

import pytest

from megapick.errors import MegapickError
from megapick.task.transfer_planners import PLANNERS, TransferKind, TransferPlanner, get_planner
from planning.registry import PLANNERS as LIBRARY


def test_every_sampling_planner_is_a_library_planner_and_takes_its_optimality_from_there() -> None:
    assert {"seed-linear", "rrtconnect", "aorrtc", "rrtstar"} <= set(PLANNERS)
    for p in PLANNERS.values():
        if p.kind is TransferKind.SAMPLING:
            assert p.optimizing == LIBRARY[p.library_name].optimal, p.name
        else:
            assert p.library_name is None and not p.optimizing
    assert PLANNERS["aorrtc"].optimizing and not PLANNERS["rrtconnect"].optimizing
    assert PLANNERS["seed-linear"].kind == "seed-linear"  # the kind reads as the string users see


def test_unknown_planner_names_the_known_ones() -> None:
    with pytest.raises(MegapickError, match="known planners: seed-linear, rrtconnect"):
        get_planner("teleport")


@pytest.mark.parametrize(
    ("kind", "library_name", "message"),
    [
        (TransferKind.SAMPLING, "warp-drive", "not in planning.registry.PLANNERS"),
        (TransferKind.SAMPLING, None, "goes with the sampling kind only"),
        (TransferKind.SEED_LINEAR, "rrtconnect", "goes with the sampling kind only"),
    ],
)
def test_a_bad_entry_is_refused(kind: TransferKind, library_name: str | None, message: str) -> None:
    with pytest.raises(MegapickError, match=message):
        TransferPlanner(
            name="bad", kind=kind, library_name=library_name, time_limit=1.0, simplify=True, description="x"
        )


def test_only_ompl_paths_are_optimised() -> None:
    assert PLANNERS["trajopt"].optimize and PLANNERS["trajopt"].library_name == "rrtconnect"
    assert not PLANNERS["rrtconnect"].optimize
    with pytest.raises(MegapickError, match="only OMPL paths are optimised"):
        TransferPlanner(
            name="bad",
            kind=TransferKind.SEED_LINEAR,
            library_name=None,
            time_limit=1.0,
            simplify=False,
            description="x",
            optimize=True,
        )
