"""``convert TAKE_DIR -o OUT.mcap``: a take to MCAP, much faster than real time.

The file holds the same topics, bytes and stamps the playback node publishes,
is playable with ``ros2 bag play OUT.mcap`` and opens in Foxglove. Exit codes:
0 ok, 1 invalid take or failed write (one line on stderr, no file left), 2 usage.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..options import COMPRESSION, END_FRAME, START_FRAME, STREAM_OPTIONS
from ._common import (
    EXIT_OK,
    add_option,
    add_options,
    add_take_arguments,
    open_take_from_args,
    print_warnings,
    run_main,
    stream_options,
)


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        prog='convert', description='Convert an MPI08 take to an MCAP file (ROS 2 profile, CDR '
        'messages) playable with ros2 bag play and Foxglove.')
    add_take_arguments(p)
    p.add_argument('-o', '--output', required=True, help='output .mcap file')
    add_options(p, STREAM_OPTIONS)
    add_options(p, (START_FRAME, END_FRAME))
    add_option(p, COMPRESSION)
    p.add_argument('--stamp-origin', type=float, default=None, metavar='SECONDS',
                   help='header stamp of the first frame, seconds since 1970 '
                   '(default 1275350400 = 2010-06-01, fixed for reproducible files)')
    p.add_argument('--quiet', action='store_true', help='no progress bar and no summary')
    return p


def _progress_bar(total: int, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    import shutil

    from tqdm import tqdm

    size = shutil.get_terminal_size(fallback=(80, 24))  # a pty may report 0 x 0
    return tqdm(total=total, unit='frame', desc='convert', file=sys.stderr, ncols=size.columns,
                nrows=size.lines)


def run(args: argparse.Namespace) -> int:
    """Convert; print a one-line summary."""
    from ..mapping.stamps import DEFAULT_ORIGIN_NS
    from ..dataset import frame_range
    from ..recording.convert import ConvertOptions, convert_take

    take = open_take_from_args(args)
    if not args.quiet:
        print_warnings(take.warnings)
    origin = DEFAULT_ORIGIN_NS if args.stamp_origin is None else round(args.stamp_origin * 1e9)
    options = ConvertOptions(start_frame=args.start_frame, end_frame=args.end_frame,
                             compression=args.compression, stamp_origin_ns=origin,
                             stream=stream_options(args))
    start, end = frame_range(take.num_frames, args.start_frame, args.end_frame)
    frames = end - start + 1
    bar = _progress_bar(frames, args.quiet)
    began = time.monotonic()
    try:
        summary = convert_take(take, Path(args.output), options,
                               progress=(lambda done: bar.update(1)) if bar else None)
    finally:
        if bar is not None:
            bar.close()
    seconds = time.monotonic() - began
    if not args.quiet:
        realtime = frames / take.fps / seconds if seconds > 0 else float('inf')
        print(f'wrote {summary.path}: {frames} frames, {summary.messages} messages, '
              f'{summary.bytes} bytes in {seconds:.2f} s ({frames / seconds:.0f} frames/s, '
              f'{realtime:.1f}x real time)')
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))
