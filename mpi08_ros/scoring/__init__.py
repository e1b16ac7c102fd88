"""Scoring a tracker against MPI08's ground truth, on plain arrays (numpy, no ROS).

Orientation against the IMUs (:mod:`.inertial`; quaternions x, y, z, w):

- per-frame error ``e = angle(q_tracker * o, q_imu) = 2 atan2(|v|, |w|)`` degrees,
  with ``[v, w] = (q_tracker o)^-1 q_imu``: ``2 acos(|<a, b>|)`` evaluated
  without acos's loss of precision near 0; the same for ``q`` and ``-q``.
- offset ``o`` (bone frame -> sensor frame): identity (``align='none'``) or
  (``align='offset'``) the chordal L2 mean of ``q_tracker^-1 q_imu`` over the scored
  frames: the unit eigenvector of the largest eigenvalue of ``sum q q^T``
  (Markley), minimising ``sum ||R(q_tracker o) - R(q_imu)||_F^2``.
- statistics over the scored frames: mean, median, RMS ``sqrt(mean(e^2))``, 95th
  percentile (linear interpolation), max; frames without a tracker value are
  counted as ``missing``, never scored.
- failures: maximal runs of consecutive scored frames with ``e > failure_deg``
  (a missing frame breaks a run), as inclusive ``[first_frame, last_frame]``.

Silhouettes (:mod:`.silhouette`; masks (H, W), nonzero = person):

- ``IoU = |P & T| / |P | T|``, ``precision = |P & T| / |P|``,
  ``recall = |P & T| / |T|`` of the predicted mask ``P`` against the silhouette
  ``T``, each with 0 / 0 = 1.
- predicted masks from a body's points (spheres of radius ``r`` drawn as discs
  of ``f r / depth`` pixels, :func:`splat_points`) or its triangle mesh (pixel
  centres inside or on a projected triangle, :func:`rasterize_triangles`).
- per view: mean and minimum IoU, mean precision and recall over the frames.

:func:`evaluation_report` puts it together as JSON-ready data (None for undefined
statistics).
"""

from __future__ import annotations

from mpi08_ros.scoring.inertial import (
    ALIGN_MODES,
    IDENTITY,
    SensorScore,
    angle_deg,
    average_rotation,
    estimate_offset,
    failure_runs,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    score_sensor,
)
from mpi08_ros.scoring.report import evaluation_report
from mpi08_ros.scoring.silhouette import (
    ViewScore,
    mask_scores,
    rasterize_triangles,
    score_view,
    splat_points,
    voxel_radius,
)

__all__ = [
    'ALIGN_MODES', 'IDENTITY', 'SensorScore', 'ViewScore', 'angle_deg', 'average_rotation',
    'estimate_offset', 'evaluation_report', 'failure_runs', 'mask_scores', 'quat_conjugate',
    'quat_multiply', 'quat_normalize', 'rasterize_triangles', 'score_sensor', 'score_view',
    'splat_points', 'voxel_radius',
]
