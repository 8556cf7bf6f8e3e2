"""The perception library's exception root (the library never imports ``megapick``)."""

from __future__ import annotations


class PerceptionError(Exception):
    """Misuse of the perception library or an unusable input (missing/corrupt weights, bad image)."""
