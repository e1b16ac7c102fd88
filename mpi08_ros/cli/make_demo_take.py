"""``make_demo_take OUT_DIR``: write the built-in synthetic take in the real formats.

The take is written to a staging directory beside OUT_DIR and moved into place at
the end, so an interrupted or failed run leaves nothing half-written. OUT_DIR may
be missing, empty, or a take an earlier ``make_demo_take`` wrote (it is replaced);
anything else is refused, so no real take is ever overwritten.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

from mpi08_ros import signals
from mpi08_ros.cli._common import EXIT_OK, add_array, run_main, view_number
from mpi08_ros.errors import OutputError
from mpi08_ros.options import RLE_LAYOUTS, RLE_ORDERS
from mpi08_ros.outputs import describe_write_error

#: Marks a directory written by make_demo_take (so a rerun may replace it).
MARKER = '.mpi08_demo_take'


def _frames(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError('must be at least 1')
    return value


def _side(text: str) -> int:
    value = int(text)
    if value < 16:
        raise argparse.ArgumentTypeError('must be at least 16 pixels')
    return value


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        description='Write a small, geometrically consistent synthetic MPI08 take: a '
        'humanoid mesh with skeleton, calibrated cameras, silhouettes of the projected '
        'mesh and five IMUs in all three calibration variants.')
    p.add_argument('out_dir', help='directory to write (created if missing)')
    p.add_argument('--frames', type=_frames, default=80,
                   help='frames (default 80: 2 s at 40 fps)')
    add_array(p, '--views', metavar='VIEW', element=view_number, default=[0, 1, 2, 3],
              nonempty=True,
              help='views to write: 0 1 2 3 (the default) or 0,1,2,3')
    p.add_argument('--size', type=_side, nargs=2, metavar=('W', 'H'), default=(1004, 1004),
                   help='image size (default 1004 1004, as MPI08)')
    p.add_argument('--rle-layout', choices=RLE_LAYOUTS, default='A',
                   help='run-length layout of the silhouettes (A: runs from background; B: '
                   'first pixel value, then runs; C: value, count pairs)')
    p.add_argument('--rle-order', choices=RLE_ORDERS, default='column',
                   help='pixel order of the runs (column: MATLAB img(:))')
    p.add_argument('--mat-version', choices=('5', '7.3'), default='5',
                   help='MATLAB file version of the .mat silhouettes (7.3 = HDF5)')
    return p


def _check_target(out: Path) -> None:
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise OutputError(out, f'cannot write the demo take to {out}: it is not a directory')
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise OutputError(out, f'refusing to write the demo take into {out}: it is not empty '
                          f'and was not written by make_demo_take')


def write_take(out: Path, options) -> None:
    """Write the demo take to ``out`` atomically (see the module docstring)."""
    from mpi08_ros.demo.synthetic import write_demo_take

    _check_target(out)
    staging = out.with_name(f'{out.name}.{os.getpid()}.partial')
    previous = out.with_name(f'{out.name}.{os.getpid()}.previous')
    try:
        # creates missing parent directories; a stop asked for ends it at the next frame
        write_demo_take(staging, options, progress=signals.checkpoint)
        signals.checkpoint()
        (staging / MARKER).write_text('written by mpi08_ros make_demo_take\n')
        if out.exists():
            out.rename(previous)
        staging.rename(out)
    except OSError as exc:
        raise OutputError(out, f'writing {out} failed: {describe_write_error(exc)}') from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        shutil.rmtree(previous, ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    """Write the take; print where it went."""
    from mpi08_ros.demo.synthetic import DemoOptions

    width, height = args.size
    options = DemoOptions(frames=args.frames, views=tuple(args.views), width=width,
                          height=height, rle_layout=args.rle_layout, rle_order=args.rle_order,
                          mat_version=args.mat_version)
    out = Path(args.out_dir)
    write_take(out, options)
    print(f'wrote demo take {options.take_id} ({options.frames} frames, views '
          f'{list(options.views)}, {width}x{height}) to {out}')
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))


if __name__ == '__main__':
    main()
