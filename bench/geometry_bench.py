"""Geometry benchmark: visual hull + reprojection + IoU per frame, next to a naive
baseline, and the cost of the RLE pixel-order decision.

Run: ``PYTHONPATH=. .venv/bin/python bench/geometry_bench.py`` (about a minute; the
8-view 1004 x 1004 take is generated once and cached in ``bench/.cache``).

- ours: :func:`mpi08_ros.geometry.carve` (coarse to fine, early elimination) and
  :func:`mpi08_ros.geometry.silhouette_iou` at the default sampling step (4).
- naive: the same fine grid carved densely (every 2 cm voxel of the box through
  every view, vectorised numpy in slabs, no hierarchy, no early elimination),
  then the IoU at full resolution (whole images). Both give the same voxels
  (checked here).

Masks are decoded before timing (decoding is timed on its own). Prints the
median and 90th percentile over frames of the best of several passes; asserts
nothing about absolute times.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.take import bench_take  # noqa: E402
from mpi08_ros import open_take  # noqa: E402
from mpi08_ros.dataset import take_cameras, take_consistency, take_rle_order  # noqa: E402
from mpi08_ros.geometry import carve, default_grid, reproject, silhouette_iou  # noqa: E402
from mpi08_ros.geometry.hull import Hull  # noqa: E402

FRAMES = 24          # distinct poses, spread over the 160-frame motion period
PASSES = 3
NAIVE_FRAMES = 3
SLAB = 1 << 19       # voxels per slab of the naive carve (bounded memory)


def naive_carve(masks, cams, grid) -> Hull:
    """Every fine voxel through every view, no hierarchy, no early elimination."""
    side = grid.side
    total = side ** 3
    kept = []
    for start in range(0, total, SLAB):
        flat = np.arange(start, min(start + SLAB, total))
        idx = np.stack([flat // (side * side), (flat // side) % side, flat % side], axis=1)
        centres = grid.origin + (idx + 0.5) * grid.voxel_size
        keep = np.ones(len(flat), dtype=bool)
        for mask, cam in zip(masks, cams):
            hom = centres @ cam.P[:, :3].T + cam.P[:, 3]
            with np.errstate(divide='ignore', invalid='ignore'):
                u = np.floor(hom[:, 0] / hom[:, 2] + 0.5)
                v = np.floor(hom[:, 1] / hom[:, 2] + 0.5)
            ok = (hom[:, 2] > 0) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
            hit = np.zeros(len(flat), dtype=bool)
            hit[ok] = mask[v[ok].astype(np.int64), u[ok].astype(np.int64)] != 0
            keep &= hit
        kept.append(idx[keep])
    return Hull(grid=grid, indices=np.concatenate(kept).astype(np.int32), candidates=(total,))


def naive_iou(hull: Hull, masks, cams) -> np.ndarray:
    """Full resolution: the whole reprojected image against the whole mask."""
    out = []
    for mask, cam in zip(masks, cams):
        full = reproject(hull, cam, step=1)
        silhouette = mask != 0
        out.append(np.count_nonzero(full & silhouette) / np.count_nonzero(full | silhouette))
    return np.array(out)


def timed(function, *args):
    began = time.perf_counter()
    result = function(*args)
    return time.perf_counter() - began, result


def main() -> None:
    began = time.monotonic()
    print(f'machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, '
          f'Python {platform.python_version()}, numpy {np.__version__}, load average '
          f'{os.getloadavg()[0]:.2f} at start')
    take = open_take(bench_take(400))
    cams_by_view = take_cameras(take)
    cams = [cams_by_view[v] for v in take.views]
    grid = default_grid(cams, take.mesh.vertices, take.length_unit.scale)
    width, height = take.image_size()
    print(f'take: {len(take.views)} views of {width}x{height}, {take.num_frames} frames; grid '
          f'{grid.side}^3 = {grid.count / 1e6:.1f} M voxels of {grid.voxel_size:g} mm, '
          f'{grid.levels} coarser levels (coarsest {grid.side >> grid.levels}^3)')

    frames = [int(f) for f in np.linspace(0, 159, FRAMES)]
    decode_began = time.perf_counter()
    masks = {f: [take.mask(v, f) for v in take.views] for f in frames}
    decode_ms = (time.perf_counter() - decode_began) / (len(frames) * len(take.views)) * 1e3

    # ours: best of PASSES per frame, then median / p90 over frames
    best = {f: float('inf') for f in frames}
    carve_best = dict(best)
    results = {}
    for _ in range(PASSES):
        for f in frames:
            t_carve, hull = timed(carve, masks[f], cams, grid)
            t_iou, iou = timed(silhouette_iou, hull, masks[f], cams)
            best[f] = min(best[f], t_carve + t_iou)
            carve_best[f] = min(carve_best[f], t_carve)
            results[f] = (hull, iou)
    ours = sorted(best.values())
    median = statistics.median(ours) * 1e3
    p90 = ours[int(0.9 * (len(ours) - 1))] * 1e3
    print(f'ours:  carve + reprojection + IoU (step 4): median {median:.1f} ms/frame, p90 '
          f'{p90:.1f} ms (carve alone: median {statistics.median(carve_best.values()) * 1e3:.1f}'
          f' ms); {statistics.mean(len(h[0].indices) for h in results.values()):.0f} voxels '
          f'kept, {statistics.mean(sum(h[0].candidates) for h in results.values()):.0f} tested '
          f'per frame')

    # naive baseline on a few frames (seconds each)
    naive_times = []
    for f in frames[:NAIVE_FRAMES]:
        t_carve, hull = timed(naive_carve, masks[f], cams, grid)
        t_iou, iou_full = timed(naive_iou, hull, masks[f], cams)
        naive_times.append(t_carve + t_iou)
        same = {tuple(i) for i in hull.indices} == {tuple(i) for i in results[f][0].indices}
        assert same, f'frame {f}: ours and the naive carve differ'
    naive = statistics.median(naive_times) * 1e3
    print(f'naive: dense 2 cm carve of the whole box, no early elimination, full-resolution '
          f'IoU: median {naive:.0f} ms/frame ({NAIVE_FRAMES} frames; same voxels as ours) -> '
          f'ours is {naive / median:.0f}x faster')

    # accuracy of the sampled IoU against full resolution (same drawing)
    errors, ious = [], []
    for f in frames:
        hull, iou = results[f]
        full = silhouette_iou(hull, masks[f], cams, step=1)
        errors.append(np.max(np.abs(iou - full)))
        ious.append(iou)
    ious_arr = np.array(ious)
    print(f'IoU at step 4 vs full resolution: max |difference| {max(errors):.4f} over '
          f'{len(frames)} frames x {len(cams)} views; per-view mean IoU '
          f'{np.round(ious_arr.mean(axis=0), 3).tolist()}')

    # the RLE order decision (decoding both orders included)
    for count in (1, 3, 5):
        seconds = []
        for _ in range(PASSES):
            decision = take_rle_order(take, num_frames=count)
            seconds.append(decision.seconds)
        print(f'order decision, {count} frame(s): median {statistics.median(seconds) * 1e3:.0f} '
              f'ms -> {decision.order} ({decision.reason})')
    report_time, report = timed(take_consistency, take)
    print(f'consistency report, 5 frames with the other-order check: {report_time * 1e3:.0f} ms, '
          f'verdict {report.verdict}, mean IoU {report.iou_mean:.3f}')
    print(f'mask decoding (not in the times above): {decode_ms:.2f} ms per mask')
    print(f'(benchmark took {time.monotonic() - began:.0f} s)')


if __name__ == '__main__':
    main()
