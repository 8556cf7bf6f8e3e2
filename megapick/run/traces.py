"""What a run records over simulated time: joint traces, sigma_min, clearance and phase events.

:class:`TraceRecorder` collects samples while the executor runs; :class:`RunTraces` is the finished,
checked arrays that the report plots and ``traces.npz`` stores.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from megapick import ARM_JOINTS
from megapick.errors import MegapickError


@dataclass
class RunTraces:
    """Time series of a run, for the plots.

    Attributes:
        t: (k,) simulated time (s).
        q: (k, 6) joint positions (rad).
        qd: (k, 6) joint speeds (rad/s).
        sigma: (k,) sigma_min of the tool Jacobian.
        events: ``(t, block_id, phase)``: at sim time ``t`` the block's ``phase`` started
            (``"approach"``, ``"descend"``, ``"close"``, ...; ``"end"`` closes the last one).
        q_lower, q_upper: (6,) position limits (rad); ``None`` -> the project's URDF limits.
        qd_limit: (6,) velocity limits (rad/s); ``None`` -> the URDF limits.
        sigma_margin: the singularity margin the planners keep (sigma_min units).
        joint_names: names of the 6 joints.
        clearance: (k,) distance of the arm and gripper to the table, ledge and wall (m), measured after the
            run (:mod:`megapick.run.clearance`); ``None``: not measured.
        clearance_margin: the clearance the free moves are meant to keep (m), drawn in the plot.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    sigma: np.ndarray
    events: list[tuple[float, str, str]] = field(default_factory=list)
    q_lower: np.ndarray | None = None
    q_upper: np.ndarray | None = None
    qd_limit: np.ndarray | None = None
    sigma_margin: float = 0.02
    joint_names: tuple[str, ...] = ARM_JOINTS
    clearance: np.ndarray | None = None
    clearance_margin: float = 0.005

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        k = len(self.t)
        self.q = np.asarray(self.q, dtype=float).reshape(k, -1) if k else np.zeros((0, 6))
        self.qd = np.asarray(self.qd, dtype=float).reshape(k, -1) if k else np.zeros((0, 6))
        self.sigma = np.asarray(self.sigma, dtype=float).reshape(-1) if k else np.zeros(0)
        if len(self.sigma) != k or len(self.q) != k or len(self.qd) != k:
            raise MegapickError(
                f"RunTraces arrays disagree in length: t {k}, q {len(self.q)}, qd {len(self.qd)}, "
                f"sigma {len(self.sigma)}"
            )
        self.events = [(float(t), str(b), str(p)) for t, b, p in self.events]
        if self.clearance is not None:
            self.clearance = np.asarray(self.clearance, dtype=float).reshape(-1)
            if len(self.clearance) != k:
                raise MegapickError(f"RunTraces clearance has {len(self.clearance)} samples for {k} times")

    @classmethod
    def empty(cls) -> RunTraces:
        return cls(np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6)), np.zeros(0))

    def save(self, path: str | Path) -> None:
        """Write the traces to an ``.npz`` file (events as three arrays)."""
        ev = self.events
        np.savez_compressed(
            path,
            t=self.t,
            q=self.q,
            qd=self.qd,
            sigma=self.sigma,
            **({} if self.clearance is None else {"clearance": self.clearance}),
            event_t=np.array([e[0] for e in ev], dtype=float),
            event_block=np.array([e[1] for e in ev], dtype=str),
            event_phase=np.array([e[2] for e in ev], dtype=str),
        )

    @classmethod
    def load(cls, path: str | Path) -> RunTraces:
        z = np.load(path)
        ev = list(zip(z["event_t"].tolist(), z["event_block"].tolist(), z["event_phase"].tolist(), strict=True))
        clearance = z["clearance"] if "clearance" in z.files else None
        return cls(z["t"], z["q"], z["qd"], z["sigma"], ev, clearance=clearance)


@dataclass
class TraceRecorder:
    """Joint traces and phase events of a run (sim time in s, q in rad, qd in rad/s)."""

    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    qd: list[np.ndarray] = field(default_factory=list)
    sigma: list[float] = field(default_factory=list)
    events: list[tuple[float, str, str]] = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t (k,), q (k, 6), qd (k, 6), sigma (k,))."""
        if not self.t:
            return np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6)), np.zeros(0)
        return np.asarray(self.t), np.asarray(self.q), np.asarray(self.qd), np.asarray(self.sigma)

    def traces(self) -> RunTraces:
        """What was recorded, as :class:`RunTraces`."""
        t, q, qd, sigma = self.arrays()
        return RunTraces(t=t, q=q, qd=qd, sigma=sigma, events=list(self.events))
