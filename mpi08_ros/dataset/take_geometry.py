"""Geometry of a whole take: the geometry layer's array functions applied to a :class:`Take`.

:mod:`mpi08_ros.geometry` works on plain arrays and knows nothing of takes; this module,
in the layer that owns takes, hands it a take's cameras, masks and mesh:
:func:`take_cameras`, :func:`take_consistency` (what ``info`` reports),
:func:`take_rle_order` and :func:`frame_hull` (one frame's hull reprojected into every
view, as ``preview`` draws it). Units are the take's file length unit unless a name
says metres.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpi08_ros.dataset.rle import fill_mask
from mpi08_ros.dataset.take import Take
from mpi08_ros.geometry import (
    DEFAULT_VOXEL_SIZE_M,
    ConsistencyReport,
    GridTooLarge,
    Hull,
    OrderDecision,
    PinholeCamera,
    camera,
    carve,
    check_consistency,
    decide_rle_order,
    default_grid,
    reproject,
    sample_frames,
    silhouette_overlap,
)
from mpi08_ros.geometry.consistency import OrderedMaskSource

#: Samples across the smaller image side of a :class:`FrameHull`'s outlines.
OUTLINE_SAMPLES = 400


def take_cameras(take: Take) -> dict[int, PinholeCamera]:
    """The :class:`PinholeCamera` of each calibrated view of a take, by view (file length unit)."""
    return {view: camera(take.cameras[view].K, take.cameras[view].M, take.image_size(view))
            for view in take.views}


def take_masks_in_order(take: Take) -> OrderedMaskSource:
    """``masks(view, frame, order)``: the take's runs decoded in either pixel order."""
    silhouettes = take.silhouettes

    def masks(view: int, frame: int, order: str) -> np.ndarray:
        width, height = take.image_size(view)
        return fill_mask(silhouettes[view].foreground_runs(frame), height, width, order)
    return masks


def take_consistency(take: Take, num_frames: int = 5, *, check_order: bool = True,
                     **options: Any) -> ConsistencyReport:
    """Check a take's consistency on ``num_frames`` evenly spaced frames.

    This is :func:`~mpi08_ros.geometry.check_consistency` on those frames. With
    ``check_order``, the other RLE pixel order is checked too (doubles the time).
    ``options`` go to :func:`~mpi08_ros.geometry.check_consistency`.
    """
    other = None
    if check_order:
        ordered = take_masks_in_order(take)
        current = {view: take.silhouettes[view].order for view in take.views}

        def other(view: int, frame: int) -> np.ndarray:
            return ordered(view, frame, 'row' if current[view] == 'column' else 'column')
    return check_consistency(take_cameras(take), take.mask,
                             sample_frames(take.num_frames, num_frames), take.mesh.vertices,
                             take.length_unit.scale, other_order=other, **options)


def take_rle_order(take: Take, num_frames: int = 3, **options: Any) -> OrderDecision:
    """Decide a take's RLE pixel order on ``num_frames`` evenly spaced frames.

    This is :func:`~mpi08_ros.geometry.decide_rle_order` on those frames of the take, its
    runs decoded in both orders.
    """
    return decide_rle_order(take_cameras(take), take_masks_in_order(take),
                            sample_frames(take.num_frames, num_frames), take.mesh.vertices,
                            take.length_unit.scale, **options)


@dataclass(frozen=True)
class FrameHull:
    """One frame's visual hull and how it agrees with each view.

    Attributes:
        frame: the frame.
        views: the views, in take order.
        hull: the carved hull (file length unit), or None (see ``problem``).
        iou: view -> reprojection IoU at the geometry's sampling step (None: no
            hull, or neither hull nor silhouette in that view).
        outlines: view -> (rows, cols) bool, the hull reprojected at every ``step``-th
            pixel (sample (j, k) is pixel row ``offset + step * j``, column
            ``offset + step * k``, ``offset = (step - 1) // 2``), with the slits
            narrower than a voxel closed (see :func:`_close_slivers`).
        step: sampling step of ``outlines``, pixels.
        voxel_size_m: fine voxel edge, metres.
        problem: why there is no hull, in words (None if there is one).
        seconds: time the carve and the reprojections took.
    """

    frame: int
    views: tuple[int, ...]
    hull: Hull | None
    iou: dict[int, float | None]
    outlines: dict[int, np.ndarray]
    step: int
    voxel_size_m: float
    problem: str | None
    seconds: float

    @property
    def mean_iou(self) -> float | None:
        """Mean of the views' IoUs (None if there is none)."""
        values = [v for v in self.iou.values() if v is not None]
        return float(np.mean(values)) if values else None


def frame_hull(take: Take, frame: int, masks: dict[int, np.ndarray], *,
               voxel_size_m: float = DEFAULT_VOXEL_SIZE_M) -> FrameHull:
    """Carve one frame's hull and reproject it into every view.

    Args:
        take: the take (its cameras, mesh and length unit size the grid).
        frame: the frame ``masks`` are of.
        masks: view -> (H, W) uint8 silhouette of that frame.
        voxel_size_m: fine voxel edge, metres.

    Returns:
        the hull and its figures; a grid the geometry refuses (e.g. a wrong length
        unit) or a carve over its caps gives no hull and says why, so a broken take
        still gets its picture.
    """
    began = time.perf_counter()
    views = tuple(take.views)
    cams = take_cameras(take)
    width, height = take.image_size()
    step = max(1, min(width, height) // OUTLINE_SAMPLES)
    hull: Hull | None = None
    problem = None
    try:
        grid = default_grid([cams[v] for v in views], take.mesh.vertices,
                            take.length_unit.scale, voxel_size_m)
    except ValueError as error:  # GridTooLarge or a degenerate box: the geometry refuses
        problem = f'no hull: {error}'
    else:
        try:
            hull = carve([masks[v] for v in views], [cams[v] for v in views], grid)
        except GridTooLarge as error:  # masks that are mostly person
            problem = f'no hull: {error}'
    if hull is not None and hull.count == 0:
        problem = 'the hull is empty: the silhouettes and calibration share no volume'
    iou: dict[int, float | None] = {v: None for v in views}
    outlines: dict[int, np.ndarray] = {}
    if hull is not None and hull.count:
        values = silhouette_overlap(hull, [masks[v] for v in views], [cams[v] for v in views]).iou
        iou = {v: None if math.isnan(x) else float(x) for v, x in zip(views, values)}
        centre = hull.centres.mean(axis=0)
        outlines = {v: _close_slivers(reproject(hull, cams[v], step),
                                      _voxel_samples(cams[v], centre, hull.grid.voxel_size,
                                                     step)) for v in views}
    return FrameHull(frame=frame, views=views, hull=hull if hull is not None and hull.count
                     else None, iou=iou, outlines=outlines, step=step,
                     voxel_size_m=voxel_size_m, problem=problem,
                     seconds=time.perf_counter() - began)


def _voxel_samples(cam: PinholeCamera, point: np.ndarray, voxel_size: float,
                   step: int) -> float:
    """Edge of a voxel at ``point`` (file unit) seen by ``cam``, in samples of ``step``."""
    depth = float(cam.M[2, :3] @ point + cam.M[2, 3])
    return cam.K[0, 0] * voxel_size / max(depth, 1e-9) / step


def _close_slivers(outline: np.ndarray, voxel: float) -> np.ndarray:
    """``outline`` with the enclosed gaps narrower than a voxel filled.

    :func:`~mpi08_ros.geometry.reproject` draws each surface voxel as a face-on
    square, which leaves thin slits between the squares of obliquely seen
    surfaces; they are not holes of the hull but would be drawn as outlines all
    over the body. The parts of enclosed holes that hold no ``voxel``-wide
    square are filled; real holes (the gap between an arm and the body) and the
    outer boundary are kept exactly.
    """
    from scipy import ndimage

    rows, cols = np.nonzero(outline)
    if rows.size == 0:
        return outline
    top, bottom, left, right = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    box = outline[top:bottom, left:right]
    holes = ndimage.binary_fill_holes(box) & ~box
    if not holes.any():
        return outline
    side = max(2, int(round(voxel)))
    real = ndimage.binary_opening(holes, structure=np.ones((side, side), dtype=bool))
    out = outline.copy()
    out[top:bottom, left:right] |= holes & ~real
    return out
