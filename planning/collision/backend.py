"""The interface every collision checker backend implements, and the names of the backends.

A backend answers the checker's queries on a :class:`~planning.collision.model.CollisionModel` by
geometry and pair index; the checker validates configurations, keeps the model up to date and turns
indices into owner names. Backends:

- ``"coal"`` (:mod:`planning.collision.backend_coal`, the default and the faster one measured, see
  ``docs/planning-benchmarks.md``): pinocchio + coal on the model's own ``GeometryModel``.
- ``"fcl"`` (:mod:`planning.collision.backend_fcl`): python-fcl objects built from the same shapes,
  posed from pinocchio's forward kinematics.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from planning.collision.certificates import PairCertificate
from planning.collision.model import CollisionModel

__all__ = ["BACKENDS", "CollisionBackend"]

BACKENDS = ("coal", "fcl")


class CollisionBackend(Protocol):
    """Collision queries on one collision model (configurations already validated).

    Attributes:
        certificates: ``(k, certificate)`` for the checked pairs (k indexes ``model.pairs``) that the backend
            answers from a :class:`~planning.collision.certificates.PairCertificate`; empty when it has none.
    """

    certificates: list[tuple[int, PairCertificate]]

    def build(self, model: CollisionModel) -> None:
        """Prepare the queries for ``model``; called again whenever the model is rebuilt."""
        ...

    def collides(self, q: np.ndarray) -> bool:
        """True when any checked pair collides at ``q`` (n,) (rad), or is closer than the padding (m)."""
        ...

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[int, int]]:
        """Every colliding pair at ``q`` (n,) as (i, j) geometry indices."""
        ...

    def min_distance(self, q: np.ndarray, selected: list[int]) -> float:
        """Smallest distance (m) at ``q`` (n,) over the pairs ``selected`` (indices into ``model.pairs``,
        at least one)."""
        ...

    def pair_distances(self, q: np.ndarray, selected: np.ndarray) -> np.ndarray:
        """Distance (m) of each pair ``selected`` (k,) (indices into ``model.pairs``) at ``q`` (n,); 0 or
        negative for a pair in contact."""
        ...

    def pair_distance_bounds(self, q: np.ndarray, selected: np.ndarray) -> np.ndarray:
        """Lower bounds, cheaper to compute, of :meth:`pair_distances` (the same when the backend has none)."""
        ...
