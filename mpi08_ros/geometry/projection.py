"""Pinhole projection of world points, in the dataset's own units and conventions.

Conventions (format description, section 1.3): ``M`` (4, 4) maps world points
(file length unit, y-up world) to the camera's optical frame (z forward, x
right, y down); ``P = [K | 0] M``; pixel coordinates are ``u`` = column and
``v`` = row, with ``[0, 0]`` the *centre* of the top-left pixel, so pixel
``(row, col)`` covers ``u`` in ``[col - 0.5, col + 0.5)`` and the image
``[-0.5, w - 0.5) x [-0.5, h - 0.5)``. No lens distortion (MPI08 stores none).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """One calibrated view as plain arrays.

    Attributes:
        K: (3, 3) intrinsics, pixels.
        M: (4, 4) world-to-camera transform, file length unit.
        width, height: image size in pixels.
    """

    K: np.ndarray
    M: np.ndarray
    width: int
    height: int

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix ``[K | 0] M`` (pixels from homogeneous world points)."""
        return projection_matrix(self.K, self.M)

    @property
    def centre(self) -> np.ndarray:
        """(3,) camera centre in the world, ``-A^-1 b`` for ``M = [A | b]``, file unit."""
        return -np.linalg.solve(self.M[:3, :3], self.M[:3, 3])

    @property
    def axis(self) -> np.ndarray:
        """(3,) unit optical axis (camera +z) in world coordinates."""
        z = np.linalg.solve(self.M[:3, :3], np.array([0.0, 0.0, 1.0]))
        return z / np.linalg.norm(z)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.width, self.height


def camera(K: np.ndarray, M: np.ndarray, size: tuple[int, int]) -> PinholeCamera:
    """A :class:`PinholeCamera` from K (3, 3), M (4, 4) and ``size`` = (width, height)."""
    width, height = size
    return PinholeCamera(np.asarray(K, dtype=np.float64), np.asarray(M, dtype=np.float64),
                         int(width), int(height))


def projection_matrix(K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """(3, 4) ``P = [K | 0] M`` from K (3, 3) and M (4, 4)."""
    return np.asarray(K, dtype=np.float64) @ np.asarray(M, dtype=np.float64)[:3, :]


@dataclass(frozen=True)
class Projection:
    """World points seen by one camera.

    Attributes:
        uv: (N, 2) float64 pixel coordinates (u = column, v = row; [0, 0] is the
            centre of the top-left pixel). Meaningless where ``depth <= 0``.
        depth: (N,) float64 z in the camera frame, file length unit (> 0: in front).
        inside: (N,) bool, in front of the camera and inside the image.
    """

    uv: np.ndarray
    depth: np.ndarray
    inside: np.ndarray

    @property
    def pixels(self) -> np.ndarray:
        """(N, 2) int64 (column, row) of the pixel each point falls in (valid where ``inside``)."""
        return pixel_indices(self.uv)


def project(points: np.ndarray, K: np.ndarray, M: np.ndarray,
            size: tuple[int, int] | None = None) -> Projection:
    """Project world points through one camera.

    Args:
        points: (N, 3) world points, file length unit.
        K: (3, 3) intrinsics.
        M: (4, 4) world-to-camera.
        size: (width, height) in pixels for the in-image test (None: every point in
            front of the camera counts as inside).

    Returns:
        pixel coordinates, depths and the in-image test (see :class:`Projection`).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    P = projection_matrix(K, M)
    hom = points @ P[:, :3].T + P[:, 3]
    depth = (points @ np.asarray(M, dtype=np.float64)[2, :3]) + float(M[2][3])
    with np.errstate(divide='ignore', invalid='ignore'):
        uv = hom[:, :2] / hom[:, 2:3]
    inside = depth > 0
    if size is not None:
        inside &= in_image(uv, size)
    return Projection(uv=uv, depth=depth, inside=inside)


def in_image(uv: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(N,) bool: pixel coordinates (N, 2) inside a (width, height) image.

    Inside means in ``[-0.5, w - 0.5) x [-0.5, h - 0.5)`` (NaN is outside).
    """
    width, height = size
    u, v = uv[:, 0], uv[:, 1]
    return (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (v < height - 0.5)


def pixel_indices(uv: np.ndarray) -> np.ndarray:
    """(N, 2) int64 (column, row) of the pixels that (N, 2) coordinates fall in.

    They are ``floor(uv + 0.5)``, since [0, 0] is a pixel centre. NaN/inf give garbage:
    test :func:`in_image` first.
    """
    with np.errstate(invalid='ignore'):
        return np.floor(uv + 0.5).astype(np.int64)


def common_view_centre(cameras: Sequence[PinholeCamera]) -> tuple[np.ndarray, float]:
    """The world point nearest (least squares) to every camera's optical axis.

    Minimises the sum of squared distances to the lines ``C_i + t d_i``: solves
    ``sum(I - d_i d_i^T) x = sum(I - d_i d_i^T) C_i``.

    Returns:
        (3,) the point (file length unit) and its RMS distance to the axes. With
        fewer than two non-parallel axes the system is singular; the minimum-norm
        least-squares solution is returned then (callers should not rely on it).
    """
    if not cameras:
        raise ValueError('no cameras')
    centres = np.stack([c.centre for c in cameras])
    axes = np.stack([c.axis for c in cameras])
    projectors = np.eye(3)[None] - axes[:, :, None] * axes[:, None, :]  # (C, 3, 3)
    A = projectors.sum(axis=0)
    b = np.einsum('cij,cj->i', projectors, centres)
    point = np.linalg.lstsq(A, b, rcond=1e-9)[0]
    offsets = np.einsum('cij,cj->ci', projectors, point - centres)
    return point, float(np.sqrt(np.mean(np.sum(offsets ** 2, axis=1))))
