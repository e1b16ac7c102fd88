"""From the database's world (y-up, unstated length unit) to ROS conventions.

The database does not state its length unit, so it is decided from the mesh's
size; ROS (REP-103) wants metres. The MPI08 world is y-up; REP-103 is z-up, so
``up_axis='z_up'`` (the default) rotates world geometry and world-referenced
orientations by +90 degrees about x (y goes to z) so that RViz and Foxglove show
the person standing on their grid; ``y_up`` hands the data over as stored.
Intrinsics (pixels) are unaffected by either choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpi08_ros.options import LENGTH_SCALES, LENGTH_UNIT, UP_AXIS

LENGTH_UNITS = LENGTH_SCALES
#: Largest bounding-box extent (in file units) of a person, per unit.
_PERSON_EXTENT = (('mm', 1000.0, 2500.0), ('cm', 100.0, 250.0), ('m', 1.0, 2.5))
UP_AXES = UP_AXIS.choices

#: +90 degrees about x: y-up world to z-up world.
_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_Y_UP_TO_Z_UP_WXYZ = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])


@dataclass(frozen=True)
class LengthUnit:
    """The length unit decision for a take.

    Attributes:
        unit: ``m``, ``cm`` or ``mm``.
        scale: metres per file unit.
        reason: why, in words (for ``info`` and the recording's provenance).
        guessed: True when ``auto`` found no plausible unit and fell back to metres.
    """

    unit: str
    scale: float
    reason: str
    guessed: bool = False


def decide_length_unit(extent: float, requested: str = 'auto') -> LengthUnit:
    """Decide the length unit from the mesh's largest bounding-box extent.

    ``auto``: 1000-2500 units is millimetres, 100-250 centimetres, 1-2.5 metres;
    anything else is taken as metres and flagged ``guessed``.
    """
    requested = LENGTH_UNIT.check(requested)
    if requested != 'auto':
        return LengthUnit(requested, LENGTH_UNITS[requested], f'{requested} (given)')
    for unit, low, high in _PERSON_EXTENT:
        if low <= extent <= high:
            return LengthUnit(unit, LENGTH_UNITS[unit],
                              f'{unit} (auto: mesh extent {extent:.4g} is in {low:g}-{high:g})')
    return LengthUnit('m', 1.0, f'm (auto: mesh extent {extent:.4g} fits no person size in '
                      f'mm, cm or m; assumed metres)', guessed=True)


def matrix_to_quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix to a (w, x, y, z) unit quaternion with w >= 0.

    The matrix must be a rotation (orthonormal, det +1: the camera reader
    orthonormalises). The method is scipy's ``Rotation.from_matrix`` (the largest of
    the trace and the diagonal picks the stable formula), in numpy: importing
    scipy.spatial.transform costs more than a whole short conversion.
    """
    m = np.asarray(rotation, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    choice = int(np.argmax([m[0, 0], m[1, 1], m[2, 2], trace]))
    if choice == 3:
        xyzw = [m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1], 1 + trace]
    else:
        i = choice
        j, k = (i + 1) % 3, (i + 2) % 3
        xyzw = [0.0, 0.0, 0.0, m[k, j] - m[j, k]]
        xyzw[i] = 1 - trace + 2 * m[i, i]
        xyzw[j] = m[j, i] + m[i, j]
        xyzw[k] = m[k, i] + m[i, k]
    norm = math.sqrt(sum(v * v for v in xyzw))
    x, y, z, w = (float(v) / norm for v in xyzw)
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions (broadcasting over leading axes)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


@dataclass(frozen=True)
class WorldConvention:
    """How dataset geometry is handed to ROS: scale to metres, then the up axis.

    Attributes:
        scale: metres per file length unit.
        up_axis: ``z_up`` (rotated +90 degrees about x) or ``y_up`` (as stored).
    """

    scale: float = 1.0
    up_axis: str = UP_AXIS.default

    def __post_init__(self) -> None:
        UP_AXIS.check(self.up_axis)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation from the dataset world to the ROS world frame."""
        return _Y_UP_TO_Z_UP if self.up_axis == 'z_up' else np.eye(3)

    def points(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) file-unit world points to metres in the ROS world frame."""
        points = np.asarray(points, dtype=np.float64) * self.scale
        return points @ self.rotation.T if self.up_axis == 'z_up' else points

    def orientation_matrix(self, rotation: np.ndarray) -> np.ndarray:
        """(3, 3) orientation of a frame in the dataset world to the ROS world."""
        return self.rotation @ rotation

    def quaternions_wxyz(self, quaternions: np.ndarray) -> np.ndarray:
        """(..., 4) world-referenced (w, x, y, z) orientations to the ROS world."""
        quaternions = np.asarray(quaternions, dtype=np.float64)
        if self.up_axis == 'y_up':
            return quaternions
        return quat_multiply(np.broadcast_to(_Y_UP_TO_Z_UP_WXYZ, quaternions.shape), quaternions)
