"""``make bench``: decode, convert, live playback and memory, side by side with baselines.

Prints the machine, library versions and a table; asserts nothing about absolute
times. The take (8 views of 1004 x 1004 masks, 5 IMUs) is generated once and
cached in ``bench/.cache``.
"""

from __future__ import annotations

import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.naive_convert import naive_mask  # noqa: E402
from bench.take import bench_take  # noqa: E402

BIN = Path(sys.executable).parent
FPS = 40.0
RUNS = 3
SUMMARY = re.compile(r'played (\d+) frames: ([\d.]+) fps achieved .*lateness p50 ([\d.]+) ms, '
                     r'p99 ([\d.]+) ms, max ([\d.]+) ms')


def machine() -> list[str]:
    model = 'unknown'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    import mcap
    import rclpy  # noqa: F401
    from importlib.metadata import version

    return [f'machine: {os.cpu_count()} cores, {model}, Python {platform.python_version()}',
            f'versions: rclpy {version("rclpy")}, numpy {np.__version__}, mcap '
            f'{getattr(mcap, "__version__", version("mcap"))}, zstandard {version("zstandard")}']


def run_timed(args: list[str], env=None) -> tuple[float, int, str, float]:
    """(seconds, peak RSS in MB, stdout, CPU seconds: user + system) of a whole process."""
    began = time.monotonic()
    process = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(process.pid, 0)
    seconds = time.monotonic() - began
    out = process.stdout.read().decode()
    err = process.stderr.read().decode()
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise RuntimeError(f'{args[0]} failed: {err}')
    return seconds, usage.ru_maxrss // 1024, out, usage.ru_utime + usage.ru_stime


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
         lambda out: [str(BIN / 'convert'), str(take_400), '-o', str(out), '--quiet']),
        ('ours, zstd (2000 frames)', take_2000, 2000,
         lambda out: [str(BIN / 'convert'), str(take_2000), '-o', str(out), '--quiet']),
        ('ours, lz4 (400 frames)', take_400, 400,
         lambda out: [str(BIN / 'convert'), str(take_400), '-o', str(out), '--quiet',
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

def ros_env() -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(os.getpid() % 80 + 10)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    return env


def play(take_dir: Path, rate: float, end_frame: int, subscriber_topics: list[str] | None,
         expected: int, record: Path | None = None) -> dict:
    """Run the node (and optionally a subscriber process); the node's figures."""
    import psutil

    env = ros_env()
    subscriber = None
    if subscriber_topics is not None:
        subscriber = subprocess.Popen([sys.executable, str(ROOT / 'bench' / 'subscriber.py'),
                                       str(take_dir), str(expected), *subscriber_topics],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                                      text=True)
        ready = json.loads(subscriber.stdout.readline())
    args = [str(BIN / 'playback'), '--ros-args', '-p', f'take_dir:={take_dir}',
            '-p', f'rate:={rate}', '-p', f'end_frame:={end_frame}']
    if subscriber is not None:
        args += ['-p', f'wait_for_subscribers:={ready["subscriptions"]}']
    if record is not None:
        args += ['-p', f'record:={record}']
    node = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                            text=True)
    handle = psutil.Process(node.pid)
    samples = []
    while node.poll() is None:
        try:
            times = handle.cpu_times()
            samples.append((time.time(), times.user + times.system))
        except psutil.Error:
            break
        time.sleep(0.05)
    log = node.stdout.read()
    match = SUMMARY.search(log)
    if node.returncode != 0 or not match:
        raise RuntimeError(f'playback failed:\n{log}')
    result = {'frames': int(match[1]), 'fps': float(match[2]), 'p50': float(match[3]),
              'p99': float(match[4]), 'max': float(match[5])}
    if subscriber is not None:
        report = json.loads(subscriber.communicate(timeout=60)[0].strip().splitlines()[-1])
        counts = report['counts']
        result['lost'] = sum(max(expected - c, 0) for c in counts.values())
        arrivals = report['arrivals']
        if len(arrivals) > 2:
            result['sub_fps'] = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0])
            gaps = np.diff(arrivals) * 1e3
            result['jitter_ms'] = float(np.std(gaps))
            first, last = arrivals[0], arrivals[-1]
            inside = [(t, c) for t, c in samples if first <= t <= last]
            if len(inside) >= 2:
                result['cpu_percent'] = 100 * (inside[-1][1] - inside[0][1]) / (
                    inside[-1][0] - inside[0][0])
    return result


def bench_live(take_dir: Path) -> list[str]:
    rows = ['3. live playback at rate 1, 400 frames, one subscriber process on every topic']
    recording = Path(tempfile.mkdtemp(prefix='mpi08_bench_')) / 'live.mcap'
    for label, record in (('', None), ('with record:=live.mcap', recording)):
        result = play(take_dir, 1.0, 399, [], 400, record=record)
        rows.append(f'  {label + ": " if label else ""}achieved {result["fps"]:.2f} fps at the '
                    f'publisher ({result.get("sub_fps", 0):.2f} at the subscriber, jitter '
                    f'{result.get("jitter_ms", 0):.2f} ms); lateness p50 {result["p50"]:.2f} '
                    f'ms, p99 {result["p99"]:.2f} ms, max {result["max"]:.2f} ms; frames lost '
                    f'{result.get("lost", "?")}; node CPU {result.get("cpu_percent", 0):.0f}% '
                    f'of one core')
    size = recording.stat().st_size if recording.exists() else 0
    rows.append(f'  (recording: {size / 1e6:.1f} MB)')
    if recording.exists():
        recording.unlink()
    recording.parent.rmdir()
    return rows


def bench_max_rate(take_dir: Path) -> list[str]:
    rows = ['4. max rate keeping schedule (lateness p99 < 5 ms), frames 0..199']
    for label, topics in (('no subscribers', None),
                          ('one image subscriber', ['cam00/silhouette'])):
        best = 0.0
        tried = []
        for rate in (1.0, 2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0):
            result = play(take_dir, rate, 199, topics, 200)
            ok = result['p99'] < 5.0 and result.get('lost', 0) == 0
            tried.append(f'{rate:g}x: p99 {result["p99"]:.1f} ms')
            if not ok:
                break
            best = rate
        rows.append(f'  {label:<22} max rate {best:g}x  ({"; ".join(tried)})')
    return rows


def main() -> None:
    """All sections, or those named: ``python bench/bench.py [decode] [convert] [live]``."""
    wanted = set(sys.argv[1:]) or {'decode', 'convert', 'live'}
    began = time.monotonic()
    lines = machine()
    take_400 = bench_take(400)
    take_2000 = bench_take(2000)
    if 'decode' in wanted:
        lines += bench_decode(take_400)
    if 'convert' in wanted:
        convert_rows, _ = bench_convert(take_400, take_2000)
        lines += convert_rows + bench_zstd(take_400)
    if 'live' in wanted:
        lines += bench_live(take_400)
        lines += bench_max_rate(take_400)
    lines.append(f'(benchmark took {time.monotonic() - began:.0f} s)')
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
