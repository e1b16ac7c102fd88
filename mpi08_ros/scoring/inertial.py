"""Orientation error of a tracker against MPI08's IMU orientations.

Quaternions are in ROS order ``x, y, z, w`` (scalar last) everywhere, Hamilton
product, unit norm after :func:`quat_normalize`; ``q`` and ``-q`` are the same
rotation and every measure here is invariant to that sign. A sensor's
orientation ``q_imu`` and the tracker's bone orientation ``q_tracker`` are both
rotations from the local frame to the same world frame; a sensor is strapped to
its bone at a constant, unknown rotation ``o`` (bone frame -> sensor frame), so
a perfect tracker satisfies ``q_tracker * o == q_imu``.

Numpy only (no ROS, no dataset layer).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mpi08_ros.errors import OptionError

#: The ``align`` modes of :func:`score_sensor`.
ALIGN_MODES = ('none', 'offset')
#: Identity rotation, x, y, z, w.
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _as_quats(q: ArrayLike, name: str) -> np.ndarray:
    """float64 (..., 4) array, checked: last axis of 4, finite."""
    array = np.asarray(q, dtype=np.float64)
    if array.ndim == 0 or array.shape[-1] != 4:
        raise ValueError(f'{name}: expected quaternions of shape (..., 4), got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name}: quaternions must be finite')
    return array


def quat_normalize(q: ArrayLike) -> np.ndarray:
    """Unit quaternions.

    Args:
        q: (..., 4) float, x, y, z, w; finite, none of zero norm.

    Returns:
        (..., 4) float64, x, y, z, w, each of norm 1 (sign kept).

    Raises:
        ValueError: wrong shape, non-finite values or a zero quaternion (it is no
            rotation, so there is nothing sensible to score it as).
    """
    array = _as_quats(q, 'q')
    norm = np.linalg.norm(array, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError('q: a zero quaternion is no rotation')
    return array / norm


def quat_conjugate(q: ArrayLike) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion).

    Args:
        q: (..., 4) float, x, y, z, w.

    Returns:
        (..., 4) float64, ``[-x, -y, -z, w]``.
    """
    array = _as_quats(q, 'q')
    return array * np.array([-1.0, -1.0, -1.0, 1.0])


def quat_multiply(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Hamilton product ``a * b`` (rotate by ``b`` first, then by ``a``).

    Args:
        a: (..., 4) float, x, y, z, w; broadcast against ``b``.
        b: (..., 4) float, x, y, z, w; broadcast against ``a``.

    Returns:
        (..., 4) float64, x, y, z, w (not renormalised).
    """
    a = _as_quats(a, 'a')
    b = _as_quats(b, 'b')
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    vector = aw * bv + bw * av + np.cross(av, bv)
    scalar = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([vector, scalar], axis=-1)


def angle_deg(q_a: ArrayLike, q_b: ArrayLike) -> np.ndarray:
    """Angle of the rotation between two orientations, degrees.

    ``2 acos(|<a, b>|)`` mathematically, computed as ``2 atan2(|v|, |w|)`` of
    ``r = a^-1 b = [v, w]``: acos loses all precision near 0 deg (its slope is
    infinite at 1), atan2 keeps the relative precision of the small vector part,
    so angles of 1e-6 deg and less are resolved. ``|w|`` makes it sign-invariant.

    Args:
        q_a: (N, 4) float, x, y, z, w (or anything broadcasting with ``q_b`` to a
            common (..., 4) shape, e.g. (N, 4) and (4,)); normalised here first.
        q_b: the other orientations, as for ``q_a``.

    Returns:
        (N,) float64 (the broadcast shape without its last axis), in [0, 180].
    """
    r = quat_multiply(quat_conjugate(quat_normalize(q_a)), quat_normalize(q_b))
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(r[..., :3], axis=-1), np.abs(r[..., 3])))


def _canonical_sign(q: np.ndarray) -> np.ndarray:
    """The representative with w > 0, so the result is deterministic.

    For w == 0 (a half turn), it is the one whose first nonzero component is positive.
    """
    if q[3] != 0:
        return q if q[3] > 0 else -q
    first = q[np.flatnonzero(q)[0]]
    return q if first > 0 else -q


def average_rotation(quats: ArrayLike) -> np.ndarray:
    """The rotation nearest, in summed squared chordal distance, to the given ones.

    Markley et al. (2007): the mean minimising ``sum ||R - R_i||_F^2`` is the unit
    eigenvector of the largest eigenvalue of ``A = sum q_i q_i^T`` (4 x 4). ``A``
    does not change when any ``q_i`` changes sign, so neither does the mean (unlike
    averaging components). If the largest eigenvalue is repeated (e.g. two
    rotations a half turn apart) the mean is not unique and one of them is returned.

    Args:
        quats: (N, 4) float, x, y, z, w, N >= 1; normalised here first.

    Returns:
        (4,) float64 unit quaternion, x, y, z, w, with w >= 0.

    Raises:
        ValueError: no quaternion (there is no mean of nothing), or bad values.
    """
    q = quat_normalize(quats).reshape(-1, 4)
    if len(q) == 0:
        raise ValueError('quats: no rotation to average')
    _, vectors = np.linalg.eigh(q.T @ q)  # eigenvalues ascending
    mean = vectors[:, -1]
    return _canonical_sign(mean / np.linalg.norm(mean))


def estimate_offset(q_tracker: ArrayLike, q_imu: ArrayLike) -> np.ndarray:
    """The constant rotation ``o`` with ``q_tracker * o ~ q_imu`` (bone -> sensor).

    Each frame gives ``q_tracker^-1 q_imu``; ``o`` is their
    :func:`average_rotation`, so it minimises ``sum ||R(q_tracker o) -
    R(q_imu)||_F^2`` (rotations about the sensor's own axes are measured the same
    whatever the bone's orientation).

    Args:
        q_tracker: (N, 4) float, x, y, z, w, bone orientations (bone -> world).
        q_imu: (N, 4) float, x, y, z, w, sensor orientations (sensor -> world).

    Returns:
        (4,) float64 unit quaternion, x, y, z, w, with w >= 0.
    """
    relative = quat_multiply(quat_conjugate(quat_normalize(q_tracker)), quat_normalize(q_imu))
    return average_rotation(relative.reshape(-1, 4))


def _as_frames(frames: ArrayLike) -> np.ndarray:
    """(N,) int64 frame numbers, checked strictly ascending."""
    array = np.asarray(frames)
    if array.size == 0:
        return np.zeros(0, dtype=np.int64)
    if array.ndim != 1 or not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f'frames: expected a (N,) integer array, got {array.dtype} '
                         f'{array.shape}')
    array = array.astype(np.int64)
    if np.any(np.diff(array) <= 0):
        raise ValueError('frames: frame numbers must be strictly ascending')
    return array


def failure_runs(frames: ArrayLike, errors_deg: ArrayLike,
                 threshold_deg: float) -> list[list[int]]:
    """Maximal runs of consecutive scored frames whose error exceeds a threshold.

    A run is broken by a frame at or under the threshold and by a gap in the frame
    numbers: a missing frame was not scored, so it cannot be part of a failure
    (nor bridge two).

    Args:
        frames: (N,) int, the dataset frame numbers that were scored, strictly
            ascending.
        errors_deg: (N,) float, their errors, degrees.
        threshold_deg: a frame fails if its error is strictly greater, degrees.

    Returns:
        ``[[first_frame, last_frame], ...]`` (inclusive, plain ints), in order.
    """
    numbers = _as_frames(frames)
    errors = np.asarray(errors_deg, dtype=np.float64).reshape(-1)
    if errors.shape != numbers.shape:
        raise ValueError(f'errors_deg: {errors.shape} does not match frames {numbers.shape}')
    bad = errors > threshold_deg
    # A run continues from the previous scored frame only if that one failed too and
    # it is the frame right before this one.
    continues = np.zeros(len(bad), dtype=bool)
    continues[1:] = bad[1:] & bad[:-1] & (np.diff(numbers) == 1)
    starts = np.flatnonzero(bad & ~continues)
    ends = np.flatnonzero(bad & ~np.append(continues[1:], False))
    return [[int(numbers[s]), int(numbers[e])] for s, e in zip(starts, ends)]


def _quat_rows(q: ArrayLike, name: str, n: int) -> np.ndarray:
    """(n, 4) float64 quaternions for n frames (any empty input when n == 0)."""
    array = np.asarray(q, dtype=np.float64)
    if n == 0 and array.size == 0:
        return np.zeros((0, 4))
    if array.shape != (n, 4):
        raise ValueError(f'{name}: expected shape ({n}, 4) for {n} frames, got {array.shape}')
    return _as_quats(array, name)


@dataclass(frozen=True)
class SensorScore:
    """One IMU's orientation error over a take.

    Attributes:
        name: the sensor's name (e.g. as in the take's sensor list).
        frame_id: its TF frame.
        frames: how many frames were scored.
        missing: how many expected frames the tracker gave no value for (not
            scored: they count in neither the statistics nor the failures).
        mean_deg, median_deg, rms_deg, p95_deg, max_deg: statistics of the
            per-frame error, degrees (p95: linear interpolation between order
            statistics, numpy's default); None if no frame was scored.
        failures: ``[[first_frame, last_frame], ...]`` runs over the failure
            threshold (see :func:`failure_runs`).
        offset: ``[x, y, z, w]`` bone -> sensor rotation applied before scoring
            (identity without alignment).
        errors_deg: (N,) float64 per scored frame, degrees (read-only; not in
            :meth:`as_dict`).
        scored_frames: (N,) int64 the scored frame numbers (read-only; not in
            :meth:`as_dict`).
    """

    name: str
    frame_id: str
    frames: int
    missing: int
    mean_deg: float | None
    median_deg: float | None
    rms_deg: float | None
    p95_deg: float | None
    max_deg: float | None
    failures: list[list[int]]
    offset: list[float]
    errors_deg: np.ndarray = field(repr=False, compare=False)
    scored_frames: np.ndarray = field(repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        """The JSON fields, in declaration order, without the per-frame arrays.

        Values are plain Python values, None for undefined statistics.
        """
        return {
            'name': self.name,
            'frame_id': self.frame_id,
            'frames': self.frames,
            'missing': self.missing,
            'mean_deg': self.mean_deg,
            'median_deg': self.median_deg,
            'rms_deg': self.rms_deg,
            'p95_deg': self.p95_deg,
            'max_deg': self.max_deg,
            'failures': [list(run) for run in self.failures],
            'offset': list(self.offset),
        }


def score_sensor(name: str, frame_id: str, frames: ArrayLike, q_tracker: ArrayLike,
                 q_imu: ArrayLike, *, expected_frames: int, align: str = 'none',
                 failure_deg: float = 30.0) -> SensorScore:
    """Score a tracker's bone orientations against one IMU.

    Args:
        name: the sensor's name (only reported).
        frame_id: the sensor's TF frame (only reported).
        frames: (N,) int, the dataset frame numbers the tracker has a value for,
            strictly ascending.
        q_tracker: (N, 4) float, x, y, z, w, the tracked bone's orientation (bone
            -> world) at those frames.
        q_imu: (N, 4) float, x, y, z, w, the sensor's orientation (sensor ->
            world, same world frame) at those frames.
        expected_frames: how many frames should have been scored (>= N); the rest
            are reported as ``missing``, never scored as zero error.
        align: ``none`` (offset = identity: the tracker's bone frame is taken to be
            the sensor frame) or ``offset`` (estimate the constant bone -> sensor
            rotation over the scored frames, :func:`estimate_offset`, and score
            ``q_tracker * offset`` against ``q_imu``).
        failure_deg: a frame fails if its error is strictly greater, degrees.

    Returns:
        the statistics, failure runs and per-frame errors.

    Raises:
        OptionError: unknown ``align`` or a negative / non-finite ``failure_deg``.
        ValueError: inconsistent shapes, unsorted frames, bad quaternions, or
            ``expected_frames`` < N.
    """
    if align not in ALIGN_MODES:
        raise OptionError('align', f'must be one of {", ".join(ALIGN_MODES)} (got {align!r})')
    if not np.isfinite(failure_deg) or failure_deg < 0:
        raise OptionError('failure_deg', f'must be a finite angle >= 0 degrees '
                                         f'(got {failure_deg!r})')
    numbers = _as_frames(frames)
    n = len(numbers)
    tracker = _quat_rows(q_tracker, 'q_tracker', n)
    imu = _quat_rows(q_imu, 'q_imu', n)
    if int(expected_frames) < n:
        raise ValueError(f'expected_frames: {expected_frames} is fewer than the {n} '
                         f'frames scored')

    offset = np.array(IDENTITY)
    if align == 'offset' and n > 0:
        offset = estimate_offset(tracker, imu)
    errors = angle_deg(quat_multiply(tracker, offset), imu) if n else np.zeros(0)
    errors.setflags(write=False)
    numbers.setflags(write=False)

    stats: list[float | None] = [None] * 5
    if n:
        stats = [float(np.mean(errors)), float(np.median(errors)),
                 float(np.sqrt(np.mean(errors ** 2))), float(np.percentile(errors, 95)),
                 float(np.max(errors))]
    mean_deg, median_deg, rms_deg, p95_deg, max_deg = stats
    return SensorScore(
        name=str(name), frame_id=str(frame_id), frames=n, missing=int(expected_frames) - n,
        mean_deg=mean_deg, median_deg=median_deg, rms_deg=rms_deg, p95_deg=p95_deg,
        max_deg=max_deg, failures=failure_runs(numbers, errors, failure_deg),
        offset=[float(x) for x in offset], errors_deg=errors, scored_frames=numbers)
