"""Silhouette agreement of a tracker's body against MPI08's silhouettes.

A tracker's body, as voxels/points (:func:`splat_points`) or as a triangle mesh
(:func:`rasterize_triangles`), is drawn into each view as a boolean mask and
compared with the dataset's silhouette (:func:`mask_scores`).

Conventions are those of :mod:`mpi08_ros.geometry.projection`: world points in
the calibration's length unit, ``M`` (4, 4) world -> optical frame (z forward),
pixel ``(row, col)`` has its centre at ``u = col``, ``v = row``. Masks are
(H, W) with nonzero (True) = person. Numpy only (no OpenCV, no ROS).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mpi08_ros.geometry.projection import PinholeCamera, pixel_indices, project

#: Upper bound on (candidates x pixels) evaluated at once, so a few huge discs or
#: triangles cannot allocate more than a few tens of MB.
_CHUNK_PIXELS = 1 << 20


def _ratio(numerator: int, denominator: int) -> float:
    """``numerator / denominator`` with 0 / 0 = 1 (nothing to get wrong)."""
    return 1.0 if denominator == 0 else numerator / denominator


def mask_scores(predicted: ArrayLike, truth: ArrayLike) -> tuple[float, float, float]:
    """IoU, precision and recall of a predicted mask against the true one.

    With ``P`` the predicted and ``T`` the true person pixels:
    ``IoU = |P & T| / |P | T|``, ``precision = |P & T| / |P|``,
    ``recall = |P & T| / |T|``, each with 0 / 0 = 1.0 (an empty denominator means
    there was nothing to get wrong). So both empty -> (1, 1, 1); nothing predicted
    but a person there -> (0, 1, 0); something predicted, nobody there -> (0, 0, 1).

    Args:
        predicted: (H, W) bool or integer mask, nonzero = person.
        truth: (H, W) the same, the ground truth.

    Returns:
        (IoU, precision, recall), plain floats in [0, 1].
    """
    p = np.asarray(predicted) != 0
    t = np.asarray(truth) != 0
    if p.shape != t.shape or p.ndim != 2:
        raise ValueError(f'masks must be (H, W) of one shape, got {p.shape} and {t.shape}')
    both = int(np.count_nonzero(p & t))
    n_p = int(np.count_nonzero(p))
    n_t = int(np.count_nonzero(t))
    return _ratio(both, n_p + n_t - both), _ratio(both, n_p), _ratio(both, n_t)


def _bucket(sizes: np.ndarray) -> np.ndarray:
    """Each size (>= 1) rounded up to the next of 1, 2, 3, 4, 6, 8, 12, 16, 24, ...

    These are the powers of two and 1.5 times them: few distinct box shapes, at most a
    third of a box wasted per axis.
    """
    power = 1 << np.ceil(np.log2(sizes)).astype(np.int64)
    three_quarters = (power // 4) * 3
    return np.where((power >= 4) & (sizes <= three_quarters), three_quarters, power)


#: A shape test: (indices into the shapes (n,), pixel columns (n, bw), pixel rows
#: (n, bh)) -> (n, bh, bw) bool, the pixels of each box whose centre the shape covers.
_Covers = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _stamp(mask: np.ndarray, cmin: np.ndarray, cmax: np.ndarray, rmin: np.ndarray,
           rmax: np.ndarray, covers: _Covers) -> None:
    """Set the pixels each shape covers, testing only its bounding box.

    Shapes are grouped by their box size rounded up (:func:`_bucket`), so each
    group is tested as one (n, bh, bw) array instead of one shape at a time; the
    tests are separable sums of a per-row and a per-column term, hence the columns
    and rows passed apart. Groups are split so n * bh * bw stays under
    ``_CHUNK_PIXELS``.

    Args:
        mask: (H, W) bool, updated in place.
        cmin: (S,) int64 first column of each shape's inclusive pixel box; the boxes
            are already clipped to the image and non-empty.
        cmax: (S,) int64 last column of each shape's box.
        rmin: (S,) int64 first row of each shape's box.
        rmax: (S,) int64 last row of each shape's box.
        covers: the shape test (see ``_Covers``).
    """
    if len(cmin) == 0:
        return
    out = mask.reshape(-1)  # a view: mask is C-contiguous
    box_w = _bucket(cmax - cmin + 1)
    box_h = _bucket(rmax - rmin + 1)
    keys = box_w * (int(box_h.max()) + 1) + box_h  # one key per (box_w, box_h)
    order = np.argsort(keys, kind='stable')
    bounds = np.flatnonzero(np.diff(keys[order])) + 1
    for group in np.split(order, bounds):
        bw, bh = int(box_w[group[0]]), int(box_h[group[0]])
        step = max(1, _CHUNK_PIXELS // (bw * bh))
        for start in range(0, len(group), step):
            idx = group[start:start + step]
            cols = cmin[idx, None] + np.arange(bw)  # (n, bw)
            rows = rmin[idx, None] + np.arange(bh)  # (n, bh)
            hit = covers(idx, cols, rows)
            hit &= (cols <= cmax[idx, None])[:, None, :]
            hit &= (rows <= rmax[idx, None])[:, :, None]
            flat = (rows * mask.shape[1])[:, :, None] + cols[:, None, :]
            out[flat[hit]] = True


def voxel_radius(edge: float) -> float:
    """Radius of a voxel's circumscribed sphere, ``edge * sqrt(3) / 2`` (same unit as ``edge``).

    It is the :func:`splat_points` radius whose discs cover the whole projected cube (so a
    splatted hull never has gaps between voxels, at the cost of growing the outline by up
    to ``(sqrt(3) - 1) / 2`` of an edge).
    """
    return float(edge) * math.sqrt(3.0) / 2.0


def splat_points(points: ArrayLike, camera: PinholeCamera, radius: float) -> np.ndarray:
    """Draw world points as filled discs (projected spheres) into a view's mask.

    Each point in front of the camera (depth > 0) is a sphere of ``radius``; it is
    drawn as the ellipse of semi-axes ``fx * radius / depth`` and ``fy * radius /
    depth`` pixels (the disc of radius ``f * radius / depth`` when fx == fy)
    around its projection ``(u, v)``: a pixel is set if its centre is inside
    or on that ellipse. The pixel containing ``(u, v)`` is always set, so every
    visible point draws at least one pixel. ``f r / z`` is the sphere's on-axis
    size to first order (exactly ``f r / sqrt(z^2 - r^2)``: within 1% for
    z > 7 r). Points behind the camera are skipped; pixels outside the image
    are clipped.

    Args:
        points: (N, 3) float, world points, the unit and frame of ``camera.M``.
        camera: the view (K, M, image size).
        radius: sphere radius, same unit as ``points``, >= 0; for voxels of edge
            ``s`` use :func:`voxel_radius` (``s * sqrt(3) / 2``, circumscribed
            sphere) or ``s / 2`` (inscribed, never overshoots).

    Returns:
        (H, W) bool mask, True where a point's disc covers the pixel centre.
    """
    radius = float(radius)
    if not math.isfinite(radius) or radius < 0:
        raise ValueError(f'radius: must be finite and >= 0, got {radius!r}')
    width, height = camera.width, camera.height
    mask = np.zeros((height, width), dtype=bool)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    seen = project(pts, camera.K, camera.M)
    uv, depth = seen.uv, seen.depth
    ok = (depth > 0) & np.all(np.isfinite(uv), axis=1)
    uv, depth = uv[ok], depth[ok]
    fx, fy = abs(float(camera.K[0, 0])), abs(float(camera.K[1, 1]))
    ru = fx * radius / depth  # semi-axes in pixels, (n,)
    rv = fy * radius / depth
    u, v = uv[:, 0], uv[:, 1]
    # Clamped first: the pixel index of a far-off projection would overflow int64
    # (clamped ones stay outside the image, so they are clipped like any other).
    centre = pixel_indices(np.clip(uv, -2.0, [width + 1.0, height + 1.0]))
    # Box of the ellipse, widened to its centre pixel (for ellipses smaller than a
    # pixel), then clipped to the image; clip as floats first so huge discs of
    # points near the camera plane cannot overflow int64.
    cmin = np.minimum(np.ceil(np.maximum(u - ru, -1.0)), centre[:, 0])
    cmax = np.maximum(np.floor(np.minimum(u + ru, width)), centre[:, 0])
    rmin = np.minimum(np.ceil(np.maximum(v - rv, -1.0)), centre[:, 1])
    rmax = np.maximum(np.floor(np.minimum(v + rv, height)), centre[:, 1])
    cmin, rmin = np.maximum(cmin, 0).astype(np.int64), np.maximum(rmin, 0).astype(np.int64)
    cmax = np.minimum(cmax, width - 1).astype(np.int64)
    rmax = np.minimum(rmax, height - 1).astype(np.int64)
    keep = (cmin <= cmax) & (rmin <= rmax)
    u, v, ru, rv, centre = u[keep], v[keep], ru[keep], rv[keep], centre[keep]

    def covers(idx: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        # (du / ru)^2 + (dv / rv)^2 <= 1, multiplied out so radius 0 needs no division.
        du2 = ((cols - u[idx, None]) * rv[idx, None]) ** 2  # (n, bw)
        dv2 = ((rows - v[idx, None]) * ru[idx, None]) ** 2  # (n, bh)
        limit = (ru[idx] * rv[idx]) ** 2
        inside = du2[:, None, :] + dv2[:, :, None] <= limit[:, None, None]
        inside |= ((rows == centre[idx, 1, None])[:, :, None]
                   & (cols == centre[idx, 0, None])[:, None, :])
        return inside

    _stamp(mask, cmin[keep], cmax[keep], rmin[keep], rmax[keep], covers)
    return mask


def _edge(a: np.ndarray, b: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Edge function ``cross(b - a, p - a)`` of the edges ``a -> b`` at each box's pixel centres.

    ``a`` and ``b`` are (n, 2) each, (u, v); the pixel centres are ``p = (col, row)`` (cols
    (n, bw), rows (n, bh)); the result is (n, bh, bw). It is evaluated from the
    lexicographically smaller endpoint and negated when swapped: a shared edge then gives
    exactly opposite values in its two triangles, so a pixel centre on it is never dropped
    by both (no cracks along mesh edges).
    """
    swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
    p = np.where(swap[:, None], b, a)
    q = np.where(swap[:, None], a, b)
    sign = np.where(swap, -1.0, 1.0)[:, None]
    # Separable: (q - p)_u (row - p_v) - (q - p)_v (col - p_u); the sign flip is exact.
    row_term = sign * (q[:, 0, None] - p[:, 0, None]) * (rows - p[:, 1, None])
    col_term = sign * (q[:, 1, None] - p[:, 1, None]) * (cols - p[:, 0, None])
    return row_term[:, :, None] - col_term[:, None, :]


def rasterize_triangles(vertices: ArrayLike, faces: ArrayLike,
                        camera: PinholeCamera) -> np.ndarray:
    """Draw a triangle mesh into a view's mask.

    A pixel is set if its centre lies inside or on the edge of a projected
    triangle (either winding). Triangles with any vertex at or behind the camera
    plane (depth <= 0) are skipped (a tracker's body is in front of the cameras;
    clipping against the near plane is not needed), as are triangles of zero
    projected area (no interior). Pixels outside the image are clipped.

    Args:
        vertices: (V, 3) float, world points, the unit and frame of ``camera.M``.
        faces: (F, 3) int, vertex indices of each triangle.
        camera: the view (K, M, image size).

    Returns:
        (H, W) bool mask.
    """
    width, height = camera.width, camera.height
    mask = np.zeros((height, width), dtype=bool)
    verts = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    tris = np.asarray(faces)
    if tris.size == 0:
        return mask
    if tris.ndim != 2 or tris.shape[1] != 3 or not np.issubdtype(tris.dtype, np.integer):
        raise ValueError(f'faces: expected (F, 3) integers, got {tris.dtype} {tris.shape}')
    if tris.min() < 0 or tris.max() >= len(verts):
        raise ValueError(f'faces: vertex indices must be in 0..{len(verts) - 1}')
    seen = project(verts, camera.K, camera.M)
    front = (seen.depth > 0) & np.all(np.isfinite(seen.uv), axis=1)
    tris = tris[np.all(front[tris], axis=1)]
    corners = seen.uv[tris]  # (F, 3, 2) u, v
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    low, high = corners.min(axis=1), corners.max(axis=1)
    # Pixel centres (integers) inside the box; clip as floats before the int cast.
    cmin = np.ceil(np.maximum(low[:, 0], -1.0))
    cmax = np.floor(np.minimum(high[:, 0], width))
    rmin = np.ceil(np.maximum(low[:, 1], -1.0))
    rmax = np.floor(np.minimum(high[:, 1], height))
    cmin, rmin = np.maximum(cmin, 0).astype(np.int64), np.maximum(rmin, 0).astype(np.int64)
    cmax = np.minimum(cmax, width - 1).astype(np.int64)
    rmax = np.minimum(rmax, height - 1).astype(np.int64)
    keep = (cmin <= cmax) & (rmin <= rmax) & (area != 0)
    a, b, c = a[keep], b[keep], c[keep]

    def covers(idx: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        e0 = _edge(a[idx], b[idx], cols, rows)
        e1 = _edge(b[idx], c[idx], cols, rows)
        e2 = _edge(c[idx], a[idx], cols, rows)
        # Inside or on an edge, for either winding.
        return (((e0 >= 0) & (e1 >= 0) & (e2 >= 0))
                | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0)))

    _stamp(mask, cmin[keep], cmax[keep], rmin[keep], rmax[keep], covers)
    return mask


def _mean(values: np.ndarray) -> float | None:
    return float(np.mean(values)) if len(values) else None


@dataclass(frozen=True)
class ViewScore:
    """One view's silhouette agreement over the scored frames.

    Attributes:
        view: the view (camera) number.
        mean_iou, min_iou, mean_precision, mean_recall: over the frames, each
            frame weighing the same (see :func:`mask_scores`); None if no frame.
        ious, precisions, recalls: (N,) float64 per frame (read-only; not in
            :meth:`as_dict`).
    """

    view: int
    mean_iou: float | None
    min_iou: float | None
    mean_precision: float | None
    mean_recall: float | None
    ious: np.ndarray = field(repr=False, compare=False)
    precisions: np.ndarray = field(repr=False, compare=False)
    recalls: np.ndarray = field(repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        """The JSON fields (plain Python values, None if no frame), without the per-frame arrays."""
        return {
            'view': self.view,
            'mean_iou': self.mean_iou,
            'min_iou': self.min_iou,
            'mean_precision': self.mean_precision,
            'mean_recall': self.mean_recall,
        }


def score_view(view: int, ious: ArrayLike, precisions: ArrayLike,
               recalls: ArrayLike) -> ViewScore:
    """Summarise one view's per-frame :func:`mask_scores`.

    Args:
        view: the view (camera) number.
        ious: (N,) float in [0, 1], the IoU of each scored frame.
        precisions: (N,) float in [0, 1], the precision of each scored frame.
        recalls: (N,) float in [0, 1], the recall of each scored frame.

    Returns:
        the means (and the minimum IoU), None for N = 0.
    """
    arrays = []
    for label, values in (('ious', ious), ('precisions', precisions), ('recalls', recalls)):
        array = np.array(values, dtype=np.float64).reshape(-1)
        if not np.all((array >= 0) & (array <= 1)):  # also rejects NaN
            raise ValueError(f'{label}: values must be in [0, 1]')
        array.setflags(write=False)
        arrays.append(array)
    iou, precision, recall = arrays
    if not len(iou) == len(precision) == len(recall):
        raise ValueError(f'ious, precisions, recalls: lengths differ '
                         f'({len(iou)}, {len(precision)}, {len(recall)})')
    return ViewScore(view=int(view), mean_iou=_mean(iou),
                     min_iou=float(np.min(iou)) if len(iou) else None,
                     mean_precision=_mean(precision), mean_recall=_mean(recall),
                     ious=iou, precisions=precision, recalls=recall)
