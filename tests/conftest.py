"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
MBM_SUITE = SHARED / "benchmarks" / "mbm-ur5"


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def mbm_suite() -> Path:
    if not (MBM_SUITE / "problems.tar.bz2").is_file():
        pytest.skip(f"MotionBenchMaker suite not found at {MBM_SUITE} (../shared/benchmarks/mbm-ur5)")
    return MBM_SUITE
