"""Block pose from an RGB-D frame: detections + depth point cloud -> class, position, yaw, resting face.

Pure numpy + OpenCV (no torch, no ``megapick``). Per detection:

1. **Points** (:mod:`~perception.pose.block_pixels`). Pixels inside the (padded) detection box whose
   world point lies between ``table_margin`` and ``max_height`` above the table plane. Pixels inside
   several boxes belong to the detection whose box centre is nearest (normalised by box size): this
   separates touching blocks. Speckle from depth noise is removed with a 3x3 median, one-pixel gaps are
   closed, and the largest connected regions are kept (those at least ``keep_fraction`` of the largest).
2. **Measurement** (:mod:`~perception.pose.measurement`). Height of the top (a high percentile of the
   point heights) and the top-view footprint (principal axes of the ground-plane points, with the
   depth-noise covariance along the viewing rays subtracted; extents from robust percentiles).
3. **Hypothesis** (:mod:`~perception.pose.hypotheses`). Every (class, resting shape) pair is scored by
   the detector's class and face probabilities and by how well its footprint and height match the
   measurement, so the measured dimensions confirm or correct the detector's class.
4. **Silhouette fit** (:mod:`~perception.pose.silhouette_fit`). ``(x, y, yaw)`` are refined by
   maximising the overlap of the projected model of the chosen hypothesis (and of the shapes of the same
   size, which the silhouette decides between; and, when the block's pixels run into an occluder or a
   block in front, of the best larger hypothesis, since the measured extents are then those of the
   visible part) with the observed above-table mask in the image (or a segmenter's mask; union of convex
   pieces with a linear edge ramp, soft IoU on a pixel sub-grid), by a batched pattern search. The image
   silhouette is sharp to a pixel where the noisy depth is not.
   Cost: the pixels and the model are converted once per fit (:mod:`~perception.pose.silhouette`), so
   that one evaluation of a batch of poses is a fixed handful of numpy operations; a pose's hull order
   (which corners outline each piece) is found with OpenCV and reused for the neighbours of a search
   point as long as it still outlines them.
5. **Merge.** Estimates of the same block (centres closer than half the smaller footprint side) are
   merged, the higher score kept.

Resting shapes: a block resting in a pose occupies an axis-aligned box (before yaw) of footprint
``(fx, fy)`` and height ``h``; its frame origin (the centre of its bottom face) sits at ``origin_offset``
from the box's ground-centre, before yaw. ``position`` reported is the block-frame origin (as the
simulator's poses give it); ``center`` is the ground point under the box's centre (independent of how
the block is flipped). Yaw is reported modulo the model's symmetry (pi, or pi/2 for a square footprint; 2 pi
for an asymmetric model or a block lying on a side, whose origin is off the footprint's centre).

The modules: :mod:`~perception.pose.estimator` (:class:`PoseEstimator`, the steps in order),
:mod:`~perception.pose.rest_shape` (the resting shapes of the block classes),
:mod:`~perception.pose.detection` and :mod:`~perception.pose.mask_patch` (its inputs),
:mod:`~perception.pose.task` (one detection's fit as plain values, for another process),
:mod:`~perception.pose.result` (its output), :mod:`~perception.pose.config` (its settings),
:mod:`~perception.pose.pattern_search` (the optimiser), :mod:`~perception.pose.angles`,
:mod:`~perception.pose.symmetry` and :mod:`~perception.pose.order_statistics`.
"""

from perception.pose.angles import wrap_angle, yaw_error
from perception.pose.config import PoseConfig
from perception.pose.detection import Detection, DetectionLike
from perception.pose.estimator import PoseEstimator
from perception.pose.mask_patch import MaskPatch
from perception.pose.rest_shape import (
    FACE_GROUPS,
    RESTING_NAMES,
    RestShape,
    default_rest_rotation,
    default_rest_shapes,
    face_group,
    rest_shape_from_rotation,
)
from perception.pose.result import PoseResult, PoseStatus
from perception.pose.symmetry import footprint_period
from perception.pose.task import CONFIRM_QUICK_MARGIN, PoseTask

__all__ = [
    "CONFIRM_QUICK_MARGIN",
    "FACE_GROUPS",
    "RESTING_NAMES",
    "Detection",
    "DetectionLike",
    "MaskPatch",
    "PoseConfig",
    "PoseEstimator",
    "PoseResult",
    "PoseStatus",
    "PoseTask",
    "RestShape",
    "default_rest_rotation",
    "default_rest_shapes",
    "face_group",
    "footprint_period",
    "rest_shape_from_rotation",
    "wrap_angle",
    "yaw_error",
]
