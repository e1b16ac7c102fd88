"""``make bench``: decode, convert, live playback and memory, side by side with baselines.

Prints the machine, library versions and a table; asserts nothing about absolute
times. The take (8 views of 1004 x 1004 masks, 5 IMUs) is generated once and
cached in ``bench/.cache``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.live import CPU_LINE, Run, play  # noqa: E402
from bench.naive_convert import naive_mask  # noqa: E402
from bench.process import run_timed  # noqa: E402
from bench.take import bench_take  # noqa: E402

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
FPS = 40.0
RUNS = 3


def machine() -> list[str]:
    model = 'unknown'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    from importlib.metadata import version

    import mcap
    import rclpy  # noqa: F401

    return [f'machine: {os.cpu_count()} cores, {model}, Python {platform.python_version()}',
            f'versions: rclpy {version("rclpy")}, numpy {np.__version__}, mcap '
            f'{getattr(mcap, "__version__", version("mcap"))}, zstandard {version("zstandard")}']


# --- 1. RLE decode ----------------------------------------------------------------------

def bench_decode(take_dir: Path) -> list[str]:
    from mpi08_ros import open_take
    from mpi08_ros.dataset import rle

    take = open_take(take_dir)
    height, width = 1004, 1004
    cases = [(take.silhouettes[v], i) for v in take.views for i in range(0, 160, 2)]
    streams = [(np.asarray(s.stream(i), dtype=np.int64), s.layouts[i]) for s, i in cases]
    out = np.zeros((height, width), np.uint8)

    def ours():
        for stream, layout in streams:
            rle.decode(stream, layout, height, width, 'column', out)

    def naive():
        for stream, _ in streams:
            naive_mask(stream, height, width)

    for stream, layout in streams[:5]:  # same pixels
        assert np.array_equal(rle.decode(stream, layout, height, width), naive_mask(
            stream, height, width))
    rows = []
    results = {}
    for name, function in (('ours (runs straight to row-major)', ours),
                           ('naive (np.repeat + transpose)', naive)):
        function()
        times = []
        for _ in range(RUNS):
            began = time.perf_counter()
            function()
            times.append(time.perf_counter() - began)
        seconds = statistics.median(times)
        masks_per_s = len(streams) / seconds
        results[name] = masks_per_s
        rows.append(f'  {name:<36} {masks_per_s:>9.0f} masks/s  '
                    f'{masks_per_s * height * width / 1e6:>8.0f} MB/s')
    ratio = results['ours (runs straight to row-major)'] / results['naive (np.repeat + transpose)']
    runs = np.mean([len(s) for s, _ in streams])
    return [f'1. RLE decode, 1004x1004 masks ({runs:.0f} runs per mask on average)'] + rows + [
        f'  ours / naive: {ratio:.1f}x']


# --- 2. convert -------------------------------------------------------------------------

def bench_zstd(take_dir: Path) -> list[str]:
    import zstandard

    from mpi08_ros import open_take

    take = open_take(take_dir)
    chunk = b''.join(take.mask(v, i).tobytes() for v in (0, 1) for i in (0, 40))
    rows = ['   zstd level by measurement (4 MB chunk of masks):']
    for level in (-5, -1, 1, 3):
        compressor = zstandard.ZstdCompressor(level=level)
        compressor.compress(chunk)
        began = time.perf_counter()
        for _ in range(20):
            size = len(compressor.compress(chunk))
        ms_per_mb = (time.perf_counter() - began) / 20 / 4 * 1e3
        rows.append(f'     level {level:>2}: {ms_per_mb:.3f} ms/MB, {size} bytes')
    return rows


#: Issue 11's goals for convert (8 views of 1004 x 1004, zstd, default options).
GOAL_WHOLE_400 = 12.0   # x real time, whole process, 10 s (400-frame) take
GOAL_MARGINAL = 20.0    # x real time, frames beyond the fixed cost


def bench_convert(take_400: Path, take_2000: Path) -> tuple[list[str], dict]:
    tmp = Path(tempfile.mkdtemp(prefix='mpi08_bench_'))
    figures = {}
    rows = ['2. offline convert, 8 views x 1004x1004, whole process, median of '
            f'{RUNS} (runs interleaved)']
    cases = [
        ('naive baseline (400 frames)', take_400, 400,
         lambda out: [sys.executable, str(ROOT / 'bench' / 'naive_convert.py'), str(take_400),
                      str(out)]),
        ('ours, zstd (400 frames)', take_400, 400,
         lambda out: [MPI08, 'convert', str(take_400), '-o', str(out), '--quiet']),
        ('ours, zstd (2000 frames)', take_2000, 2000,
         lambda out: [MPI08, 'convert', str(take_2000), '-o', str(out), '--quiet']),
        ('ours, lz4 (400 frames)', take_400, 400,
         lambda out: [MPI08, 'convert', str(take_400), '-o', str(out), '--quiet',
                      '--compression', 'lz4']),
    ]
    timings: dict[str, list[tuple[float, int, float]]] = {name: [] for name, *_ in cases}
    sizes = {}
    for _ in range(RUNS):  # interleaved: a burst of load on a shared machine hits all cases
        for name, _, _frames, command in cases:
            out = tmp / 'out.mcap'
            seconds, peak, _, cpu = run_timed(command(out))
            timings[name].append((seconds, peak, cpu))
            sizes[name] = out.stat().st_size
            out.unlink()
    for name, _, frames, _ in cases:
        runs = timings[name]
        seconds = statistics.median(t for t, _, _ in runs)
        spread = max(t for t, _, _ in runs) - min(t for t, _, _ in runs)
        fps = frames / seconds
        peak = max(p for _, p, _ in runs)
        cpu = statistics.median(c for _, _, c in runs)
        figures[name] = {'seconds': seconds, 'fps': fps, 'rss_mb': peak, 'bytes': sizes[name],
                         'cpu': cpu}
        rows.append(f'  {name:<30} {seconds:>6.2f} s (spread {spread:.2f}, CPU {cpu:.2f} s)  '
                    f'{fps:>5.0f} frames/s  {fps / FPS:>5.1f}x real time  '
                    f'{sizes[name] / 1e6:>6.1f} MB  peak RSS {peak} MB')
    ours, naive = figures['ours, zstd (400 frames)'], figures['naive baseline (400 frames)']
    long = figures['ours, zstd (2000 frames)']
    whole = ours['fps'] / FPS
    marginal = (2000 - 400) / max(long['seconds'] - ours['seconds'], 1e-9) / FPS
    fixed = ours['seconds'] - 400 / (marginal * FPS)
    rows.append(f'  whole process, 10 s take (400 frames): {whole:.1f}x real time '
                f'(goal {GOAL_WHOLE_400:g}x)')
    rows.append(f'  marginal, (2000 - 400) frames / (t(2000) - t(400)): {marginal:.1f}x real '
                f'time (goal {GOAL_MARGINAL:g}x); fixed cost t(400) - 400 frames at that rate: '
                f'{fixed:.2f} s')
    cpu_marginal = (long['cpu'] - ours['cpu']) / 1600 * 1e3
    cpu_fixed = ours['cpu'] - 400 * cpu_marginal / 1e3
    rows.append(f'  CPU per frame beyond the fixed cost: {cpu_marginal:.2f} ms (two cores at 20x '
                f'real time allow at most 2.5 ms); fixed cost {cpu_fixed:.2f} s of CPU')
    rows.append(f'  ours / naive (400 frames, zstd): {ours["fps"] / naive["fps"]:.1f}x')
    rows.append(f'  peak RSS 400 vs 2000 frames: {ours["rss_mb"]} MB vs {long["rss_mb"]} MB')
    tmp.rmdir()
    from bench.convert_stages import report

    rows += report(take_400)
    return rows, figures


# --- 3./4. live playback ----------------------------------------------------------------
# Goals from issue 11 (8 views at 1004^2, 400 frames, one subscriber process with raw
# subscriptions on every per-frame topic).

GOAL_CPU = 25.0  # % of one core at rate 1
GOAL_P99_RATE1 = 2.0  # ms
GOAL_P99 = 5.0  # ms, at rates 2 and 4
GOAL_RSS = 300.0  # MB, at any rate, also with a subscriber that falls behind


def _mark(ok: bool) -> str:
    return 'ok' if ok else 'MISSED'


def _describe(run: Run) -> str:
    sub = f'{run.sub_fps():.2f} Hz at the subscriber, ' if run.subscriber else ''
    return (f'{run.fps:.2f} fps, {sub}lateness p50 {run.summary["p50"]:.2f} ms p99 {run.p99:.2f} '
            f'ms max {run.summary["max"]:.2f} ms, lost {run.lost}, node CPU '
            f'{run.cpu_percent():.0f} %, peak RSS {run.rss_peak_mb:.0f} MB')


def _cpu_rows(run: Run, indent: str = '     ') -> list[str]:
    rows = [indent + ', '.join(f'{name} {percent:.1f} %' for name, percent in
                               run.cpu_by_thread().items() if percent >= 0.05)]
    phases = CPU_LINE.search(run.log)
    if phases:
        rows.append(f'{indent}thread CPU per frame: {phases[1]}')
    return rows


def bench_live(take_dir: Path) -> tuple[list[str], list[Run]]:
    """Section 3: rate 1 three times, with recording, rate 2, rate 4 with IMU subscribers."""
    rows = ['3. live playback, 400 frames of 8 x 1004^2, one subscriber process on every '
            'per-frame topic (figure, then goal)']
    runs = []
    for k in range(RUNS):
        run = play(take_dir, rate=1.0, end_frame=399, topics=[])
        runs.append(run)
        ok = run.cpu_percent() <= GOAL_CPU and run.lost == 0 and run.p99 <= GOAL_P99_RATE1
        rows.append(f'  rate 1, run {k + 1}: {_describe(run)}  (goal: CPU <= {GOAL_CPU:g} %, '
                    f'0 lost, p99 <= {GOAL_P99_RATE1:g} ms: {_mark(ok)})')
    median = sorted(runs, key=Run.cpu_percent)[len(runs) // 2]
    rows.append('   CPU by thread (% of one core, median run):')
    rows += _cpu_rows(median)
    recording = Path(tempfile.mkdtemp(prefix='mpi08_bench_')) / 'live.mcap'
    run = play(take_dir, rate=1.0, end_frame=399, topics=[], record=recording)
    runs.append(run)
    size = recording.stat().st_size / 1e6
    rows.append(f'  rate 1 with record:=live.mcap ({size:.0f} MB): {_describe(run)}')
    rows += _cpu_rows(run)
    recording.unlink()
    recording.parent.rmdir()
    run = play(take_dir, rate=2.0, end_frame=399, topics=[])
    runs.append(run)
    ok = run.fps >= 79.5 and run.p99 < GOAL_P99 and run.lost == 0
    rows.append(f'  rate 2: {_describe(run)}  (goal: 80 fps, p99 < {GOAL_P99:g} ms, 0 lost: '
                f'{_mark(ok)})')
    run = play(take_dir, rate=4.0, end_frame=399, topics=['imu'])
    runs.append(run)
    ok = run.fps >= 159 and run.p99 < GOAL_P99 and run.lost == 0
    rows.append(f'  rate 4, subscriber on the IMU topics only: {_describe(run)}  (goal: 160 fps, '
                f'p99 < {GOAL_P99:g} ms: {_mark(ok)})')
    return rows, runs


#: Node CPU goals at rate 1 (% of one core) by what is consumed (issue 17: lazy work).
GOALS_LAZY = {'no subscriber': 2.0, 'one IMU-only subscriber': 4.0, 'one full subscriber': 25.0,
              # issue 20: PNG encoding of 8 views in the playback thread's budget
              'compressed, all 8 views': 40.0}


def bench_lazy(take_dir: Path) -> list[str]:
    """Section 7: node CPU at rate 1 by what its subscribers consume (a topic nobody reads
    is neither decoded, serialised nor published)."""
    rows = ['7. only what is consumed costs: node CPU at rate 1, 400 frames of 8 x 1004^2 '
            '(figure, then goal)']
    for label, topics, options in (('no subscriber', None, ()),
                                   ('one IMU-only subscriber', ['imu'], ()),
                                   ('one full subscriber', [], ()),
                                   ('compressed, all 8 views', ['silhouette/compressed'],
                                    ('--compressed',))):
        run = play(take_dir, rate=1.0, end_frame=399, topics=topics,
                   subscriber_options=options)
        goal = GOALS_LAZY[label]
        rows.append(f'  {label:<24} node CPU {run.cpu_percent():5.1f} %, {run.fps:.2f} fps, '
                    f'lost {run.lost}  (goal: <= {goal:g} %: '
                    f'{_mark(run.cpu_percent() <= goal)})')
        rows += _cpu_rows(run)
    return rows


def bench_max_rate(take_dir: Path, runs: list[Run]) -> list[str]:
    """Section 4: the highest rate keeping p99 < 5 ms, and memory."""
    rows = [f'4. highest rate keeping lateness p99 < {GOAL_P99:g} ms and 0 lost (frames 0..199), '
            f'and memory']
    for label, topics in (('full subscriber', []), ('no subscriber', None)):
        best, tried = 0.0, []
        for rate in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 8.0):
            run = play(take_dir, rate=rate, end_frame=199, topics=topics)
            ok = run.p99 < GOAL_P99 and not run.lost and run.fps > 0.98 * 40 * rate
            tried.append(f'{rate:g}x: {run.fps:.0f} fps, p99 {run.p99:.1f} ms'
                         f'{", lost " + str(run.lost) if run.lost else ""}')
            if not ok:
                break
            best = rate
        rows.append(f'  {label:<16} {best:g}x  ({"; ".join(tried)})')
    slow = play(take_dir, rate=1.0, end_frame=399, topics=[], slow=0.005)
    frozen = play(take_dir, rate=1.0, end_frame=399, topics=[], freeze_subscriber=True)
    peak = max(run.rss_peak_mb for run in runs)
    rows.append(f'  peak RSS over section 3 (rates 1, 2, 4, recording): {peak:.0f} MB  (goal: '
                f'<= {GOAL_RSS:g} MB: {_mark(peak <= GOAL_RSS)})')
    for label, run in (('a subscriber 5 ms per message (falls behind, keeps acknowledging)',
                        slow),
                       ('a subscriber frozen (SIGSTOP) 1 s into playback', frozen)):
        rows.append(f'  {label}: peak RSS {run.rss_peak_mb:.0f} MB  (goal: <= {GOAL_RSS:g} MB: '
                    f'{_mark(run.rss_peak_mb <= GOAL_RSS)}); node {run.fps:.2f} fps, p99 '
                    f'{run.p99:.1f} ms')
    return rows


def main(argv: list[str] | None = None) -> None:
    """``bench.py [SECTION ...]``: 1 (or decode) RLE decode, 2 (convert) offline convert,
    3 and 4 (live) live playback, 5 (geometry) visual hull carving, 6 (batch) convert --all,
    7 (lazy) node CPU by what is consumed, 8 (png) the compressed silhouettes' cost, 9 (frozen)
    a frozen subscriber under each Fast DDS set-up, 10 (link) across a 100 Mbit link, 11
    (churn) subscribers that come and go; default all. Each section is printed when done."""
    aliases = {'decode': '1', 'convert': '2', 'live': '3', 'geometry': '5', 'batch': '6',
               'lazy': '7', 'png': '8', 'frozen': '9', 'link': '10', 'churn': '11'}
    sections = {aliases.get(name, name) for name in (sys.argv[1:] if argv is None else argv)}
    sections = sections or {'1', '2', '3', '4', '5', '6', '7', '8', '9', '10', '11'}
    began = time.monotonic()
    print('\n'.join(machine()), flush=True)
    take_400 = bench_take(400)
    if '1' in sections:
        print('\n'.join(bench_decode(take_400)), flush=True)
    if '2' in sections:
        take_2000 = bench_take(2000)
        convert_rows, _ = bench_convert(take_400, take_2000)
        print('\n'.join(convert_rows + bench_zstd(take_400)), flush=True)
    if sections & {'3', '4'}:
        live_rows, runs = bench_live(take_400)
        print('\n'.join(live_rows), flush=True)
        print('\n'.join(bench_max_rate(take_400, runs)), flush=True)
    if '5' in sections:
        from bench.geometry_bench import main as bench_geometry

        print('5. visual hull: carve + reprojection + IoU per frame, 8 views 1004x1004, 2 cm '
              '(goal < 50 ms), next to a naive dense carve', flush=True)
        bench_geometry()
    if '6' in sections:
        from bench.bench_batch import bench_batch

        print('\n'.join(bench_batch()), flush=True)
    if '7' in sections:
        print('\n'.join(bench_lazy(take_400)), flush=True)
    if sections & {'8', '9', '10', '11'}:
        from bench import links

        if '8' in sections:
            print('\n'.join(links.png_cost(take_400)), flush=True)
        if '9' in sections:
            print('\n'.join(links.frozen_rows(links.small_take())), flush=True)
        if '10' in sections:
            print('\n'.join(links.limited_link_rows(take_400)), flush=True)
        if '11' in sections:
            print('\n'.join(links.churn_rows(take_400, 1.0)), flush=True)
    print(f'(benchmark took {time.monotonic() - began:.0f} s)')


if __name__ == '__main__':
    main()
