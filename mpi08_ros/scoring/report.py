"""The evaluation report: one JSON-ready dict for a take's scores."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from mpi08_ros.errors import OptionError
from mpi08_ros.scoring.inertial import ALIGN_MODES, SensorScore
from mpi08_ros.scoring.silhouette import ViewScore


def evaluation_report(take: str, frames_scored: int, align: str, failure_deg: float,
                      sensors: Sequence[SensorScore],
                      views: Sequence[ViewScore] | None) -> dict[str, Any]:
    """Assemble the scores of one take into plain JSON data.

    Args:
        take: the take's name.
        frames_scored: how many of the take's frames the evaluation covered.
        align: the alignment the sensors were scored with (``none`` or ``offset``).
        failure_deg: the failure threshold they were scored with, degrees.
        sensors: one :class:`SensorScore` per IMU, in report order.
        views: one :class:`ViewScore` per view, or None if silhouettes were not
            scored (then the report has no ``views`` key; an empty list gives
            ``"views": []``).

    Returns:
        ``{take, frames_scored, align, failure_deg, sensors: [...], views: [...]}``
        in that key order, plain Python values only (undefined statistics are
        None), so ``json.dumps(report, allow_nan=False)`` works.

    Raises:
        OptionError: unknown ``align`` or a non-finite ``failure_deg``.
    """
    if align not in ALIGN_MODES:
        raise OptionError('align', f'must be one of {", ".join(ALIGN_MODES)} (got {align!r})')
    if not math.isfinite(failure_deg):
        raise OptionError('failure_deg', f'must be a finite angle in degrees '
                                         f'(got {failure_deg!r})')
    report: dict[str, Any] = {
        'take': str(take),
        'frames_scored': int(frames_scored),
        'align': str(align),
        'failure_deg': float(failure_deg),
        'sensors': [sensor.as_dict() for sensor in sensors],
    }
    if views is not None:
        report['views'] = [view.as_dict() for view in views]
    return report
