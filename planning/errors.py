"""The planning library's exception root (the library never imports ``megapick``)."""

from __future__ import annotations


class PlanningError(Exception):
    """Misuse of the planning library: bad shapes, NaN, unknown names, missing files."""
