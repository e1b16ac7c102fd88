"""Where ``convert``'s time goes: start-up stages and per-frame stages, in CPU milliseconds.

Start-up: the imports of the command's path (``-X importtime`` of a fresh process),
``open_take`` (reading and checking every file) and the provenance hashes. Per
frame: one conversion run on the caller's thread only (``background=False``), with
each stage's thread CPU time summed by wrapping the functions that do it, so the
stages add up to the whole; then the real (threaded) conversion's wall time and
process CPU time per frame. CPU time is steadier than wall time on a shared machine.

Usage: ``python bench/convert_stages.py [TAKE_DIR]`` (default: the 400-frame bench take).
"""

from __future__ import annotations

import collections
import functools
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: Modules whose cumulative import time is reported separately (the rest is "other").
IMPORT_GROUPS = {
    'scipy': ('scipy',),
    'numpy': ('numpy',),
    'ROS message classes': ('sensor_msgs', 'geometry_msgs', 'std_msgs', 'visualization_msgs',
                            'rosgraph_msgs', 'builtin_interfaces', 'rosidl_parser'),
    'mcap, yaml, zstandard, isal': ('mcap', 'yaml', 'zstandard', 'isal'),
}


def import_times(take_dir: Path, repeats: int = 2) -> dict[str, float]:
    """Best-of-``repeats`` milliseconds spent importing, by group, in a whole ``convert``
    process (``-X importtime``: modules imported lazily at run time are included)."""
    best: dict[str, float] = {}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix='mpi08_stages_') as tmp:
            result = subprocess.run(
                [sys.executable, '-X', 'importtime', str(Path(sys.executable).parent / 'mpi08'),
                 'convert', str(take_dir), '-o', str(Path(tmp) / 'out.mcap'), '--quiet'],
                capture_output=True, text=True, check=True,
                env={'PYTHONPATH': str(ROOT), 'PATH': '/usr/bin:/bin'})
        groups = collections.Counter()
        total = 0.0
        for line in result.stderr.splitlines():
            match = re.match(r'import time:\s+(\d+) \|\s+\d+ \| *(\S+)', line)
            if not match:
                continue
            self_us, top = int(match[1]), match[2].split('.')[0]
            total += self_us
            for group, packages in IMPORT_GROUPS.items():
                if top in packages:
                    groups[group] += self_us
        groups['total'] = total
        for key, value in groups.items():
            best[key] = min(best.get(key, float('inf')), value / 1e3)
    return best


def per_frame_stages(take_dir: Path, repeats: int = 2) -> tuple[dict[str, float], float]:
    """(stage -> CPU ms per frame, total CPU ms per frame) of a one-thread conversion
    (best of ``repeats`` for the total; the stages of that run)."""
    from mpi08_ros import open_take
    from mpi08_ros.dataset import rle
    from mpi08_ros.dataset import silhouettes as silhouettes_module
    from mpi08_ros.recording import mcap_writer
    from mpi08_ros.recording.convert import ConvertOptions, convert_take

    take = open_take(take_dir)
    frames = take.num_frames
    spent: collections.Counter = collections.Counter()
    clock = time.thread_time_ns
    saved = []

    def wrap(owner, name: str, label: str) -> None:
        original = getattr(owner, name)
        saved.append((owner, name, original))

        @functools.wraps(original)
        def timed(*args, **kwargs):
            began = clock()
            try:
                return original(*args, **kwargs)
            finally:
                spent[label] += clock() - began
        setattr(owner, name, timed)

    decoder = 'C extension' if rle._rlefill is not None else 'numpy'
    wrap(rle, 'decode', f'decode: runs into the image ({decoder})')
    wrap(silhouettes_module.Silhouettes, 'stream', 'decode: fetch the runs')
    wrap(mcap_writer, 'crc32', 'chunk CRC-32')
    wrap(mcap_writer.McapWriter, '_write_packed_chunk', 'write chunk + message indexes')
    original_compressor = mcap_writer._compressor
    saved.append((mcap_writer, '_compressor', original_compressor))

    def compressor(*args):
        compress = original_compressor(*args)
        if compress is None:
            return None

        def timed(data):
            began = clock()
            try:
                return compress(data)
            finally:
                spent['zstd compress'] += clock() - began
        return timed
    mcap_writer._compressor = compressor
    best: tuple[float, dict[str, float]] | None = None
    try:
        with tempfile.TemporaryDirectory(prefix='mpi08_stages_') as tmp:
            for _ in range(repeats):
                spent.clear()
                began = clock()
                convert_take(take, Path(tmp) / 'out.mcap', ConvertOptions(background=False))
                total = (clock() - began) / 1e6 / frames
                stages = {key: value / 1e6 / frames for key, value in spent.items()}
                if best is None or total < best[0]:
                    best = (total, stages)
    finally:
        for owner, name, original in reversed(saved):
            setattr(owner, name, original)
    assert best is not None
    total, stages = best
    stages['Python per message (the rest)'] = total - sum(stages.values())
    return stages, total


def threaded(take_dir: Path, repeats: int = 3) -> tuple[float, dict[str, tuple[float, float]]]:
    """(open_take CPU ms, variant -> (best wall ms per frame, its process CPU ms per
    frame)) of the real conversion (background thread), silhouettes decoded as emitted
    (the default) and when their chunk is packed, runs interleaved."""
    from mpi08_ros import open_take
    from mpi08_ros.recording.convert import ConvertOptions, convert_take

    began = time.process_time()
    take = open_take(take_dir)
    opening = (time.process_time() - began) * 1e3
    variants = {'decoded as emitted (default)': ConvertOptions(),
                'decoded when packed': ConvertOptions(decode_when_packing=True)}
    results: dict[str, list[tuple[float, float]]] = {name: [] for name in variants}
    with tempfile.TemporaryDirectory(prefix='mpi08_stages_') as tmp:
        for _ in range(repeats):
            for name, options in variants.items():
                wall, cpu = time.perf_counter(), time.process_time()
                convert_take(take, Path(tmp) / 'out.mcap', options)
                results[name].append(((time.perf_counter() - wall) * 1e3 / take.num_frames,
                                      (time.process_time() - cpu) * 1e3 / take.num_frames))
    return opening, {name: min(runs) for name, runs in results.items()}


def report(take_dir: Path) -> list[str]:
    """The breakdown as printable lines."""
    imports = import_times(take_dir)
    opening, variants = threaded(take_dir)
    stages, total = per_frame_stages(take_dir)
    from mpi08_ros import open_take

    take = open_take(take_dir)
    began = time.process_time()
    take.source_files()
    hashing = (time.process_time() - began) * 1e3
    rows = [f'   where the time goes ({take.num_frames} frames, {len(take.views)} views; CPU ms):',
            f'     start-up: imports {imports["total"]:.0f} ms (scipy {imports.get("scipy", 0):.0f}'
            f', numpy {imports.get("numpy", 0):.0f}, ROS message classes '
            f'{imports.get("ROS message classes", 0):.0f}, mcap/yaml/zstd/isal '
            f'{imports.get("mcap, yaml, zstandard, isal", 0):.0f}); open_take {opening:.0f} ms '
            f'({opening / take.num_frames:.3f} ms per frame of the take); sha256 of the inputs '
            f'{hashing:.0f} ms',
            f'     per frame, one thread: {total:.2f} ms CPU in all']
    for name, value in sorted(stages.items(), key=lambda item: -item[1]):
        rows.append(f'       {name:<34} {value:6.3f} ms  {100 * value / total:4.0f}%')
    for name, (wall, cpu) in variants.items():
        rows.append(f'     per frame, threaded, {name}: {wall:.2f} ms wall '
                    f'({25.0 / wall:.1f}x real time), {cpu:.2f} ms CPU')
    return rows


def main() -> None:
    from bench.take import bench_take

    take_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else bench_take(400)
    print('\n'.join(report(take_dir)))


if __name__ == '__main__':
    main()
