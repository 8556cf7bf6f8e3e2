"""Importing ``perception`` shortens the OpenMP spin of torch's threads, unless the user chose."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = "import os, perception; print(os.environ.get('GOMP_SPINCOUNT'))"


def _probe(**env: str) -> str:
    e = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    e.update(env)
    out = subprocess.run([sys.executable, "-c", PROBE], env=e, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_spin_count_is_set_when_unset() -> None:
    assert _probe() == "20000"


@pytest.mark.parametrize(("env", "expected"), [({"GOMP_SPINCOUNT": "7"}, "7"), ({"OMP_WAIT_POLICY": "ACTIVE"}, "None")])
def test_a_users_setting_is_kept(env: dict[str, str], expected: str) -> None:
    assert _probe(**env) == expected
