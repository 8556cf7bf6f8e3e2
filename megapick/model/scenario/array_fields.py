"""Numpy array fields of frozen dataclasses: read-only copies, and equality by value."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def frozen_array(v: Any) -> np.ndarray:
    """A read-only float copy of ``v`` (any shape)."""
    a = np.array(v, dtype=float)
    a.setflags(write=False)
    return a


def fields_equal(a: object, b: object) -> bool:
    """Dataclass equality that compares array fields element-wise (NotImplemented for another type)."""
    if type(a) is not type(b):
        return NotImplemented  # type: ignore[return-value]
    for f in dataclasses.fields(a):  # type: ignore[arg-type]
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x), np.asarray(y)):
                return False
        elif x != y:
            return False
    return True
