"""Silhouette consistency checks and the RLE pixel-order decision for a take.

Do a take's silhouettes, calibration and mesh agree? And in which pixel order are its
silhouettes run-length encoded?

:func:`check_consistency` carves the visual hull of a few frames (see
:mod:`.hull`), reprojects it into every view and reports the per-view IoU with
the silhouettes, plus where the rest-pose mesh projects; problems come back as
warnings that name their likely causes in words. :func:`decide_rle_order` runs
the same check with the silhouettes decoded column- and row-major and picks the
clearly better order. Both work on plain arrays and callables; the ``take_*``
functions are duck-typed conveniences over a :class:`mpi08_ros.dataset.Take`.

Thresholds, set from measurements on the synthetic takes (the figures are in
bench/README.md): a consistent take reaches a high per-view IoU and a coverage (the
fraction of the silhouette the hull explains) near 1. A wrong pixel order scrambles
non-square silhouettes and a wrong length unit leaves no hull at all: both fall below
:data:`IOU_WARN`. Two errors stay above it: a wrong order on square images only
transposes the silhouettes, and a ring of cameras sees a transposed upright person
nearly consistently; two swapped cameras show the person from other sides. The first
is caught by comparing with the other order, the second by coverage (below
:data:`COVERAGE_WARN`). The measurements come from clean synthetic silhouettes; real
ones will score lower.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from mpi08_ros.geometry.hull import (
    DEFAULT_VOXEL_SIZE_M,
    IOU_STEP,
    MAX_CANDIDATES,
    MAX_VOXELS,
    Bounds,
    GridTooLarge,
    VoxelGrid,
    carve,
    hull_bounds,
    plan_grid,
    silhouette_overlap,
)
from mpi08_ros.geometry.projection import PinholeCamera, project

#: A view whose mean IoU is below this is reported as inconsistent.
IOU_WARN = 0.5
#: A view whose silhouettes the hull covers less than this (mean) is reported.
#: Consistent views are covered nearly fully whatever the voxel size, since the
#: hull's voxel centres project into every silhouette; a swapped calibration is
#: covered clearly less, which IoU would not flag (figures: bench/README.md).
COVERAGE_WARN = 0.9
#: A view where less than this fraction of the rest-pose mesh projects into the
#: image is reported.
MESH_INSIDE_WARN = 0.5
#: Order decision: the winner needs a mean IoU of at least ORDER_MIN_IOU, a mean
#: coverage of COVERAGE_WARN, and ORDER_MARGIN more IoU than the loser. Measured
#: with 3-8 views, the right order led by 0.11-0.84 (least: the default demo
#: take, 4 views of 1004 x 1004, 0.90 vs 0.79, where a lead of 0.2 would leave it
#: undecided), while a correct take's mean IoU varies by ~0.01 between frames:
#: 0.05 is half the smallest lead and 5x the noise.
ORDER_MIN_IOU = 0.5
ORDER_MARGIN = 0.05
#: Fewer views than this constrain the hull too little to judge (with 2 views the
#: wrong order was measured to *win* by 0.08 IoU): the order is left undecided
#: and the consistency verdict is ``inconclusive``.
MIN_VIEWS = 3
#: The RLE pixel orders (as :mod:`mpi08_ros.dataset.rle` names them).
ORDERS = ('column', 'row')
#: Plausible size of a person (largest mesh extent), metres.
PERSON_EXTENT_M = (1.0, 2.5)
#: Plausible median distance of the cameras from their common view centre, in
#: mesh extents (MPI08: ~2; a studio is 1-10 person heights across).
CAMERA_DISTANCE_EXTENTS = (0.3, 30.0)

MaskSource = Callable[[int, int], np.ndarray]
OrderedMaskSource = Callable[[int, int, str], np.ndarray]


def _clean(value: float) -> float | None:
    """JSON-friendly float: NaN becomes None."""
    return None if value is None or math.isnan(value) else float(value)


@dataclass
class ViewConsistency:
    """One view's figures.

    Attributes:
        view: the view number.
        iou_mean: mean IoU of the reprojected hull and the silhouette over the
            frames where either is non-empty (None: none was).
        iou_per_frame: per checked frame (None where both were empty).
        coverage_mean: mean fraction of the silhouette that the reprojected hull
            covers (near 1 when consistent, whatever the voxel size).
        mesh_in_front: fraction of rest-pose mesh vertices in front of the camera.
        mesh_in_image: fraction in front of the camera and inside the image.
        foreground: mean fraction of the silhouette's pixels that are person.
    """

    view: int
    iou_mean: float | None
    iou_per_frame: list[float | None]
    coverage_mean: float | None
    mesh_in_front: float
    mesh_in_image: float
    foreground: float


@dataclass
class ConsistencyReport:
    """The consistency check of one take (or one decoding of it).

    Attributes:
        verdict: ``consistent``, ``inconsistent``, ``inconclusive`` (fewer than
            :data:`MIN_VIEWS` views and nothing wrong found) or ``failed`` (no hull
            could be carved: see ``warnings``).
        frames: the frames checked.
        views: per-view figures, in view order.
        iou_mean: mean of the views' mean IoUs (None if there is none).
        voxel_size: fine voxel edge, file length unit.
        voxel_size_m: the same in metres.
        metres_per_unit: the length unit the check assumed.
        box_centre: (3,) centre of the carved cube, file length unit.
        box_half_size: its half edge, file length unit.
        hull_voxels: kept voxels per frame.
        other_order_iou_mean: the same with the silhouettes decoded in the other
            RLE pixel order, if that was checked.
        warnings: problems, each naming its likely causes.
        seconds: time the check took.
    """

    verdict: str
    frames: list[int]
    views: list[ViewConsistency]
    iou_mean: float | None
    voxel_size: float
    voxel_size_m: float
    metres_per_unit: float
    box_centre: list[float]
    box_half_size: float
    hull_voxels: list[int] = field(default_factory=list)
    other_order_iou_mean: float | None = None
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True if the verdict is ``consistent``."""
        return self.verdict == 'consistent'

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable data (NaN already None)."""
        return asdict(self)


def sample_frames(num_frames: int, count: int) -> list[int]:
    """``count`` evenly spaced frame indices over ``0..num_frames-1``.

    The first and last frames are included; there are fewer if the take is shorter.
    """
    if num_frames <= 0 or count <= 0:
        return []
    return sorted({int(round(x)) for x in np.linspace(0, num_frames - 1, min(count, num_frames))})


def mesh_projection(vertices: np.ndarray, cam: PinholeCamera) -> tuple[float, float]:
    """(fraction in front of the camera, fraction in front and inside the image) of points.

    The points are (V, 3) world points, file length unit.
    """
    if len(vertices) == 0:
        return 0.0, 0.0
    seen = project(vertices, cam.K, cam.M, cam.size)
    return float(np.mean(seen.depth > 0)), float(np.mean(seen.inside))


def _length_unit_hints(cameras: Sequence[PinholeCamera], centre: np.ndarray, extent: float,
                       scale: float) -> list[str]:
    """Warnings when the mesh is not person-sized or the cameras are implausibly near or far.

    Camera distances are counted in mesh sizes; both hints point to calibration and mesh
    in different units.
    """
    hints = []
    low, high = PERSON_EXTENT_M
    if not low <= extent * scale <= high:
        hints.append(f'the mesh is {extent * scale:.4g} m across at {scale:g} m per file unit, '
                     f'not a person\'s {low:g}-{high:g} m: likely a wrong length unit')
    if extent > 0:
        distance = float(np.median([np.linalg.norm(c.centre - centre) for c in cameras]))
        ratio = distance / extent
        near, far = CAMERA_DISTANCE_EXTENTS
        if not near <= ratio <= far:
            hints.append(f'the cameras are {ratio:.3g} mesh sizes from their common view centre '
                         f'(expected {near:g}-{far:g}): the calibration (proj??.dat translation) '
                         f'and the mesh are likely in different length units')
    return hints


def _diagnose(views: list[ViewConsistency], unit_hints: list[str], checked: bool) -> list[str]:
    """Warnings naming likely causes, from the per-view figures.

    ``checked`` means a hull was carved, so the IoUs mean something.
    """
    out = list(unit_hints)
    low = [v for v in views if v.iou_mean is not None and v.iou_mean < IOU_WARN]
    empty = [v.view for v in views if v.iou_mean is None]
    if empty and checked:
        out.append(f'views {empty}: neither the silhouettes nor the hull hold a person in the '
                   f'checked frames: likely the RLE layout, or a calibration that misses '
                   f'the person')
    if low:
        figures = ', '.join(f'{v.view}: {v.iou_mean:.2f}' for v in low)
        if len(low) == len(views):
            out.append(f'the silhouettes disagree with the calibration in every view (IoU '
                       f'{figures}; < {IOU_WARN:g}): likely causes: the RLE pixel order '
                       f'(rle_order column vs row), the RLE layout (rle_layout), the length '
                       f'unit (mesh vs calibration), or the calibration')
        else:
            out.append(f'views {[v.view for v in low]} disagree with the others (IoU {figures}; '
                       f'< {IOU_WARN:g}): likely a wrong or swapped calibration '
                       f'(proj??.dat) of those views, or their silhouette files')
    unexplained = [(v.view, v.coverage_mean) for v in views if v not in low
                   and v.coverage_mean is not None and v.coverage_mean < COVERAGE_WARN]
    if unexplained:
        figures = ', '.join(f'{view}: {100 * value:.0f}%' for view, value in unexplained)
        out.append(f'views {[view for view, _ in unexplained]}: the hull explains only part of '
                   f'their silhouettes ({figures}; consistent views: > '
                   f'{100 * COVERAGE_WARN:.0f}%), so the views disagree: likely a wrong or '
                   f'swapped calibration (proj??.dat), or the RLE pixel order or layout')
    full = [v for v in views if v.foreground > 0.5]
    if full:
        figures = ', '.join(f'{v.view}: {100 * v.foreground:.0f}%' for v in full)
        out.append(f'views {[v.view for v in full]}: most silhouette pixels are person '
                   f'({figures}): likely a wrong RLE layout (rle_layout)')
    outside = [v for v in views if v.mesh_in_image < MESH_INSIDE_WARN]
    if outside:
        figures = ', '.join(f'{v.view}: {100 * v.mesh_in_image:.0f}% ({100 * v.mesh_in_front:.0f}%)'
                            for v in outside)
        out.append(f'views {[v.view for v in outside]}: the rest-pose mesh projects mostly '
                   f'outside the image (inside the image, and in front of the camera: '
                   f'{figures}): likely the length unit or the calibration')
    return out


@dataclass
class _Figures:
    """Per (frame, view) figures of one mask source: (F, V) arrays over the frames evaluated.

    ``foreground`` also covers the frame whose carving was refused.
    """

    iou: np.ndarray
    coverage: np.ndarray
    foreground: np.ndarray
    hull_voxels: list[int]
    failure: str | None = None


def _evaluate(cams: Sequence[PinholeCamera], views: Sequence[int], masks: MaskSource,
              frames: Sequence[int], grid: VoxelGrid, step: int,
              max_candidates: int = MAX_CANDIDATES) -> _Figures:
    """Carve and compare every frame; stops at a frame whose carving is refused."""
    shape = (len(frames), len(views))
    out = _Figures(np.full(shape, np.nan), np.full(shape, np.nan), np.zeros(shape), [])
    for row, frame in enumerate(frames):
        frame_masks = [masks(view, frame) for view in views]
        out.foreground[row] = [np.count_nonzero(m[::step, ::step]) / max(m[::step, ::step].size, 1)
                               for m in frame_masks]
        try:
            hull = carve(frame_masks, cams, grid, max_candidates=max_candidates)
        except GridTooLarge as error:
            out.failure = f'frame {frame}: {error}'
            # Keep the rows of the frames looked at (this one's masks included).
            out.iou, out.coverage = out.iou[:row], out.coverage[:row]
            out.foreground = out.foreground[:row + 1]
            break
        out.hull_voxels.append(hull.count)
        overlap = silhouette_overlap(hull, frame_masks, cams, step)
        out.iou[row], out.coverage[row] = overlap.iou, overlap.coverage
    return out


def _nanmean(values: np.ndarray) -> float | None:
    finite = values[~np.isnan(values)]
    return float(finite.mean()) if finite.size else None


def _clearly_better(winner: tuple[float | None, float | None], loser: float | None,
                    min_iou: float, margin: float) -> bool:
    """The order-decision rule: is the winner consistent and ahead by ``margin`` IoU?

    It takes (mean IoU, mean coverage) of the winner and the loser's mean IoU. The winner
    must be consistent (IoU >= min_iou, coverage >= :data:`COVERAGE_WARN`) and lead by
    ``margin`` IoU.
    """
    iou, coverage = winner
    return (iou is not None and coverage is not None and iou >= min_iou
            and coverage >= COVERAGE_WARN and iou >= (loser or 0.0) + margin)


def _plan(cams: Sequence[PinholeCamera], vertices: np.ndarray, metres_per_unit: float,
          voxel_size_m: float, box_scale: float,
          max_voxels: int) -> tuple[Bounds, VoxelGrid | None, list[str], str | None]:
    """Bounds, grid (None if refused), length-unit hints and the refusal in words."""
    if not (math.isfinite(metres_per_unit) and metres_per_unit > 0):
        raise ValueError(f'metres per unit must be a positive number, not {metres_per_unit!r}')
    bounds = hull_bounds(cams, vertices, box_scale)
    hints = _length_unit_hints(cams, bounds.centre, bounds.mesh_extent, metres_per_unit)
    voxel_size = voxel_size_m / metres_per_unit
    try:
        return bounds, plan_grid(bounds, voxel_size, max_voxels=max_voxels), hints, None
    except (GridTooLarge, ValueError) as error:
        cause = 'the length unit' if hints else 'a voxel size too small for the box'
        return bounds, None, hints, (
            f'check failed: {error}; the voxel size is {voxel_size_m:g} m = {voxel_size:.4g} '
            f'file units at {metres_per_unit:g} m per unit and the mesh is '
            f'{bounds.mesh_extent:.4g} units across: likely cause: {cause}')


def check_consistency(cameras: Mapping[int, PinholeCamera], masks: MaskSource,
                      frames: Sequence[int], mesh_vertices: np.ndarray, metres_per_unit: float,
                      *, other_order: MaskSource | None = None,
                      voxel_size_m: float = DEFAULT_VOXEL_SIZE_M, step: int = IOU_STEP,
                      box_scale: float = 1.0, max_voxels: int = MAX_VOXELS,
                      max_candidates: int = MAX_CANDIDATES) -> ConsistencyReport:
    """Carve, reproject and compare on some frames; report per view.

    Args:
        cameras: view -> calibration (file length unit).
        masks: ``masks(view, frame)`` -> (H, W) silhouette, nonzero = person.
        frames: frames to check.
        mesh_vertices: (V, 3) rest-pose mesh, file length unit (sizes the box
            and is projected into every view).
        metres_per_unit: the file's length unit in metres (0.001 for mm).
        other_order: optional, the same silhouettes decoded in the other RLE
            pixel order; if they agree clearly better (the rule of
            :func:`decide_rle_order`), that is a warning. Needed for square
            images: there a wrong order transposes the silhouettes, and a ring
            of cameras sees transposed upright people nearly consistently, above
            :data:`IOU_WARN` (figures: bench/README.md).
        voxel_size_m: fine voxel edge, metres.
        step: IoU sampling step, pixels (see :func:`.hull.silhouette_iou`).
        box_scale: carving box half edge per mesh extent.
        max_voxels: cap on the fine grid (dense equivalent).
        max_candidates: cap on the voxels tested at any level of a carve.

    Returns:
        the report; a grid or a level that would exceed its cap is not allocated
        but reported as verdict ``failed`` with the likely cause.
    """
    began = time.perf_counter()
    views = sorted(cameras)
    cams = [cameras[v] for v in views]
    vertices = np.asarray(mesh_vertices, dtype=np.float64).reshape(-1, 3)
    frames = list(frames)
    bounds, grid, hints, refusal = _plan(cams, vertices, metres_per_unit, voxel_size_m,
                                         box_scale, max_voxels)
    mesh_seen = [mesh_projection(vertices, c) for c in cams]
    report = ConsistencyReport(
        verdict='failed', frames=[], views=[], iou_mean=None,
        voxel_size=voxel_size_m / metres_per_unit, voxel_size_m=voxel_size_m,
        metres_per_unit=metres_per_unit, box_centre=[float(x) for x in bounds.centre],
        box_half_size=bounds.half_size)
    if grid is None:
        figures = _Figures(*(np.zeros((0, len(views))),) * 3, [])
    else:
        figures = _evaluate(cams, views, masks, frames, grid, step, max_candidates)
    done = len(figures.hull_voxels)
    report.frames = frames[:done]
    report.hull_voxels = figures.hull_voxels
    for k, view in enumerate(views):
        report.views.append(ViewConsistency(
            view=view, iou_mean=_nanmean(figures.iou[:done, k]),
            iou_per_frame=[_clean(x) for x in figures.iou[:done, k]],
            coverage_mean=_nanmean(figures.coverage[:done, k]),
            mesh_in_front=mesh_seen[k][0], mesh_in_image=mesh_seen[k][1],
            foreground=float(np.mean(figures.foreground[:, k])) if figures.foreground.size
            else 0.0))
    means = [v.iou_mean for v in report.views if v.iou_mean is not None]
    report.iou_mean = float(np.mean(means)) if means else None
    warnings = [refusal] if refusal else []
    if figures.failure:
        warnings.append(f'check failed at {figures.failure}: likely the RLE layout or pixel '
                        f'order (masks nearly all person)')
    warnings += _diagnose(report.views, hints, checked=grid is not None)
    if (other_order is not None and grid is not None and not figures.failure
            and len(views) >= MIN_VIEWS):
        other = _evaluate(cams, views, other_order, report.frames, grid, step, max_candidates)
        report.other_order_iou_mean = _nanmean(other.iou)
        if not other.failure and _clearly_better(
                (report.other_order_iou_mean, _nanmean(other.coverage)), _nanmean(figures.iou),
                ORDER_MIN_IOU, ORDER_MARGIN):
            warnings.append(f'the silhouettes agree clearly better decoded in the other RLE '
                            f'pixel order (mean IoU {report.other_order_iou_mean:.2f} vs '
                            f'{report.iou_mean or 0.0:.2f}): likely a wrong pixel order '
                            f'(rle_order)')
    report.warnings = warnings
    if grid is None or figures.failure:
        report.verdict = 'failed'
    elif warnings:
        report.verdict = 'inconsistent'
    elif len(views) < MIN_VIEWS:
        report.verdict = 'inconclusive'
        report.warnings.append(f'only {len(views)} views: the hull is too loosely constrained '
                               f'to show disagreement ({MIN_VIEWS} or more are needed)')
    else:
        report.verdict = 'consistent'
    report.seconds = time.perf_counter() - began
    return report


@dataclass
class OrderDecision:
    """Which pixel order the silhouettes' runs are in.

    Attributes:
        order: ``column``, ``row``, or None when neither is clearly better (the
            caller then uses ``column`` and warns).
        iou: order -> mean IoU over views and sample frames (None: no person, or
            no hull could be carved).
        coverage: order -> mean fraction of the silhouettes the hull explains.
        frames: the sample frames.
        reason: the decision in words.
        min_iou, margin: the rule applied.
        seconds: time the decision took (decoding included).
    """

    order: str | None
    iou: dict[str, float | None]
    coverage: dict[str, float | None]
    frames: list[int]
    reason: str
    min_iou: float = ORDER_MIN_IOU
    margin: float = ORDER_MARGIN
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable data."""
        return asdict(self)


def _in_order(masks: OrderedMaskSource, order: str, view: int, frame: int) -> np.ndarray:
    return masks(view, frame, order)


def decide_rle_order(cameras: Mapping[int, PinholeCamera], masks: OrderedMaskSource,
                     frames: Sequence[int], mesh_vertices: np.ndarray, metres_per_unit: float,
                     *, voxel_size_m: float = DEFAULT_VOXEL_SIZE_M, step: int = IOU_STEP,
                     min_iou: float = ORDER_MIN_IOU, margin: float = ORDER_MARGIN,
                     max_voxels: int = MAX_VOXELS) -> OrderDecision:
    """Pick the RLE pixel order under which silhouettes and calibration agree.

    Carves and compares the sample frames with the masks decoded in each order
    (same grid, same frames). The winner must be consistent (mean IoU >=
    ``min_iou``, mean coverage >= :data:`COVERAGE_WARN`) and beat the other
    order by ``margin`` IoU (see :data:`ORDER_MARGIN` for the measurements behind
    the defaults); otherwise the decision is None: nothing agrees (a wrong
    length unit or calibration breaks both orders), both agree equally (a
    silhouette symmetric about the image diagonal), or there are fewer than
    :data:`MIN_VIEWS` views.

    Args:
        cameras: view -> calibration (file length unit).
        masks: ``masks(view, frame, order)`` -> (H, W) silhouette decoded in
            ``order`` (``column`` or ``row``), nonzero = person.
        frames: the sample frames.
        mesh_vertices: (V, 3) rest-pose mesh, file length unit (sizes the box).
        metres_per_unit: the file's length unit in metres.
        voxel_size_m: fine voxel edge, metres (as for :func:`check_consistency`).
        step: IoU sampling step, pixels (as for :func:`check_consistency`).
        min_iou: the rule: the least mean IoU of the winning order.
        margin: the rule: the least IoU lead of the winning order over the other.
        max_voxels: cap on the fine grid, dense equivalent (as for
            :func:`check_consistency`).
    """
    began = time.perf_counter()
    views = sorted(cameras)
    cams = [cameras[v] for v in views]
    vertices = np.asarray(mesh_vertices, dtype=np.float64).reshape(-1, 3)
    frames = list(frames)
    _, grid, _, refusal = _plan(cams, vertices, metres_per_unit, voxel_size_m, 1.0, max_voxels)
    iou: dict[str, float | None] = {}
    coverage: dict[str, float | None] = {}
    notes = [refusal] if refusal else []
    if len(views) < MIN_VIEWS:
        grid = None
        notes.append(f'only {len(views)} views: {MIN_VIEWS} or more are needed to tell the '
                     f'orders apart')
    for order in ORDERS:
        if grid is None:
            iou[order] = coverage[order] = None
            continue
        figures = _evaluate(cams, views, functools.partial(_in_order, masks, order), frames,
                            grid, step)
        if figures.failure:
            notes.append(f'{order}: {figures.failure}')
            iou[order] = coverage[order] = None
        else:
            iou[order], coverage[order] = _nanmean(figures.iou), _nanmean(figures.coverage)
    text = ', '.join(f'{order} {"-" if iou[order] is None else format(iou[order], ".2f")}'
                     for order in ORDERS)
    chosen: str | None = None
    for order, other in (('column', 'row'), ('row', 'column')):
        if _clearly_better((iou[order], coverage[order]), iou[other], min_iou, margin):
            chosen = order
    rule = (f'IoU >= {min_iou:g}, coverage >= {COVERAGE_WARN:g} and an IoU lead of '
            f'>= {margin:g}')
    if chosen:
        reason = f'{chosen}-major: mean silhouette IoU {text} (the rule: {rule})'
    else:
        reason = f'undecided: mean silhouette IoU {text}; neither order reaches {rule}'
    if notes:
        reason += ' (' + '; '.join(notes) + ')'
    return OrderDecision(order=chosen, iou=iou, coverage=coverage, frames=frames, reason=reason,
                         min_iou=min_iou, margin=margin, seconds=time.perf_counter() - began)
