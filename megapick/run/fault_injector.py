"""Faults injected into a run (a scenario's ``faults``), and what the loop did about each.

A fault strikes a block's first attempt with its kind's probability, drawn from the run's seed (its own stream,
so the faults do not shift any other random draw). The pipeline asks :meth:`FaultInjector.strikes` at the point
where the kind acts (the frame before the pick, the approach, the close, the transfer) and records what
followed with :meth:`FaultInjector.record`; at the end of the run every fault says whether its block still
reached its target (``recovered``). The loop itself is never told that a fault happened: it meets it the way
it would meet the real event (a lost frame, a block elsewhere, a block that came loose).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from megapick.model.scenario.fault_section import FaultSpec

_STREAM = 0xFA17  # the faults' own random stream beside the run's seed


@dataclass
class FaultRecord:
    """One injected fault.

    Attributes:
        kind: the fault's kind.
        block: the block it struck.
        t: simulated time when it struck (s).
        detail: what was done to the run ("pushed 14 mm at 210 deg", "the fingers opened by 20 mm", ...).
        response: what the loop did next (the attempt's outcome).
        recovered: the block reached its target in the end.
    """

    kind: str
    block: str
    t: float
    detail: str = ""
    response: str = ""
    recovered: bool = False


class FaultInjector:
    """Draws and records the faults of one run.

    Args:
        faults: the scenario's faults.
        seed: the run's seed.
    """

    def __init__(self, faults: tuple[FaultSpec, ...], seed: int) -> None:
        self.faults = {f.kind: f for f in faults}
        self.rng = np.random.default_rng([int(seed), _STREAM])
        self._drawn: dict[str, dict[str, bool]] = {}
        self.records: list[FaultRecord] = []

    def strikes(self, block: str, kind: str, first_attempt: bool) -> FaultSpec | None:
        """The fault of ``kind`` when it strikes ``block`` now: on its first attempt, once, with its probability
        (all kinds are drawn together the first time the block is asked about, in a fixed order)."""
        if not self.faults or not first_attempt:
            return None
        if block not in self._drawn:
            self._drawn[block] = {k: bool(self.rng.random() < f.probability) for k, f in self.faults.items()}
        if not self._drawn[block].get(kind, False):
            return None
        self._drawn[block][kind] = False  # once
        return self.faults[kind]

    def uniform(self, lo: float, hi: float) -> float:
        """A draw from the faults' stream (sizes and directions of a fault)."""
        return float(self.rng.uniform(lo, hi))

    def record(self, kind: str, block: str, t: float, detail: str) -> FaultRecord:
        rec = FaultRecord(kind, block, float(t), detail)
        self.records.append(rec)
        return rec

    def respond(self, block: str, response: str) -> None:
        """What the loop did after the faults of ``block`` that have no response yet."""
        for r in self.records:
            if r.block == block and not r.response:
                r.response = response

    def finish(self, placed: set[str]) -> list[dict]:
        """The records as plain values, each marked recovered when its block was placed."""
        for r in self.records:
            r.recovered = r.block in placed
            if not r.response:
                r.response = "the attempt went on"
        return [asdict(r) for r in self.records]
