"""The benchmark take: MPI08-sized (8 views of 1004 x 1004 masks, 5 IMUs), cached.

Silhouettes are the demo actor's projected mesh (a person-sized region, several
hundred runs per frame). The motion repeats every 160 frames (4 s), so 160
frames are rendered and repeated to any length.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from mpi08_ros.demo import synthetic, writers

CACHE = Path(__file__).resolve().parent / '.cache'
VIEWS = tuple(range(8))
SIZE = 1004
PERIOD = 160


def bench_take(frames: int) -> Path:
    """A cached take of ``frames`` frames (written on first use)."""
    root = CACHE / f'take_8x{SIZE}_{frames}'
    if (root / '.complete').exists():
        return root
    if root.exists():
        shutil.rmtree(root)
    options = synthetic.DemoOptions(frames=1, views=VIEWS, width=SIZE, height=SIZE,
                                    write_dat=False)
    synthetic.write_demo_take(root, options)  # mesh, cameras, layout
    streams_by_view = _streams(frames)
    for view in VIEWS:
        writers.write_silhouettes_mat(
            root / 'Silhouettes' / f'MPI_{options.take_id}_40_{view:02d}.mat',
            streams_by_view[view], SIZE, SIZE, 40.0)
    times = np.arange(frames) / 40.0
    orientations = synthetic.sensor_orientations(times, [j for _, j in synthetic.SENSORS])
    for prefix, variant in (('SensorOrisTa', 'aligned'), ('SensorOrisTaSa', 'calibrated'),
                            ('SensorOrisTaSaOnlyGlobal', 'global')):
        writers.write_sensors(root / 'PriorFiles' / f'{prefix}_{options.take_id}.dat',
                              list(synthetic.SENSORS), orientations[variant])
    (root / '.complete').write_text('ok\n')
    return root


def _streams(frames: int) -> dict[int, list[np.ndarray]]:
    cache = CACHE / f'streams_8x{SIZE}_{PERIOD}.npz'
    if cache.exists():
        loaded = np.load(cache)
        unique = {view: [loaded[f'{view}_{k}'] for k in range(PERIOD)] for view in VIEWS}
    else:
        body = synthetic.build_humanoid()
        unique = {view: [] for view in VIEWS}
        for k in range(PERIOD):
            vertices = synthetic.posed_vertices(body, synthetic.pose(k / 40.0))
            for index, view in enumerate(VIEWS):
                K, M = synthetic.camera_matrices(index, len(VIEWS), SIZE, SIZE)
                P = np.hstack([K, np.zeros((3, 1))]) @ M
                mask = synthetic.render_silhouette(body, vertices, P, SIZE, SIZE)
                unique[view].append(writers.rle.encode(mask, 'A', 'column'))
        CACHE.mkdir(parents=True, exist_ok=True)
        np.savez(cache, **{f'{view}_{k}': unique[view][k] for view in VIEWS
                           for k in range(PERIOD)})
    return {view: [unique[view][k % PERIOD] for k in range(frames)] for view in VIEWS}


if __name__ == '__main__':
    import sys

    print(bench_take(int(sys.argv[1]) if len(sys.argv) > 1 else 400))
