"""The (class, resting shape) hypotheses of a detection: ranked, selected for the silhouette fit, and
decided by it.

The rank of a hypothesis is the detector's log-probabilities of its class and face group (its prior)
less the mismatch of its dimensions with the measured ones. The fit then tries the shapes of the chosen
one's size (which the depth cannot tell apart) and, for a block that may go on behind an occluder, the
best larger one; the silhouette overlap decides.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from perception.errors import PerceptionError
from perception.pose.config import PoseConfig
from perception.pose.detection import DetectionLike
from perception.pose.rest_shape import FACE_GROUPS, RestShape
from perception.pose.silhouette_fit import ShapeFit

#: Sizes (m) closer than this are the same to the depth.
SIZE_TOLERANCE = 3e-3


@dataclass(frozen=True)
class Hypothesis:
    """One (class, resting shape) a detection may be.

    Attributes:
        score: rank score (nats): ``prior`` less half the squared, tolerance-scaled dimension mismatch.
        prior: the detector's part (nats): weighted log-probabilities of the class and the face group.
        cls: class name.
        shape: the resting shape.
    """

    score: float
    prior: float
    cls: str
    shape: RestShape

    @property
    def dim_score(self) -> float:
        """The dimensions' part of the score (nats, at most 0)."""
        return self.score - self.prior


@dataclass(frozen=True)
class ScoredFit:
    """A hypothesis fitted to the silhouette, with the score that decides between fits.

    Attributes:
        score: the hypothesis' prior plus its silhouette IoU less the stud-direction charge, in nats
            (IoU over ``iou_scale``) (nats).
        cls: class name.
        shape: the fitted resting shape.
        xy: (2,) fitted ground point under the shape's box centre, world (m).
        yaw: fitted yaw (rad), not wrapped.
        iou: silhouette IoU of the fit (0..1).
        dim_score: the dimensions' part of the hypothesis' rank score (nats), for comparing sizes.
    """

    score: float
    cls: str
    shape: RestShape
    xy: np.ndarray
    yaw: float
    iou: float
    dim_score: float

    @property
    def total(self) -> float:
        """Score with the dimensions' part (nats): what decides between shapes of different sizes."""
        return self.score + self.dim_score


class HypothesisTable:
    """The resting shapes of every class, ready to be ranked against a measurement.

    Args:
        class_shapes: class name -> its resting shapes.
    """

    def __init__(self, class_shapes: Mapping[str, Sequence[RestShape]]) -> None:
        self.classes = sorted(class_shapes)
        # per class: (shape, long and short footprint side, index of its face group in FACE_GROUPS)
        self._info = {
            k: [(s, max(s.footprint), min(s.footprint), FACE_GROUPS.index(s.group)) for s in v]
            for k, v in class_shapes.items()
        }

    def rank(
        self,
        det: DetectionLike,
        names: Sequence[str],
        top: float,
        extents: np.ndarray,
        noise: float,
        config: PoseConfig,
    ) -> list[Hypothesis]:
        """All hypotheses of a detection, best first.

        Args:
            det: the detection (``class_probs`` aligned with ``names``, ``face_probs`` with
                :data:`FACE_GROUPS`).
            names: the order of the detection's ``class_probs``.
            top: measured top height above the table (m).
            extents: (2,) measured footprint extents, (long, short) (m).
            noise: the depth noise at the block's distance (m): it widens the tolerances.
            config: the estimator's settings (``height_sigma``, ``dim_sigma`` and their noise gains,
                ``weight_detector``).

        Raises:
            PerceptionError: none of ``names`` is a known class.
        """
        cfg = config
        # the measured sizes are noisier where the depth is (far end of the table): widen the tolerances
        hs = math.hypot(cfg.height_sigma, cfg.height_noise_gain * noise)
        ds = math.hypot(cfg.dim_sigma, cfg.noise_gain * noise)
        probs = np.asarray(det.class_probs, dtype=float).reshape(-1).tolist()
        faces = np.asarray(det.face_probs, dtype=float).reshape(-1).tolist()
        e0, e1 = float(extents[0]), float(extents[1])
        out = []
        for ci, cname in enumerate(names):
            if cname not in self._info:
                continue
            pc = probs[ci] if ci < len(probs) else 0.0
            for shape, fl, fs, gi in self._info[cname]:
                dim_cost = ((top - shape.height) / hs) ** 2 + ((e0 - fl) / ds) ** 2 + ((e1 - fs) / ds) ** 2
                pf = faces[gi] if len(faces) == 3 else 1.0 / 3
                prior = cfg.weight_detector * (math.log(pc + 1e-4) + math.log(pf + 1e-3))
                out.append(Hypothesis(score=prior - 0.5 * dim_cost, prior=prior, cls=cname, shape=shape))
        if not out:
            raise PerceptionError(f"no detector class is among the known classes {self.classes}")
        out.sort(key=lambda h: -h.score)
        return out


def _close(a: float, b: float) -> bool:
    """As ``np.isclose(a, b, atol=SIZE_TOLERANCE)``."""
    return abs(a - b) <= SIZE_TOLERANCE + 1e-5 * abs(b)


def same_size(q: RestShape, shape: RestShape) -> bool:
    """Whether ``q`` looks like ``shape`` to the depth: same face group, height and footprint (either way
    round)."""
    return (
        q.group == shape.group
        and abs(q.height - shape.height) <= SIZE_TOLERANCE
        and all(_close(a, b) for a, b in zip(sorted(q.footprint), sorted(shape.footprint), strict=True))
    )


def alike_hypotheses(ranked: Sequence[Hypothesis], config: PoseConfig) -> list[Hypothesis]:
    """The hypotheses of the best one's size to fit, in rank order.

    Shapes of the same size and face group look alike to the depth (X1-Y2-Z2, its chamfer and
    twin-fillet variants; a chamfer on its +x or -x side): the silhouette decides among them, with the
    detector's probabilities as a prior. One whose prior is more than ``prune_nats`` below the best
    prior among them could only win by a much better silhouette: it is left out; at most
    ``max_hypotheses`` are kept (0: all).

    Args:
        ranked: all hypotheses, best first (:meth:`HypothesisTable.rank`).
        config: the estimator's settings.
    """
    chosen = ranked[0].shape
    alike = [h for h in ranked if same_size(h.shape, chosen)]
    top_prior = max(h.prior for h in alike)
    alike = [h for h in alike if h.prior >= top_prior - config.prune_nats]
    if config.max_hypotheses > 0:
        alike = alike[: config.max_hypotheses]
    return alike


def larger_rival(ranked: Sequence[Hypothesis], size_nats: float) -> Hypothesis | None:
    """The best hypothesis of a larger size than the best one's, in its face group, whose score comes
    within ``size_nats`` of it; None when there is none.

    A block whose outline runs into an occluder may go on behind it: its measured extents are those of
    the visible part, and this larger hypothesis is fitted too.
    """
    chosen = ranked[0]
    fp = sorted(chosen.shape.footprint)
    return next(
        (
            h
            for h in ranked
            if h.shape.group == chosen.shape.group
            and not same_size(h.shape, chosen.shape)
            and sorted(h.shape.footprint)[0] >= fp[0] - SIZE_TOLERANCE
            and sorted(h.shape.footprint)[1] >= fp[1] - SIZE_TOLERANCE
            and h.score >= chosen.score - size_nats
        ),
        None,
    )


#: Fits one shape from a start (xy (2,) in m, long-axis yaw in rad); ``warm``: the start is already a
#: fit of a shape of the same footprint.
ShapeFitter = Callable[[RestShape, np.ndarray, float, bool], ShapeFit]


def _scored(h: Hypothesis, fit: ShapeFit, iou_scale: float) -> ScoredFit:
    return ScoredFit(
        score=fit.charged_iou / iou_scale + h.prior,
        cls=h.cls,
        shape=fit.shape,
        xy=fit.xy,
        yaw=fit.yaw,
        iou=fit.iou,
        dim_score=h.dim_score,
    )


def choose_fit(
    alike: Sequence[Hypothesis],
    rival: Hypothesis | None,
    fit_shape: ShapeFitter,
    start: tuple[np.ndarray, float],
    iou_scale: float,
    fits: dict[tuple[str, str], ShapeFit] | None = None,
) -> ScoredFit:
    """Fit the hypotheses and keep the best.

    The first of ``alike`` is fitted from the measured ``start``; the others start from the best fit
    so far (same footprint, so the same place and long axis); the best ``score`` wins. ``rival``, a
    larger size, is fitted from the measured start and wins when its ``total`` (with the dimensions'
    part, which differs between the sizes) is higher.

    Args:
        alike: hypotheses of the same size, at least one (:func:`alike_hypotheses`).
        rival: a larger hypothesis (:func:`larger_rival`), or None.
        fit_shape: fits one shape.
        start: the measured footprint centre (2,) (m) and long-axis yaw (rad).
        iou_scale: a silhouette IoU better by this much counts as much as one nat of prior.
        fits: fits from the measured start by (class, shape name), shared by fits of the same detection
            with the same settings but ``max_hypotheses``: a fit found there is not done again, a new
            one is added.
    """
    best: ScoredFit | None = None
    for h in alike:
        if best is None:
            key = (h.cls, h.shape.name)
            if fits is not None and key in fits:
                fit = fits[key]
            else:
                fit = fit_shape(h.shape, start[0], start[1], False)
                if fits is not None:
                    fits[key] = fit
        else:
            fit = fit_shape(h.shape, best.xy, best.shape.long_axis_of_yaw(best.yaw), True)
        scored = _scored(h, fit, iou_scale)
        if best is None or scored.score > best.score:
            best = scored
    if rival is not None:
        scored = _scored(rival, fit_shape(rival.shape, start[0], start[1], False), iou_scale)
        if scored.total > best.total:
            best = scored
    return best
