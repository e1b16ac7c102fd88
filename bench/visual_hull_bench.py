"""visual_hull benchmark: the node's carve time per frame on a live stream, next to the
same carve offline (no ROS: masks decoded beforehand, one thread).

Run: ``PYTHONPATH=. .venv/bin/python bench/visual_hull_bench.py [--repeat 3]`` (about
two minutes). For each take (8 views of 320 x 240, and the MPI08-sized 8 views of
1004 x 1004 from ``bench/take.py``), interleaved ``--repeat`` times:

- offline: :func:`mpi08_ros.geometry.carve` over the take's frames, the grid the node
  plans (the mesh's extent around the cameras' common view, 2 cm voxels);
- live: ``playback`` at rate 1, ``visual_hull`` as its own process, clouds received
  here; the node's summary (carved, skipped, carve wall and CPU time, time from the
  synced messages to the published cloud) and the visual_hull process's CPU use.

Prints medians and the spread over the repeats; asserts nothing about times.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.take import CACHE, bench_take  # noqa: E402
from mpi08_ros import open_take  # noqa: E402
from mpi08_ros.dataset import take_cameras  # noqa: E402
from mpi08_ros.demo.synthetic import DemoOptions, write_demo_take  # noqa: E402
from mpi08_ros.geometry import carve, default_grid  # noqa: E402

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
SUMMARY = re.compile(r'carved (\d+) of (\d+) complete frames \(skipped (\d+), rejected \d+; '
                     r'(\d+) incomplete, (\d+) late messages\), carve ([\d.]+) '
                     r'ms average \(p50 ([\d.]+), max ([\d.]+); CPU ([\d.]+) ms average, p50 '
                     r'([\d.]+)\), ([\d.]+) ms a frame')


def small_take(frames: int) -> Path:
    root = CACHE / f'hull_8x320x240_{frames}'
    if not (root / '.complete').exists():
        write_demo_take(root, DemoOptions(frames=frames, views=tuple(range(8)), width=320,
                                          height=240, write_dat=False))
        (root / '.complete').touch()
    return root


def offline(take_dir: Path, frames: int) -> list[float]:
    """Carve ms per frame, masks decoded beforehand."""
    take = open_take(take_dir)
    cameras = take_cameras(take)
    cams = [cameras[v] for v in take.views]
    grid = default_grid(cams, take.mesh.vertices, take.length_unit.scale)
    times = []
    for frame in range(frames):
        masks = [take.mask(v, frame) for v in take.views]
        began = time.perf_counter()
        carve(masks, cams, grid)
        times.append(1000 * (time.perf_counter() - began))
    return times


class Clouds:
    """Counts clouds on /mpi08/visual_hull in a private context (this process)."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import PointCloud2

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('bench_clouds', context=self.context)
        self.count = 0
        self.node.create_subscription(
            PointCloud2, '/mpi08/visual_hull', self._on_cloud,
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_cloud(self, _data: bytes) -> None:
        self.count += 1

    def _spin(self) -> None:
        while self._running:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        import rclpy

        self._running = False
        self._thread.join(5)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def live(take_dir: Path, frames: int, domain: int) -> dict[str, float]:
    """One run of the three processes; the node's figures."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=f'{ROOT}{os.pathsep}{os.environ.get("PYTHONPATH", "")}',
               RCUTILS_COLORIZED_OUTPUT='0')
    clouds = Clouds(domain)
    with tempfile.TemporaryFile('w+') as log:
        hull = subprocess.Popen([sys.executable, '-m', 'mpi08_ros', 'visual_hull', '--ros-args',
                                 '-p', 'wait_for_subscribers:=1'], env=env, stdout=log,
                                stderr=subprocess.STDOUT)
        player = subprocess.Popen([MPI08, 'playback', '--ros-args', '-p',
                                   f'take_dir:={take_dir}', '-p', f'end_frame:={frames - 1}',
                                   '-p', 'wait_for_subscribers:=16'], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        process = psutil.Process(hull.pid)
        try:
            # Measure the node's CPU from the first frame on (its start-up is not counted).
            while clouds.count == 0 and player.poll() is None:
                time.sleep(0.01)
            cpu0, wall0 = process.cpu_times(), time.monotonic()
            player.wait(600)
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:  # the last cloud (the node's last carve)
                before = clouds.count
                time.sleep(0.3)
                if clouds.count == before:
                    break
            cpu1, wall1 = process.cpu_times(), time.monotonic()
            hull.send_signal(signal.SIGINT)
            hull.wait(60)
        finally:
            for proc in (hull, player):
                if proc.poll() is None:
                    proc.kill()
            clouds.close()
        log.seek(0)
        text = log.read()
    match = SUMMARY.search(text)
    if not match:
        raise SystemExit(f'no summary from visual_hull:\n{text}')
    cpu = (cpu1.user + cpu1.system - cpu0.user - cpu0.system) / (wall1 - wall0)
    print(' ', match[0], flush=True)
    return {'carved': int(match[1]), 'complete': int(match[2]), 'skipped': int(match[3]),
            'incomplete': int(match[4]), 'late': int(match[5]),
            'carve_avg': float(match[6]), 'carve_p50': float(match[7]),
            'carve_max': float(match[8]), 'cpu_avg': float(match[9]),
            'cpu_p50': float(match[10]), 'frame_ms': float(match[11]), 'process_cpu': cpu}


def spread(values: list[float], fmt: str = '.1f') -> str:
    return (f'{statistics.median(values):{fmt}} ({min(values):{fmt}}-{max(values):{fmt}})'
            if len(values) > 1 else f'{values[0]:{fmt}}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--frames', type=int, default=160, help='frames per live run (4 s)')
    parser.add_argument('--only', choices=('small', 'mpi08'), help='one take only')
    args = parser.parse_args()
    takes = {}
    if args.only != 'mpi08':
        takes['8 views 320x240'] = small_take(args.frames)
    if args.only != 'small':
        takes['8 views 1004x1004'] = bench_take(args.frames)
    print(f'python {sys.version.split()[0]}, {os.cpu_count()} cores, load '
          f'{os.getloadavg()[0]:.1f}; {args.frames} frames at 40 fps, 2 cm voxels; '
          f'median (min-max) over {args.repeat} runs')
    results: dict[str, dict[str, list[float]]] = {name: {} for name in takes}
    domain = os.getpid() % 80 + 10
    for _ in range(args.repeat):
        for name, take_dir in takes.items():  # interleaved
            carve_ms = offline(take_dir, args.frames)
            results[name].setdefault('offline_p50', []).append(float(np.median(carve_ms)))
            results[name].setdefault('offline_p90', []).append(
                float(np.percentile(carve_ms, 90)))
            for key, value in live(take_dir, args.frames, domain).items():
                results[name].setdefault(key, []).append(value)
    for name, figures in results.items():
        print(f'\n{name}:')
        print(f'  offline carve (no ROS)      p50 {spread(figures["offline_p50"])} ms, '
              f'p90 {spread(figures["offline_p90"])} ms')
        print(f'  node: carve wall            p50 {spread(figures["carve_p50"])} ms, average '
              f'{spread(figures["carve_avg"])} ms, max {spread(figures["carve_max"])} ms')
        print(f'  node: carve CPU (thread)    p50 {spread(figures["cpu_p50"])} ms, average '
              f'{spread(figures["cpu_avg"])} ms')
        print(f'  node: messages -> cloud     average {spread(figures["frame_ms"])} ms')
        print(f'  node: frames carved         {spread(figures["carved"], ".0f")} of '
              f'{spread(figures["complete"], ".0f")} (skipped '
              f'{spread(figures["skipped"], ".0f")}; incomplete '
              f'{spread(figures["incomplete"], ".0f")}, late messages '
              f'{spread(figures["late"], ".0f")})')
        cpu = [100 * c for c in figures['process_cpu']]
        print(f'  node process CPU            {spread(cpu, ".0f")} % of a core')


if __name__ == '__main__':
    main()
