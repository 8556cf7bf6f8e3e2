"""The ``faults`` section of a scenario: faults injected into a run, to see how the loop survives them.

::

    faults:
      - {kind: slip, probability: 0.5}          # the held block slips out of the fingers during the transfer
      - {kind: nudge, distance: [0.01, 0.02]}   # the block is pushed 1-2 cm while the arm approaches it
      - {kind: weak_grasp, gap: 0.004}          # the fingers stop 4 mm short of closing on the block
      - {kind: drop_frame}                      # the camera frame before the block's pick is lost
      - {kind: miss_detection}                  # ... or the block is missing from it
      - {kind: noisy_frame, distance: [0.003, 0.006]}  # ... or its poses are off by 3-6 mm and up to 4 deg
      - {kind: knock_over}                      # the block's nearest neighbour tips onto a side as the arm approaches

Each fault strikes a block's first attempt (the retries run clean, so what is measured is the recovery) with
its ``probability`` (default 1), drawn from the run's seed: the same scenario and seed give the same faults.
A ``knock_over`` is recorded against the neighbour that fell (it is recovered when that block reaches its
target), and strikes only when a neighbour within ``KNOCK_RADIUS`` still stands on the table.
"""

from __future__ import annotations

from dataclasses import dataclass

from megapick.model.scenario.fields import Node, check_float

FAULT_KINDS = ("slip", "nudge", "weak_grasp", "drop_frame", "miss_detection", "noisy_frame", "knock_over")
DEFAULT_NUDGE = (0.01, 0.02)  # m
DEFAULT_NOISE = (0.003, 0.006)  # m: a noisy frame's position errors
NOISE_YAW = 0.07  # rad: a noisy frame's yaw errors are drawn from [-NOISE_YAW, NOISE_YAW] (about 4 deg)
DEFAULT_GAP = 0.004  # m: a weak grasp's fingers stop this far short of the block (both together)
KNOCK_RADIUS = 0.25  # m: a knock_over fells the nearest block within this distance of the approached one


@dataclass(frozen=True)
class FaultSpec:
    """One kind of fault of a scenario.

    Attributes:
        kind: one of :data:`FAULT_KINDS`.
        probability: chance that it strikes a block's first attempt.
        distance: (min, max) push of a ``nudge``, or position error of a ``noisy_frame``'s blocks (m).
        gap: how far short of the block a ``weak_grasp``'s fingers stop (m, the two gaps together).
    """

    kind: str
    probability: float = 1.0
    distance: tuple[float, float] = DEFAULT_NUDGE
    gap: float = DEFAULT_GAP


def parse_faults(top: Node) -> tuple[FaultSpec, ...]:
    """The scenario's ``faults`` list (none when absent); a kind given twice is refused."""
    out: list[FaultSpec] = []
    for n in top.items("faults", most=len(FAULT_KINDS)):
        n.check_keys(required=("kind",), optional=("probability", "distance", "gap"))
        kind = n.choice("kind", None, FAULT_KINDS)
        if any(f.kind == kind for f in out):
            raise n.err("kind", kind, "given twice: one entry per kind of fault")
        probability = n.float("probability", 1.0, lo=0.0, hi=1.0)
        distance = DEFAULT_NOISE if kind == "noisy_frame" else DEFAULT_NUDGE
        if n.has("distance"):
            if kind not in ("nudge", "noisy_frame"):
                raise n.err("distance", n.get("distance"), "only a nudge and a noisy_frame have a distance")
            raw = n.get("distance")
            if not isinstance(raw, list) or len(raw) != 2:
                raise n.err("distance", raw, "expected [min, max] in m")
            lo, hi = (check_float(n.source, f"{n.path}.distance[{i}]", raw[i], 0.0, 0.1) for i in (0, 1))
            if lo > hi:
                raise n.err("distance", raw, "min must not exceed max")
            distance = (lo, hi)
        gap = DEFAULT_GAP
        if n.has("gap"):
            if kind != "weak_grasp":
                raise n.err("gap", n.get("gap"), "only a weak_grasp has a gap")
            gap = n.float("gap", DEFAULT_GAP, lo=0.0, hi=0.03)
        out.append(FaultSpec(kind, probability, distance, gap))
    return tuple(out)
