"""``convert ROOT --all``: takes per minute and aggregate frames/s at -j 1 and -j 2.

A database of six MPI08-sized takes (4 to 8 views of 1004 x 1004 masks, 100 to
200 frames, 5 IMUs), laid out like the downloaded one, is generated once and
cached in ``bench/.cache``. Each variant is a whole process, run ``RUNS`` times,
interleaved; the table gives the median wall time with the spread (min..max),
the CPU time of the process and its workers (steadier than wall time on a shared
machine), and the peak RSS of the largest process (see ``bench/process.py``).
The baselines are what a shell loop or GNU parallel does without ``--all``: one
``convert --take`` process per take, one or two at a time.

Run: ``python bench/bench_batch.py`` (``bench_batch()`` is called by bench.py).
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.process import run_timed  # noqa: E402
from bench.take import CACHE, SIZE, VIEWS, _streams  # noqa: E402
from mpi08_ros.demo import synthetic, writers  # noqa: E402

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
RUNS = 3
#: (actor, sequence, take, views, frames): 930 frames, 5760 masks in all.
TAKES = (('ab', 'walk', '01', 8, 200), ('ab', 'walk', '02', 8, 150),
         ('br', 'jump', '01', 6, 120), ('hb', 'run', '01', 4, 200),
         ('mm', 'dance', '01', 8, 100), ('mm', 'dance', '02', 4, 160))


def bench_database() -> Path:
    """The cached database root (written on first use)."""
    root = CACHE / f'database_{len(TAKES)}takes_{SIZE}'
    if (root / '.complete').exists():
        return root
    if root.exists():
        shutil.rmtree(root)
    rig = Path(tempfile.mkdtemp(prefix='mpi08_bench_rig_'))
    # The demo actor's mesh and an 8-camera rig, shared by every take.
    synthetic.write_demo_take(rig, synthetic.DemoOptions(frames=1, views=VIEWS, width=SIZE,
                                                         height=SIZE, write_dat=False))
    shutil.copytree(rig / 'InputFiles' / 'ProjectionMatrices',
                    root / 'InputFiles' / 'ProjectionMatrices')
    streams = _streams(max(frames for *_, frames in TAKES))
    for actor, sequence, take, views, frames in TAKES:
        take_id = f'{actor}_{sequence}_{take}'
        meshes = root / 'InputFiles' / actor
        meshes.mkdir(parents=True, exist_ok=True)
        shutil.copy(rig / 'InputFiles' / 'MeshModel.dat', meshes / 'MeshModel.dat')
        silhouettes = root / actor / sequence / 'Silhouettes'
        silhouettes.mkdir(parents=True, exist_ok=True)
        for view in VIEWS[:views]:
            writers.write_silhouettes_mat(silhouettes / f'MPI_{take_id}_40_{view:02d}.mat',
                                          streams[view][:frames], SIZE, SIZE, 40.0)
        priors = root / 'MPI08_PriorFiles' / actor
        priors.mkdir(parents=True, exist_ok=True)
        orientations = synthetic.sensor_orientations(np.arange(frames) / 40.0,
                                                     [j for _, j in synthetic.SENSORS])
        for prefix, variant in (('SensorOrisTa', 'aligned'), ('SensorOrisTaSa', 'calibrated'),
                                ('SensorOrisTaSaOnlyGlobal', 'global')):
            writers.write_sensors(priors / f'{prefix}_{take_id}.dat', list(synthetic.SENSORS),
                                  orientations[variant])
    shutil.rmtree(rig)
    (root / '.complete').write_text('ok\n')
    return root


def _run(commands: list[list[str]], parallel: int) -> tuple[float, float, int]:
    """(wall s, CPU s of the processes and their workers, peak RSS MB of any) of running
    ``commands`` as whole processes, ``parallel`` at a time."""
    def one(command: list[str]) -> tuple[float, int]:
        _, peak_mb, _, cpu = run_timed(command, stdout=subprocess.DEVNULL)
        return cpu, peak_mb

    began = time.monotonic()
    with ThreadPoolExecutor(parallel) as pool:
        results = list(pool.map(one, commands))
    return (time.monotonic() - began, sum(cpu for cpu, _ in results),
            max(rss for _, rss in results))


def bench_batch() -> list[str]:
    """The table rows."""
    root = bench_database()
    take_ids = [f'{a}_{s}_{t}' for a, s, t, _, _ in TAKES]
    frames = sum(f for *_, f in TAKES)
    tmp = Path(tempfile.mkdtemp(prefix='mpi08_bench_batch_'))
    convert = [MPI08, 'convert']

    def all_takes(jobs: int):
        return [[*convert, str(root), '--all', '-o', str(tmp / f'all{jobs}'), '-j', str(jobs),
                 '--quiet', '--force']], 1

    def per_take(parallel: int):
        out = tmp / f'single{parallel}'
        out.mkdir(exist_ok=True)
        return [[*convert, str(root), '--take', take, '-o', str(out / f'{take}.mcap'), '--quiet']
                for take in take_ids], parallel

    variants = {
        'convert --all -j 1': lambda: all_takes(1),
        'convert --all -j 2': lambda: all_takes(2),
        'baseline: convert --take per take, 1 at a time': lambda: per_take(1),
        'baseline: convert --take per take, 2 at a time': lambda: per_take(2),
    }
    results: dict[str, list[tuple[float, float, int]]] = {name: [] for name in variants}
    for _ in range(RUNS):  # interleaved, so that load changes hit every variant alike
        for name, make in variants.items():
            commands, parallel = make()
            results[name].append(_run(commands, parallel))
    # The up-to-date check alone: every output exists and matches.
    skip = [_run([[*convert, str(root), '--all', '-o', str(tmp / 'all2'), '--quiet']], 1)
            for _ in range(RUNS)]
    identical = all((tmp / 'all1' / f'{t}.mcap').read_bytes() ==
                    (tmp / 'all2' / f'{t}.mcap').read_bytes() for t in take_ids)
    shutil.rmtree(tmp)

    rows = [f'5. whole database: convert ROOT --all, {len(TAKES)} takes (4-8 views of '
            f'{SIZE}x{SIZE}, 100-200 frames; {frames} frames), whole process, median of {RUNS} '
            f'(spread)']
    for name, runs in results.items():
        walls = sorted(wall for wall, _, _ in runs)
        wall = statistics.median(walls)
        cpu = statistics.median(c for _, c, _ in runs)
        rows.append(f'  {name:<48} {wall:6.2f} s ({walls[0]:.2f}..{walls[-1]:.2f})  '
                    f'{len(TAKES) / wall * 60:5.1f} takes/min  {frames / wall:5.0f} frames/s  '
                    f'CPU {cpu:5.2f} s ({frames / cpu:4.0f} frames/CPU-s)  '
                    f'peak RSS {max(r for _, _, r in runs)} MB')
    one = statistics.median(w for w, _, _ in results['convert --all -j 1'])
    two = statistics.median(w for w, _, _ in results['convert --all -j 2'])
    base = statistics.median(w for w, _, _ in results['baseline: convert --take per take, 1 at '
                                                        'a time'])
    rows.append(f'  -j 2 vs -j 1: {one / two:.2f}x; --all -j 1 vs one process per take: '
                f'{base / one:.2f}x; -j 1 and -j 2 outputs byte-identical: {identical}')
    walls = sorted(wall for wall, _, _ in skip)
    rows.append(f'  rerun, all {len(TAKES)} up to date (sha256 of every source file): '
                f'{statistics.median(walls):.2f} s ({walls[0]:.2f}..{walls[-1]:.2f})')
    return rows


if __name__ == '__main__':
    print('\n'.join(bench_batch()))
