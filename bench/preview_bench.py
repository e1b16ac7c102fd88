"""How long ``preview`` takes, step by step: the demo take (4 views of 1004 x 1004)
and the benchmark take (8 views of 1004 x 1004), CPU and wall seconds, medians of
interleaved repeats (the first, cold call is reported apart: it imports matplotlib).

    PYTHONPATH=. python bench/preview_bench.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.take import bench_take  # noqa: E402
from mpi08_ros import open_take  # noqa: E402
from mpi08_ros.demo.synthetic import DemoOptions, write_demo_take  # noqa: E402
from mpi08_ros.preview import STEPS, write_preview  # noqa: E402


def timed(take, out: Path) -> dict[str, tuple[float, float]]:
    """(cpu, wall) seconds of each step and of the whole preview."""
    marks = [(time.process_time(), time.perf_counter())]

    def step(name: str) -> None:
        marks.append((time.process_time(), time.perf_counter()))
    write_preview(take, out, progress=step)
    out.unlink()
    times = {name: (marks[k + 1][0] - marks[k][0], marks[k + 1][1] - marks[k][1])
             for k, name in enumerate(STEPS)}
    times['total'] = (marks[-1][0] - marks[0][0], marks[-1][1] - marks[0][1])
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        takes = {'demo 4x1004^2': open_take(write_demo_take(Path(tmp) / 'demo', DemoOptions())),
                 'bench 8x1004^2': open_take(bench_take(400))}
        out = Path(tmp) / 'preview.png'
        cold = timed(takes['demo 4x1004^2'], out)['total']
        print(f'cold first call (imports matplotlib): cpu {cold[0]:.2f} s, wall {cold[1]:.2f} s')
        runs: dict[str, list[dict[str, tuple[float, float]]]] = {name: [] for name in takes}
        for _ in range(args.repeats):
            for name, take in takes.items():  # interleaved: load drifts hit both alike
                runs[name].append(timed(take, out))
    for name, results in runs.items():
        print(f'\n{name}: median (min-max) of {args.repeats}, seconds')
        print(f'  {"step":<12} {"cpu":>22} {"wall":>22}')
        for step in (*STEPS, 'total'):
            cpu = [r[step][0] for r in results]
            wall = [r[step][1] for r in results]
            print(f'  {step:<12} {statistics.median(cpu):8.3f} ({min(cpu):.3f}-{max(cpu):.3f})'
                  f'   {statistics.median(wall):8.3f} ({min(wall):.3f}-{max(wall):.3f})')


if __name__ == '__main__':
    main()
