"""``make soak``: loop playback of the 8-view benchmark take for a long time, twice.

Usage: ``python bench/soak.py [--minutes 10] [--warmup 1]``

With a subscriber process on every per-frame topic, the node loops the 400-frame
take (8 views of 1004 x 1004 masks, 10 s a pass at rate 1) for ``--minutes``,
first with recording off, then recording to a file, and the script prints, each
next to its goal:

- the node's RSS growth after warm-up: the median of the last minute minus the
  median of the minute after ``--warmup`` minutes (goal <= 5 MB). Fast DDS keeps the
  buffers of its publisher history once they were needed (up to qos depth x message
  size per topic, when a subscriber lags), so the warm-up stops the subscriber for
  0.2 s (8 frames, within the image history of 10) to reach that high-water mark:
  growth after it is not bounded by the QoS;
- lateness p99 in the first and the last minute, from the node's per-pass lines
  (median and highest of the passes ending in that minute; "stable" when the last
  minute's highest pass p99 is within 1.5x + 0.5 ms of the first minute's);
- messages lost: frames played x topics minus the distinct stamps received (goal 0).

Then (``--churn``, default on) a subscriber that comes and goes every 2 s for ``--minutes``
beside a steady one (:func:`bench.links.churn`): what the steady one lost, the node's
lateness, and its RSS, threads and file descriptors before and after.

Not part of ``make test``: 3 x ``--minutes`` plus start-up.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.live import CPU_LINE, Run, Sample, play  # noqa: E402
from bench.take import bench_take  # noqa: E402

GOAL_GROWTH_MB = 5.0


def _minute(run: Run, start: float, first: float, last: float) -> list[dict]:
    """The passes whose line was logged between ``first`` and ``last`` seconds after
    ``start`` (wall clock)."""
    return [p for p in run.passes if first <= p['time'] - start <= last]


def _rss_window(samples: list[Sample], start: float, first: float, last: float) -> list[float]:
    return [s.rss_mb for s in samples if first <= s.time - start <= last]


def report(label: str, run: Run, minutes: float, warmup: float) -> list[str]:
    """The soak figures of one run, each with its goal."""
    seconds = minutes * 60
    start = run.window[0] if run.window else run.samples[0].time
    window = min(60.0, seconds / 4)
    after = _rss_window(run.samples, start, warmup * 60, warmup * 60 + window)
    final = _rss_window(run.samples, start, seconds - window, seconds)
    peak = max(s.rss_mb for s in run.samples)
    rows = [f'{label}: {minutes:g} min, {run.summary["frames"]} frames in {len(run.passes)} '
            f'passes at {run.fps:.2f} fps, node CPU {run.cpu_percent():.0f} % of a core']
    if after and final:
        growth = statistics.median(final) - statistics.median(after)
        rows.append(f'  RSS: {statistics.median(after):.1f} MB after warm-up ({warmup:g} min), '
                    f'{statistics.median(final):.1f} MB in the last {window:.0f} s, peak '
                    f'{peak:.0f} MB: growth {growth:+.1f} MB (goal <= {GOAL_GROWTH_MB:g} MB: '
                    f'{"ok" if growth <= GOAL_GROWTH_MB else "MISSED"})')
    first = _minute(run, start, 0, window)
    last = _minute(run, start, seconds - window, seconds + 1)
    if first and last:
        firsts, lasts = [p['p99'] for p in first], [p['p99'] for p in last]
        stable = max(lasts) <= 1.5 * max(firsts) + 0.5
        rows.append(f'  lateness p99 per pass: first {window:.0f} s median '
                    f'{statistics.median(firsts):.2f} ms (highest {max(firsts):.2f}), last '
                    f'{window:.0f} s median {statistics.median(lasts):.2f} ms (highest '
                    f'{max(lasts):.2f}): {"stable" if stable else "NOT stable"}')
    topics = len(run.subscriber['counts']) if run.subscriber else 0
    lost = run.lost
    rows.append(f'  lost {lost} of {run.summary["frames"]} frames x {topics} topics (goal 0: '
                f'{"ok" if lost == 0 else "MISSED"}); whole run p50 {run.summary["p50"]:.2f} ms, '
                f'p99 {run.p99:.2f} ms, max {run.summary["max"]:.2f} ms')
    phases = CPU_LINE.search(run.log)
    if phases:
        rows.append(f'  thread CPU per frame: {phases[1]}')
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0, help='each of the two runs')
    parser.add_argument('--warmup', type=float, default=1.0, help='minutes before the RSS '
                        'baseline')
    parser.add_argument('--record', choices=('both', 'off', 'on', 'none'), default='both',
                        help='which of the two playback runs (none: neither)')
    parser.add_argument('--churn', action=argparse.BooleanOptionalAction, default=True,
                        help='then subscribers that come and go for --minutes (bench/links.py)')
    args = parser.parse_args(argv)
    take = bench_take(400)
    began = time.monotonic()
    print(f'soak: loop of {take.name}, a subscriber process on every per-frame topic',
          flush=True)
    recording = Path(tempfile.mkdtemp(prefix='mpi08_soak_')) / 'soak.mcap'
    for label, record in (('recording off', None), ('recording to a file', recording)):
        if args.record == 'none' or (args.record != 'both' and
                                     (record is None) != (args.record == 'off')):
            continue
        warmup = min(args.warmup, args.minutes / 4)
        run = play(take, loop=True, duration=args.minutes * 60, topics=[], record=record,
                   sample_period=1.0, stall_once=(warmup * 30, 0.2))
        rows = report(label, run, args.minutes, warmup)
        if record is not None and record.exists():
            rows.append(f'  recording: {record.stat().st_size / 1e6:.0f} MB')
            record.unlink()
        print('\n'.join(rows), flush=True)
    recording.parent.rmdir()
    if args.churn:
        from bench.links import churn_rows

        print('\n'.join(churn_rows(take, args.minutes, label='churn:')), flush=True)
    print(f'(soak took {time.monotonic() - began:.0f} s)')


if __name__ == '__main__':
    main()
