"""``convert TAKE_DIR -o OUT.mcap``: a take to MCAP, much faster than real time.

The file holds the same topics, bytes and stamps the playback node publishes,
is playable with ``ros2 bag play OUT.mcap`` and opens in Foxglove. Exit codes:
0 ok, 1 invalid take or failed write (one line on stderr, no file left), 2 usage,
130 interrupted.

``convert DB_ROOT --all -o OUT_DIR [-j N] [--force]`` converts every take under
the root to ``OUT_DIR/<take>.mcap``, one worker process per take, skipping
outputs that are up to date; a failing take is reported and the others go on
(exit 1 at the end, with the list).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mpi08_ros import signals
from mpi08_ros.cli._common import (
    EXIT_ERROR,
    EXIT_OK,
    add_option,
    add_options,
    add_take_arguments,
    describe_error,
    open_take_from_args,
    print_error,
    print_warnings,
    run_main,
    stream_options,
    take_options,
)
from mpi08_ros.options import (
    COMPRESSION,
    END_FRAME,
    IMAGES,
    MESH_FILE,
    PROJECTION_DIR,
    SENSOR_FILE,
    SILHOUETTE_FILES,
    START_FRAME,
    STREAM_OPTIONS,
    TAKE,
)
from mpi08_ros.outputs import output_directory


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        description='Convert an MPI08 take to an MCAP file (ROS 2 profile, CDR '
        'messages) playable with ros2 bag play and Foxglove.')
    add_take_arguments(p)
    p.add_argument('-o', '--output', required=True, metavar='OUT',
                   help='output .mcap file; with --all, the output directory (created if '
                   'missing), which gets one <take>.mcap per take')
    p.add_argument('--all', action='store_true', help='convert every take found under the '
                   'directory (not with --take or the file overrides)')
    p.add_argument('-j', '--jobs', type=_positive_int, default=None, metavar='N',
                   help='with --all: takes converted at once, one process each (default: the '
                   'number of cores this process may use)')
    p.add_argument('--force', action='store_true', help='with --all: convert takes whose '
                   'output is up to date too (same source files by sha256, same options)')
    add_options(p, STREAM_OPTIONS)
    add_options(p, (START_FRAME, END_FRAME))
    add_option(p, COMPRESSION)
    add_option(p, IMAGES)
    p.add_argument('--stamp-origin', type=float, default=None, metavar='SECONDS',
                   help='header stamp of the first frame, seconds since 1970 '
                   '(default 1275350400 = 2010-06-01, fixed for reproducible files)')
    p.add_argument('--quiet', action='store_true', help='no progress bar and no summary')
    return p


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a whole number, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {value}')
    return value


#: Take options that name one take's files: refused with --all.
_FILE_OVERRIDES = (MESH_FILE, SENSOR_FILE, PROJECTION_DIR, SILHOUETTE_FILES)


def _check_usage(args: argparse.Namespace) -> None:
    """Combinations argparse cannot express: a usage error (exit 2)."""
    problem = None
    if args.all:
        given = [option.flag for option in (TAKE,) + _FILE_OVERRIDES
                 if getattr(args, option.name) not in (None, '', [])]
        if given:
            problem = (f'--all converts every take with its own files: {", ".join(given)} '
                       f'cannot be used with it')
    else:
        given = [flag for flag, value in (('--jobs', args.jobs), ('--force', args.force))
                 if value not in (None, False)]
        if given:
            problem = f'{", ".join(given)}: only with --all'
    if problem:
        parser().error(problem)


def _progress_bar(total: int, quiet: bool, desc: str = 'convert'):
    if quiet or not sys.stderr.isatty():
        return None
    import shutil

    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: --all forks its workers from here

    size = shutil.get_terminal_size(fallback=(80, 24))  # a pty may report 0 x 0
    return tqdm(total=total, unit='frame', desc=desc, file=sys.stderr, ncols=size.columns,
                nrows=size.lines)


def _convert_options(args: argparse.Namespace):
    from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS
    from mpi08_ros.recording.convert import ConvertOptions

    origin = DEFAULT_ORIGIN_NS if args.stamp_origin is None else round(args.stamp_origin * 1e9)
    return ConvertOptions(start_frame=args.start_frame, end_frame=args.end_frame,
                          compression=args.compression, images=args.images,
                          stamp_origin_ns=origin,
                          stream=stream_options(args))


def _summary_line(path, frames: int, messages: int, size: int, seconds: float,
                  fps: float) -> str:
    realtime = frames / fps / seconds if seconds > 0 else float('inf')
    rate = frames / seconds if seconds > 0 else float('inf')
    return (f'wrote {path}: {frames} frames, {messages} messages, {size} bytes in '
            f'{seconds:.2f} s ({rate:.0f} frames/s, {realtime:.1f}x real time)')


def run(args: argparse.Namespace) -> int:
    """Convert; print a one-line summary."""
    from mpi08_ros.dataset import frame_range
    from mpi08_ros.recording.convert import convert_take

    _check_usage(args)
    if args.all:
        return _run_all(args)
    take = open_take_from_args(args)
    if not args.quiet:
        print_warnings(take.warnings)
    options = _convert_options(args)
    start, end = frame_range(take.num_frames, args.start_frame, args.end_frame)
    frames = end - start + 1
    bar = _progress_bar(frames, args.quiet)

    def progress(done: int) -> None:
        signals.checkpoint()  # a stop asked for: convert_take removes what it wrote
        if bar is not None:
            bar.update(1)
    began = time.monotonic()
    try:
        signals.checkpoint()
        summary = convert_take(take, Path(args.output), options, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    seconds = time.monotonic() - began
    if not args.quiet:
        print(_summary_line(summary.path, frames, summary.messages, summary.bytes, seconds,
                            take.fps))
    return EXIT_OK


class _BatchDisplay:
    """The progress display of a batch conversion, split between terminal, stdout and stderr.

    One overall bar on a terminal (frames, with takes done in its label), one line per
    take on stdout, warnings and errors on stderr.
    """

    def __init__(self, listings, quiet: bool, frames_of) -> None:
        self.quiet = quiet
        self.count = len(listings)
        self.done = 0
        self.expected = {t.take: frames_of(t) for t in listings}  # from the headers
        self.progress: dict[str, int] = {}
        self.bar = _progress_bar(sum(self.expected.values()), quiet, self._label())

    def _label(self) -> str:
        return f'{self.done}/{self.count} takes'

    def _write(self, line: str, stream) -> None:
        if self.bar is not None:
            self.bar.clear()
        print(line, file=stream, flush=True)
        if self.bar is not None:
            self.bar.refresh()

    def _retotal(self, take_id: str, frames: int) -> None:
        """A take turned out to have ``frames`` frames to convert (0: none)."""
        if self.bar is not None:
            self.bar.total += frames - self.expected[take_id]
            self.bar.refresh()
        self.expected[take_id] = frames

    def event(self, kind: str, take_id: str, value) -> None:
        if kind == 'warnings' and not self.quiet:
            for warning in value:
                self._write(f'warning: {warning}', sys.stderr)
        elif kind == 'frames':
            self._retotal(take_id, value)
        elif kind == 'progress':
            delta = value - self.progress.get(take_id, 0)
            self.progress[take_id] = value
            if self.bar is not None and delta > 0:
                self.bar.update(delta)
        elif kind == 'finished':
            self.done += 1
            if value.status != 'converted':
                self._retotal(take_id, self.progress.get(take_id, 0))
            if self.bar is not None:
                self.bar.set_description_str(self._label(), refresh=True)
            if value.status == 'failed':
                self._write(f'error: take {take_id}: {value.error}', sys.stderr)
            elif self.quiet:
                pass
            elif value.status == 'up_to_date':
                self._write(f'up to date: {value.path} (same source files and options; '
                            f'--force converts it again)', sys.stdout)
            else:
                self._write(_summary_line(value.path, value.frames, value.messages, value.bytes,
                                          value.seconds, value.fps), sys.stdout)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _cores() -> int:
    """The cores this process may run on (a SLURM allocation or taskset restricts them)."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _run_all(args: argparse.Namespace) -> int:
    """Every take under the root, one process each; exit 1 if any failed."""
    from dataclasses import replace

    from mpi08_ros.dataset import DiscoveryError, FrameRangeError, frame_range, list_takes
    from mpi08_ros.recording.batch import BatchJob, convert_all

    options = _convert_options(args)
    base = take_options(args)
    listings = list_takes(args.take_dir, base)
    if not listings:
        raise DiscoveryError(Path(args.take_dir), 'no silhouette files (MPI_<actor>_<seq>_'
                             '<take>_<fps>_<view>.mat or .dat) found under this directory')
    out_dir = output_directory(Path(args.output))
    jobs = [BatchJob(Path(args.take_dir), t.take, out_dir / f'{t.take}.mcap',
                     replace(base, take=t.take), options, args.force, describe_error)
            for t in listings]

    def frames_of(listing) -> int:
        if listing.frames is None:
            return 0
        try:
            start, end = frame_range(listing.frames, args.start_frame, args.end_frame)
        except FrameRangeError:
            return 0
        return end - start + 1

    workers = min(args.jobs or _cores(), len(jobs))
    display = _BatchDisplay(listings, args.quiet, frames_of)
    began = time.monotonic()
    try:
        outcomes = convert_all(jobs, workers, display.event, stop=signals.STOP)
    finally:
        display.close()
    seconds = time.monotonic() - began
    failed = sorted(o.take_id for o in outcomes if o.status == 'failed')
    if not args.quiet:
        converted = [o for o in outcomes if o.status == 'converted']
        frames = sum(o.frames for o in converted)
        up_to_date = sum(o.status == 'up_to_date' for o in outcomes)
        per_minute = len(outcomes) / seconds * 60 if seconds > 0 else float('inf')
        print(f'{len(outcomes)} takes in {seconds:.2f} s ({per_minute:.1f} takes/min, -j '
              f'{workers}): {len(converted)} converted ({frames} frames, '
              f'{frames / seconds if seconds > 0 else 0:.0f} frames/s), {up_to_date} up to '
              f'date, {len(failed)} failed')
    if failed:
        print_error(f'{len(failed)} of {len(outcomes)} takes failed: {", ".join(failed)}')
        return EXIT_ERROR
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))
