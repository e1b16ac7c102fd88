"""Voxel visual hull of one frame's silhouettes, carved coarse to fine, and reprojected per view.

The hull is the standard centre-sampled voxel hull: a voxel of the fine grid is
kept iff its centre projects inside the image and onto a foreground pixel in
every view (points behind a camera or outside its image are carved, so the hull
is the intersection of the views' visual cones, each limited to its image).

It is computed without visiting the whole fine grid. The grid is a cube around
the cameras' common view centre (:func:`hull_bounds`), aligned so that each
level's voxel is split into 2 x 2 x 2 voxels of the next. The coarsest level
(at most :data:`COARSE_SIDE` voxels a side) is tested densely; a voxel survives
a coarse level in a view if the pixel rectangle that bounds the projections of
all fine voxel centres inside it (interval arithmetic on one projected point)
holds any foreground pixel, asked of an integral image of the mask max-pooled
to 4 x 4 blocks. The test is conservative: no fine voxel that would be kept is
ever dropped. Survivors are split into the next level; the fine level applies
the exact centre test. Views are applied one by one to the survivors only
(early elimination). The result is identical to a dense carve of the fine grid
(the tests check it) at a small fraction of the cost: a person's frame needs tens of
thousands of voxel tests where the dense carve makes millions (figures:
bench/README.md).

Every allocation is bounded before it is made: the fine grid's voxel count
(the dense equivalent) is capped by ``max_voxels`` when the grid is planned, the
voxels tested at any level by ``max_candidates``, and per-view work runs in
chunks of :data:`CHUNK` voxels. An absurd grid (e.g. a 2 cm voxel on a mesh
read in the wrong length unit) is refused with :class:`GridTooLarge` before
anything is allocated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mpi08_ros.geometry.projection import PinholeCamera, common_view_centre

#: Default fine voxel edge, metres.
DEFAULT_VOXEL_SIZE_M = 0.02
#: Largest fine grid (voxels, dense equivalent) that is planned: 2^24 = 16.8 M.
#: At 2 cm that is a 5.1 m cube; MPI08's default box (2 x a 1.8 m mesh) is 3.6 m.
MAX_VOXELS = 1 << 24
#: Largest number of voxels tested at any one level (2 M; a person needs ~0.1 M).
MAX_CANDIDATES = 1 << 21
#: The coarsest level has at most this many voxels per side (dense test).
COARSE_SIDE = 24
#: Mask max-pooling factor for the conservative coarse tests.
POOL = 4
#: Voxels processed at once per view (bounds temporaries to ~30 MB).
CHUNK = 1 << 17
#: Default sampling step (pixels) of the reprojection IoU (see :func:`silhouette_iou`).
IOU_STEP = 4

# The 8 children of a voxel.
_CHILDREN = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], np.int32)
# Slack (pixels) on projected extents against rounding: keeps the coarse tests
# conservative when a fine centre lands exactly on a pixel border.
_EPS_PX = 1e-6


class GridTooLarge(ValueError):
    """A voxel grid or level that would exceed its cap; nothing was allocated.

    Attributes:
        voxels: the voxel count that was refused (float: it may exceed int64).
        limit: the cap.
        what: ``grid`` (dense-equivalent fine grid) or ``candidates`` (one level).
    """

    def __init__(self, message: str, voxels: float, limit: int, what: str) -> None:
        super().__init__(message)
        self.voxels = voxels
        self.limit = limit
        self.what = what


@dataclass(frozen=True)
class Bounds:
    """A cube to carve: centre (3,) and half edge, file length unit (world frame).

    Attributes:
        centre: (3,) world point nearest to the cameras' optical axes.
        half_size: half the cube's edge.
        axis_rms: RMS distance of ``centre`` to the optical axes (how well the
            cameras share a view point).
        mesh_extent: the largest side of the mesh's bounding box it was sized from.
    """

    centre: np.ndarray
    half_size: float
    axis_rms: float
    mesh_extent: float


def hull_bounds(cameras: Sequence[PinholeCamera], mesh_vertices: np.ndarray,
                box_scale: float = 1.0) -> Bounds:
    """The carving box: the mesh's extent around the cameras' common view.

    The centre is the least-squares point nearest to all optical axes (where the
    cameras look, not where the rest-pose mesh happens to stand); the half edge
    is ``box_scale`` times the mesh's largest bounding-box side, so a 1.8 m actor
    may stand anywhere within ~0.9 m of the centre (default ``box_scale`` 1).

    Args:
        cameras: the calibrated views.
        mesh_vertices: (V, 3) rest-pose mesh, file length unit.
        box_scale: half edge per mesh extent.
    """
    vertices = np.asarray(mesh_vertices, dtype=np.float64).reshape(-1, 3)
    extent = float(np.max(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0
    centre, rms = common_view_centre(cameras)
    return Bounds(centre=centre, half_size=box_scale * extent, axis_rms=rms, mesh_extent=extent)


@dataclass(frozen=True)
class VoxelGrid:
    """A cubic grid of fine voxels with ``levels`` coarser levels above it.

    Voxel ``(i, j, k)`` of level ``l`` (0 = fine) spans ``origin + [i, i+1) * s_l``
    along x (j along y, k along z), with ``s_l = voxel_size * 2**l``.

    Attributes:
        origin: (3,) world position of the grid's lower corner, file length unit.
        voxel_size: fine voxel edge, file length unit.
        side: fine voxels per axis (a multiple of ``2**levels``).
        levels: number of coarser levels; the coarsest has ``side >> levels`` a side.
    """

    origin: np.ndarray
    voxel_size: float
    side: int
    levels: int

    @property
    def count(self) -> int:
        """Fine voxels in the grid (dense equivalent; never allocated by :func:`carve`)."""
        return self.side ** 3

    def level_size(self, level: int) -> float:
        """Voxel edge of a level, file length unit."""
        return self.voxel_size * (1 << level)

    def centres(self, indices: np.ndarray, level: int = 0) -> np.ndarray:
        """(N, 3) world centres (file length unit) of (N, 3) voxel indices of a level."""
        return self.origin + (indices + 0.5) * self.level_size(level)


def plan_grid(bounds: Bounds, voxel_size: float, *, max_voxels: int = MAX_VOXELS,
              coarse_side: int = COARSE_SIDE) -> VoxelGrid:
    """The grid covering ``bounds`` at ``voxel_size`` (file length unit).

    Raises:
        GridTooLarge: the fine grid would exceed ``max_voxels`` (computed in
            floating point first, so absurd sizes never overflow or allocate).
        ValueError: a non-positive or non-finite size.
    """
    if not (math.isfinite(voxel_size) and voxel_size > 0):
        raise ValueError(f'voxel size must be a positive number, not {voxel_size!r}')
    if not (math.isfinite(bounds.half_size) and bounds.half_size > 0
            and np.all(np.isfinite(bounds.centre))):
        raise ValueError(f'the carving box is degenerate (centre {bounds.centre.tolist()}, '
                         f'half size {bounds.half_size!r})')
    per_side = 2.0 * bounds.half_size / voxel_size
    levels = max(0, math.ceil(math.log2(max(per_side, 1.0) / coarse_side)))
    step = 1 << min(levels, 60)
    side_float = math.ceil(per_side / step) * float(step)
    if side_float ** 3 > max_voxels:
        raise GridTooLarge(
            f'the voxel grid would hold {side_float ** 3:.3g} voxels (limit {max_voxels:,}): '
            f'a box {2 * bounds.half_size:.4g} units wide at voxel size {voxel_size:.4g} units '
            f'is {side_float:.4g} voxels a side', side_float ** 3, max_voxels, 'grid')
    side = int(side_float)
    origin = np.asarray(bounds.centre, dtype=np.float64) - side * voxel_size / 2.0
    return VoxelGrid(origin=origin, voxel_size=float(voxel_size), side=side, levels=levels)


@dataclass(frozen=True)
class Hull:
    """A carved voxel hull.

    Attributes:
        grid: the grid it lives on.
        indices: (N, 3) int32 fine-voxel indices of the kept voxels.
        candidates: voxels tested per level, coarsest first (the work done).
    """

    grid: VoxelGrid
    indices: np.ndarray
    candidates: tuple[int, ...]

    @property
    def count(self) -> int:
        """N, kept fine voxels."""
        return int(self.indices.shape[0])

    @property
    def centres(self) -> np.ndarray:
        """(N, 3) float64 world centres of the kept voxels, file length unit."""
        return self.grid.centres(self.indices)

    @property
    def volume(self) -> float:
        """Kept volume, cubic file units."""
        return self.count * self.grid.voxel_size ** 3

    def surface(self) -> np.ndarray:
        """(S, 3) int32 indices of the kept voxels with an empty 6-neighbour.

        Their projection equals the whole hull's (a solid's silhouette is its
        boundary's), at a fraction of the voxels. Uses a dense boolean grid over
        the hull's bounding box, bounded by the grid's cap.
        """
        if self.count == 0:
            return self.indices
        low = self.indices.min(axis=0)
        local = self.indices - low + 1
        occupied = np.zeros(tuple(local.max(axis=0) + 2), dtype=bool)
        occupied[local[:, 0], local[:, 1], local[:, 2]] = True
        core = occupied[1:-1, 1:-1, 1:-1]
        interior = (core & occupied[:-2, 1:-1, 1:-1] & occupied[2:, 1:-1, 1:-1]
                    & occupied[1:-1, :-2, 1:-1] & occupied[1:-1, 2:, 1:-1]
                    & occupied[1:-1, 1:-1, :-2] & occupied[1:-1, 1:-1, 2:])
        keep = ~interior[local[:, 0] - 1, local[:, 1] - 1, local[:, 2] - 1]
        return self.indices[keep]


@dataclass(frozen=True)
class _View:
    """One view prepared for carving.

    Attributes:
        P, K, A, b: the projection, intrinsics and world-to-camera rotation and
            translation.
        abs_row_sums: (3,) ``sum_j |A_ij|``, the camera-frame half extent of a unit cube.
        flat: (H * W,) the mask (nonzero = person), row-major.
        width, height: image size.
        pool: max-pooling block size (pixels).
        block_origin: (row, column) of the first pooled block that ``integral`` covers.
        integral: (R + 1, C + 1) int32 integral image of the pooled mask over the
            blocks of the foreground's bounding box (all zero outside).
    """

    P: np.ndarray
    K: np.ndarray
    A: np.ndarray
    b: np.ndarray
    abs_row_sums: np.ndarray
    flat: np.ndarray
    width: int
    height: int
    pool: int
    block_origin: tuple[int, int]
    integral: np.ndarray


def _pooled_integral(mask: np.ndarray, pool: int) -> tuple[tuple[int, int], np.ndarray]:
    """Integral image of the mask max-pooled to ``pool`` x ``pool`` blocks.

    It covers the blocks of the foreground's bounding box only (the person is a small
    part of the image, and cumulative sums along rows are slow in numpy).

    Returns:
        (first block row, first block column) and the (R + 1, C + 1) int32 integral.
    """
    height, width = mask.shape
    if pool == 4 and width % 4 == 0 and mask.dtype.itemsize == 1 and mask.flags.c_contiguous:
        # Four 1-byte pixels are one uint32: nonzero iff any of them is (one pass).
        columns = mask.view(np.uint32) != 0
    else:
        padded = np.zeros((height, -(-width // pool) * pool), dtype=bool)
        padded[:, :width] = mask != 0
        columns = padded.reshape(height, -1, pool).any(axis=2)
    rows = np.flatnonzero(columns.any(axis=1))
    if rows.size == 0:
        return (0, 0), np.zeros((1, 1), dtype=np.int32)
    first, end = int(rows[0]) // pool, int(rows[-1]) // pool + 1
    band = columns[first * pool:end * pool]
    if band.shape[0] != (end - first) * pool:  # the last block row is cut by the image
        band = np.concatenate([band, np.zeros(((end - first) * pool - band.shape[0],
                                               band.shape[1]), dtype=bool)])
    pooled = band.reshape(end - first, pool, -1).any(axis=1)
    cols = np.flatnonzero(pooled.any(axis=0))
    left = int(cols[0])
    pooled = pooled[:, left:int(cols[-1]) + 1]
    integral = np.zeros((pooled.shape[0] + 1, pooled.shape[1] + 1), dtype=np.int32)
    np.cumsum(pooled, axis=0, dtype=np.int32, out=integral[1:, 1:])
    np.cumsum(integral[1:, 1:], axis=1, out=integral[1:, 1:])
    return (first, left), integral


def _prepare(mask: np.ndarray, cam: PinholeCamera, pool: int) -> _View:
    mask = np.asarray(mask)
    if mask.shape != (cam.height, cam.width):
        raise ValueError(f'mask shape {mask.shape} does not match the image size '
                         f'{cam.width}x{cam.height} (width x height)')
    if mask.dtype != np.bool_ and mask.dtype != np.uint8:
        mask = mask != 0
    mask = np.ascontiguousarray(mask)
    block_origin, integral = _pooled_integral(mask, pool)
    A, b = cam.M[:3, :3], cam.M[:3, 3]
    return _View(P=cam.P, K=cam.K, A=A, b=b, abs_row_sums=np.abs(A).sum(axis=1),
                 flat=mask.reshape(-1), width=cam.width, height=cam.height, pool=pool,
                 block_origin=block_origin, integral=integral)


def _block_range(low: np.ndarray, high: np.ndarray, size: int,
                 pool: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pooled blocks holding the pixels centre rounding of a coordinate in [low, high] can reach.

    ``low`` and ``high`` are in pixels, already + 0.5. Pixels ``c0 <= p < e`` are reachable
    with ``c0 = max(floor(low), 0)`` and ``e = min(floor(high) + 1, size)``. Returns the
    first block, the exclusive last block and ``c0 < e`` (any pixel inside the image).
    """
    # Clipping first keeps the casts defined; values are >= 0, so casting floors.
    first = np.clip(low - _EPS_PX, 0.0, size).astype(np.int32)
    end = np.clip(high + (1.0 + _EPS_PX), 0.0, size).astype(np.int32)
    return first // pool, (end + (pool - 1)) // pool, first < end


def _ratio_range(low: np.ndarray, high: np.ndarray, z_low: np.ndarray,
                 z_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of x / z over x in [low, high], z in [z_low, z_high] with z > 0."""
    return (np.where(low > 0, low / z_high, low / z_low),
            np.where(high > 0, high / z_low, high / z_high))


def _may_contain(view: _View, q: np.ndarray, size: float, origin: np.ndarray,
                 reach: float) -> np.ndarray:
    """(N,) bool: could a fine voxel centre inside each coarse voxel pass the fine test?

    The fine test is the one of this view. Interval arithmetic in the camera frame: those
    points' camera coordinates lie within ``centre +- reach * sum_j |A_ij|`` per axis, so
    their normalised coordinates x/z, y/z lie in the ratio intervals and their pixels in
    the rectangle K maps them to: a superset of the cube's projection (as tight as its 8
    projected corners up to O(reach^2 / z^2)) for the cost of one point. True if the cube
    may reach both behind and in front of the camera (unbounded projection), else if that
    rectangle holds foreground in the pooled mask (four look-ups in its integral image).

    Args:
        view: the view prepared for carving (camera, pooled mask and its integral image).
        q: (3, N) float64 voxel indices of a level (voxel edge ``size``, grid
            corner ``origin``).
        size: the voxel edge of ``q``'s level, file length unit.
        origin: (3,) world position of the grid's corner, file length unit.
        reach: how far (per axis) from a coarse voxel's centre the centres of
            its fine voxels lie: ``(size - fine size) / 2``.
    """
    A = view.A
    cam = (size * A) @ q
    cam += (A @ (origin + 0.5 * size) + view.b)[:, None]
    rx, ry, rz = reach * view.abs_row_sums
    z_low = cam[2] - rz
    front = z_low > 0
    straddle = ~front & (cam[2] > -rz)
    z_low = np.where(front, z_low, 1.0)
    z_high = z_low + 2.0 * rz
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        x0, x1 = _ratio_range(cam[0] - rx, cam[0] + rx, z_low, z_high)
        y0, y1 = _ratio_range(cam[1] - ry, cam[1] + ry, z_low, z_high)
    (fx, skew, cx), (fy, cy) = view.K[0], view.K[1, 1:]
    u0, u1 = fx * x0 + (cx + 0.5), fx * x1 + (cx + 0.5)
    if skew:
        u0 += skew * (y0 if skew > 0 else y1)
        u1 += skew * (y1 if skew > 0 else y0)
    c0, c1, cols = _block_range(u0, u1, view.width, view.pool)
    r0, r1, rows = _block_range(fy * y0 + (cy + 0.5), fy * y1 + (cy + 0.5), view.height,
                                view.pool)
    # Block rectangles clamped to the foreground's box: outside it the pooled
    # mask is empty, and a clamped empty rectangle counts 0.
    rows_n, cols_n = view.integral.shape
    top, left = view.block_origin
    c0 = np.clip(c0 - left, 0, cols_n - 1)
    c1 = np.clip(c1 - left, 0, cols_n - 1)
    r0 = np.clip(r0 - top, 0, rows_n - 1) * cols_n
    r1 = np.clip(r1 - top, 0, rows_n - 1) * cols_n
    flat = view.integral.reshape(-1)
    count = flat[r1 + c1] - flat[r0 + c1] - flat[r1 + c0] + flat[r0 + c0]
    return straddle | (front & cols & rows & (count > 0))


def _centre_inside(view: _View, q: np.ndarray, size: float, origin: np.ndarray) -> np.ndarray:
    """(N,) bool: does each voxel centre project in front of the camera onto a foreground pixel?

    The pixel must be one of the image's. ``q``: (3, N) fine voxel indices.
    """
    P = view.P
    hom = (size * P[:, :3]) @ q
    hom += (P[:, :3] @ (origin + 0.5 * size) + P[:, 3])[:, None]
    z = hom[2]
    front = z > 0
    z = np.where(front, z, 1.0)
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        u = hom[0] / z + 0.5
        v = hom[1] / z + 0.5
        ok = front & (u >= 0) & (u < view.width) & (v >= 0) & (v < view.height)
        index = v.astype(np.int64) * view.width + u.astype(np.int64)
    values = np.take(view.flat, np.where(ok, index, 0))
    return ok & (values != 0)


def _chunked(test, view: _View, q: np.ndarray, *args) -> np.ndarray:
    if q.shape[1] <= CHUNK:
        return test(view, q, *args)
    return np.concatenate([test(view, q[:, start:start + CHUNK], *args)
                           for start in range(0, q.shape[1], CHUNK)])


def carve(masks: Sequence[np.ndarray], cameras: Sequence[PinholeCamera], grid: VoxelGrid, *,
          pool: int = POOL, max_candidates: int = MAX_CANDIDATES) -> Hull:
    """Carve the visual hull of one frame, coarse to fine, view by view.

    Args:
        masks: per view, (H, W) silhouette (nonzero = person; uint8 or bool are
            used without copying), row-major, H x W = the camera's image size.
        cameras: per view, the calibration (same order as ``masks``).
        grid: from :func:`plan_grid` (file length unit, like the cameras' M).
        pool: max-pooling factor of the coarse tests.
        max_candidates: cap on the voxels tested at any level.

    Returns:
        the hull: exactly the fine voxels whose centres project onto foreground
        in every view.

    Raises:
        GridTooLarge: a level would test more than ``max_candidates`` voxels
            (silhouettes covering most of the box: all-foreground masks?).
    """
    if len(masks) != len(cameras):
        raise ValueError(f'{len(masks)} masks for {len(cameras)} cameras')
    views = [_prepare(mask, cam, pool) for mask, cam in zip(masks, cameras)]
    coarse = grid.side >> grid.levels
    # Voxel indices as (3, N) float64: exact integers, and the layout that makes
    # the 3 x 3 projections and the per-view compaction fast.
    q = np.indices((coarse,) * 3, dtype=np.float64).reshape(3, -1)
    children = _CHILDREN.T.astype(np.float64)
    tested = []
    for level in range(grid.levels, -1, -1):
        if level < grid.levels:
            if q.shape[1] * 8 > max_candidates:
                raise GridTooLarge(
                    f'carving would test {q.shape[1] * 8:,} voxels at '
                    f'{grid.level_size(level):.4g} units (limit {max_candidates:,}): the '
                    f'silhouettes agree on most of the box', q.shape[1] * 8.0,
                    max_candidates, 'candidates')
            q = (2.0 * q[:, :, None] + children[:, None, :]).reshape(3, -1)
        tested.append(int(q.shape[1]))
        size = grid.level_size(level)
        for view in views:
            if level > 0:
                keep = _chunked(_may_contain, view, q, size, grid.origin,
                                (size - grid.voxel_size) / 2.0)
            else:
                keep = _chunked(_centre_inside, view, q, size, grid.origin)
            keep = np.flatnonzero(keep)
            q = q.take(keep, axis=1)
            if q.shape[1] == 0:
                break
        if q.shape[1] == 0:
            tested += [0] * level
            break
    return Hull(grid=grid, indices=np.ascontiguousarray(q.T.astype(np.int32)),
                candidates=tuple(tested))


def _samples(size: int, step: int) -> tuple[int, int]:
    """Offset of the first sample pixel and the number of samples along an axis."""
    offset = (step - 1) // 2
    return offset, -(-(size - offset) // step)


def reproject(hull: Hull, cam: PinholeCamera, step: int = IOU_STEP) -> np.ndarray:
    """The hull's silhouette in one view, sampled every ``step`` pixels.

    Each surface voxel is drawn as the axis-aligned square its face would cover
    seen head-on at its depth (edge ``f * s / z`` pixels, centred on its
    projected centre): the union of these squares approximates the union of the
    projected cubes without polygon filling. Drawing is a 2-D difference array
    (four ``bincount``s and two cumulative sums) at the sampled resolution.

    Args:
        hull: the carved hull.
        cam: the view.
        step: sampling step in pixels; samples are the pixel centres
            ``(o + step * i, o + step * j)``, ``o = (step - 1) // 2``, i.e. the
            same pixels as ``mask[o::step, o::step]``.

    Returns:
        (ceil((H - o) / step), ceil((W - o) / step)) bool, True = hull.
    """
    ou, nu = _samples(cam.width, step)
    ov, nv = _samples(cam.height, step)
    out = np.zeros((nv, nu), dtype=bool)
    (top, left), drawn = _draw(hull.grid.centres(hull.surface()), hull.grid.voxel_size, cam,
                               step)
    out[top:top + drawn.shape[0], left:left + drawn.shape[1]] = drawn
    return out


def _draw(centres: np.ndarray, voxel_size: float, cam: PinholeCamera,
          step: int) -> tuple[tuple[int, int], np.ndarray]:
    """See :func:`reproject`: the drawn samples within their bounding box.

    Returns:
        (first sample row, first sample column) and the (R, C) bool samples there
        (everything outside is False); (0, 0) and a (0, 0) array if nothing is drawn.
    """
    ou, nu = _samples(cam.width, step)
    ov, nv = _samples(cam.height, step)
    empty = (0, 0), np.zeros((0, 0), dtype=bool)
    if centres.shape[0] == 0:
        return empty
    P = cam.P
    hom = P[:, :3] @ centres.T + P[:, 3:]
    z = hom[2]
    front = z > 0
    z = np.where(front, z, 1.0)
    u, v = hom[0] / z, hom[1] / z
    half_u = (0.5 * voxel_size * cam.K[0, 0]) / z
    half_v = (0.5 * voxel_size * cam.K[1, 1]) / z
    # Sample index ranges [k0, k1] x [j0, j1] each square covers, clipped.
    k0 = np.maximum(np.ceil(np.clip((u - half_u - ou) / step, -1, nu)).astype(np.int64), 0)
    k1 = np.minimum(np.floor(np.clip((u + half_u - ou) / step, -1, nu)).astype(np.int64), nu - 1)
    j0 = np.maximum(np.ceil(np.clip((v - half_v - ov) / step, -1, nv)).astype(np.int64), 0)
    j1 = np.minimum(np.floor(np.clip((v + half_v - ov) / step, -1, nv)).astype(np.int64), nv - 1)
    ok = front & (k0 <= k1) & (j0 <= j1)
    if not ok.any():
        return empty
    k0, k1, j0, j1 = k0[ok], k1[ok] + 1, j0[ok], j1[ok] + 1
    # A difference array over the squares' bounding box only: four bincounts,
    # two cumulative sums.
    top, left = int(j0.min()), int(k0.min())
    rows, cols = int(j1.max()) - top, int(k1.max()) - left
    k0, k1, j0, j1 = k0 - left, k1 - left, (j0 - top) * (cols + 1), (j1 - top) * (cols + 1)
    cells = (rows + 1) * (cols + 1)
    plus = np.bincount(np.concatenate([j0 + k0, j1 + k1]), minlength=cells)
    minus = np.bincount(np.concatenate([j0 + k1, j1 + k0]), minlength=cells)
    counts = (plus - minus).reshape(rows + 1, cols + 1)
    np.cumsum(counts, axis=0, out=counts)
    np.cumsum(counts, axis=1, out=counts)
    return (top, left), counts[:rows, :cols] > 0


@dataclass(frozen=True)
class Overlap:
    """Sampled areas of the reprojected hull and the silhouettes, per view.

    Attributes:
        intersection, silhouette, hull: (V,) int64 counts of sample pixels (see
            :func:`reproject`) in both, in the silhouette, in the reprojected hull.
        step: the sampling step, pixels.
    """

    intersection: np.ndarray
    silhouette: np.ndarray
    hull: np.ndarray
    step: int

    @property
    def iou(self) -> np.ndarray:
        """(V,) intersection over union; NaN where both are empty."""
        union = self.silhouette + self.hull - self.intersection
        with np.errstate(divide='ignore', invalid='ignore'):
            return np.where(union > 0, self.intersection / np.maximum(union, 1), np.nan)

    @property
    def coverage(self) -> np.ndarray:
        """(V,) fraction of the silhouette the reprojected hull covers (recall).

        NaN where the silhouette is empty. Near 1 for consistent views whatever the voxel
        size, since the hull's voxel centres project into every silhouette; what the hull
        cannot explain lowers it.
        """
        with np.errstate(divide='ignore', invalid='ignore'):
            return np.where(self.silhouette > 0,
                            self.intersection / np.maximum(self.silhouette, 1), np.nan)


def silhouette_overlap(hull: Hull, masks: Sequence[np.ndarray],
                       cameras: Sequence[PinholeCamera], step: int = IOU_STEP) -> Overlap:
    """Compare the reprojected hull with each view's silhouette at the sample pixels.

    The sample pixels are every ``step``-th row and column (see :func:`reproject`).
    """
    counts = np.zeros((3, len(cameras)), dtype=np.int64)
    surface = hull.grid.centres(hull.surface())
    for index, (mask, cam) in enumerate(zip(masks, cameras)):
        ou, _ = _samples(cam.width, step)
        ov, _ = _samples(cam.height, step)
        silhouette = np.asarray(mask)[ov::step, ou::step]
        (top, left), drawn = _draw(surface, hull.grid.voxel_size, cam, step)
        window = silhouette[top:top + drawn.shape[0], left:left + drawn.shape[1]]
        counts[:, index] = (np.count_nonzero(drawn & (window != 0)),
                            np.count_nonzero(silhouette), np.count_nonzero(drawn))
    return Overlap(intersection=counts[0], silhouette=counts[1], hull=counts[2], step=step)


def silhouette_iou(hull: Hull, masks: Sequence[np.ndarray], cameras: Sequence[PinholeCamera],
                   step: int = IOU_STEP) -> np.ndarray:
    """Per view, intersection over union of the reprojected hull and the silhouette.

    Both are compared at the same sample pixels (every ``step``-th row and
    column, see :func:`reproject`). At ``step`` 4 on 1004 x 1004 masks this is
    close to the full-resolution figure (``bench/geometry_bench.py`` measures the
    difference: bench/README.md) at a sixteenth of the pixels.

    Returns:
        (V,) float64 in [0, 1]; NaN where both are empty.
    """
    return silhouette_overlap(hull, masks, cameras, step).iou


def default_grid(cameras: Sequence[PinholeCamera], mesh_vertices: np.ndarray,
                 metres_per_unit: float, voxel_size_m: float = DEFAULT_VOXEL_SIZE_M, *,
                 box_scale: float = 1.0, max_voxels: int = MAX_VOXELS) -> VoxelGrid:
    """:func:`plan_grid` over :func:`hull_bounds` with the voxel size given in metres.

    Args:
        cameras: the calibrated views.
        mesh_vertices: (V, 3) rest-pose mesh, file length unit (sizes the box).
        metres_per_unit: the file's length unit in metres (e.g. 0.001 for mm).
        voxel_size_m: fine voxel edge, metres.
        box_scale: carving box half edge per mesh extent (see :func:`hull_bounds`).
        max_voxels: cap on the fine grid's voxel count (dense equivalent); see
            :func:`plan_grid`.
    """
    if not (math.isfinite(metres_per_unit) and metres_per_unit > 0):
        raise ValueError(f'metres per unit must be a positive number, not {metres_per_unit!r}')
    bounds = hull_bounds(cameras, mesh_vertices, box_scale)
    return plan_grid(bounds, voxel_size_m / metres_per_unit, max_voxels=max_voxels)
