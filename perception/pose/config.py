"""Settings of the pose estimation."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PoseConfig:
    """Settings of :class:`PoseEstimator`.

    Attributes:
        table_margin: a point counts as block when this far above the table plane (m).
        max_height: points higher than this above the table are occluders, ignored (m).
        box_pad: detection boxes are grown by this many pixels on each side ...
        box_pad_fraction: ... plus this fraction of their larger side (a detector's box may be short).
        min_pixels: fewer block pixels than this -> status ``TOO_FEW_POINTS``.
        depth_sigma: depth noise at 1 m (m, standard deviation along the optical axis; it grows with
            the square of the depth), for the covariance correction.
        height_percentile: percentile of point heights taken as the top of the block.
        dim_sigma: tolerance of the footprint extents in the hypothesis score (m).
        height_sigma: tolerance of the height in the hypothesis score (m).
        weight_detector: weight of the detector's log-probabilities against the dimension score.
        refine: run the silhouette fit.
        refine_iters: rounds of the silhouette pattern search.
        refine_pixels: about this many pixels (a regular sub-grid of the box) enter the fit.
        empty_weight: in the fit of a block that is not upright, weight of model pixels seen at table
            height (its open underside shows the inner wall at table height), against 1 for a block
            pixel the model misses.
        iou_scale: among shapes of the same size, a silhouette IoU better by this much counts as
            much as a detector log-probability better by one.
        merge_fraction: centres closer than this fraction of the smaller footprint side are one block.
        noise_gain: the tolerance ``dim_sigma`` of the footprint is combined (in quadrature) with this
            many times the depth noise at the block's distance (``depth_sigma * z**2``).
        height_noise_gain: the same for ``height_sigma``.
        keep_fraction: connected regions of the block mask at least this fraction of the largest one
            are kept (the rest is speckle or a neighbour's corner).
        smooth_sigma: for the block mask only, the heights are smoothed with a Gaussian of this many
            pixels (normalised over the pixels with depth) before thresholding: the sensor's depth noise
            is independent per pixel and at the far end of the table (sigma 11-20 mm) as large as a
            flat block's height; the measured top height uses the raw points. 0 turns it off.
        stud_nats: a fit whose studs point against the detection's ``up_dir`` (the image direction of
            a lying block's +z axis, from the crop classifier) costs this many nats (times the
            direction's confidence, its length), one at right angles half of it.
        yaw_scan: before the fit, this many yaws over the model's period are scored at the start position;
            the best is added as a start when no start is within 15 deg of it (0: off).
        stud_confident: with a stud direction at least this long (confident), the starts whose studs
            point the other way are not fitted.
        prune_nats: among shapes of the same size, those whose prior (log-probability of class and face)
            is more than this below the best one's are not fitted (they would need a silhouette IoU
            better by ``prune_nats * iou_scale`` to win).
        max_hypotheses: fit at most this many of those shapes, best ranked first (0: no limit); 1 gives
            a quick check of a detection (is there a block that fits?) at the cost of one fit.
        size_nats: when the block's pixels run into an occluder (see ``occluded_contact``), the best
            hypothesis of a larger size in the same face group is fitted too if its score (prior and
            dimensions) is within this many nats of the chosen one's; the silhouette decides (0: off).
            Measured on the tuning seeds (docs/perception.md): a 1x4 behind a patch or the arm was
            taken for a 1x3.
        occluded_contact: pixels of an occluder within 2 px of the block's pixels that make its extents
            a lower bound: no depth or higher than ``max_height`` (after a 5x5 opening that removes the
            sensor's dropout along edges), or another detection's block pixels nearer the camera than
            the block's median distance less ``front_margin``.
        front_margin: see ``occluded_contact`` (m; 0: other blocks never count as occluders).
    """

    table_margin: float = 0.008
    max_height: float = 0.15
    box_pad: int = 3
    box_pad_fraction: float = 0.0
    min_pixels: int = 12
    depth_sigma: float = 0.007
    height_percentile: float = 93.0
    dim_sigma: float = 0.010
    height_sigma: float = 0.007
    weight_detector: float = 1.0
    refine: bool = True
    refine_iters: int = 40
    refine_pixels: int = 350
    empty_weight: float = 0.15
    iou_scale: float = 0.02
    merge_fraction: float = 0.5
    noise_gain: float = 3.0
    height_noise_gain: float = 1.0
    keep_fraction: float = 0.3
    smooth_sigma: float = 0.0
    stud_nats: float = 3.0
    stud_confident: float = 0.8
    yaw_scan: int = 12
    prune_nats: float = 2.3
    max_hypotheses: int = 0
    size_nats: float = 1.5
    occluded_contact: int = 3
    front_margin: float = 0.02
