"""``make_demo_take OUT_DIR``: write the built-in synthetic take in the real formats."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import EXIT_OK, run_main, views_argument


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        prog='make_demo_take',
        description='Write a small, geometrically consistent synthetic MPI08 take: a '
        'humanoid mesh with skeleton, calibrated cameras, silhouettes of the projected '
        'mesh and five IMUs in all three calibration variants.')
    p.add_argument('out_dir', help='directory to write (created if missing)')
    p.add_argument('--frames', type=int, default=80, help='frames (default 80: 2 s at 40 fps)')
    p.add_argument('--views', type=views_argument, default=[0, 1, 2, 3],
                   help='views to write, e.g. 0,1,2,3 (default)')
    p.add_argument('--size', type=int, nargs=2, metavar=('W', 'H'), default=(1004, 1004),
                   help='image size (default 1004 1004, as MPI08)')
    p.add_argument('--rle-layout', choices=('A', 'B', 'C'), default='A')
    p.add_argument('--rle-order', choices=('column', 'row'), default='column')
    p.add_argument('--mat-version', choices=('5', '7.3'), default='5')
    return p


def run(args: argparse.Namespace) -> int:
    """Write the take; print where it went."""
    from ..demo.synthetic import DemoOptions, write_demo_take

    if args.frames < 1:
        raise ValueError('--frames must be at least 1')
    if not args.views:
        raise ValueError('--views must name at least one view')
    width, height = args.size
    if width < 16 or height < 16:
        raise ValueError('--size must be at least 16 x 16')
    options = DemoOptions(frames=args.frames, views=tuple(args.views), width=width,
                          height=height, rle_layout=args.rle_layout, rle_order=args.rle_order,
                          mat_version=args.mat_version)
    out = write_demo_take(Path(args.out_dir), options)
    print(f'wrote demo take {options.take_id} ({options.frames} frames, views '
          f'{list(options.views)}, {width}x{height}) to {out}')
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))
