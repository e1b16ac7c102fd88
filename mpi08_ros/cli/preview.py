"""``preview TAKE_DIR [--take T] [--frame F] -o preview.png``: a take at a glance.

One PNG (see :mod:`mpi08_ros.preview`): every view's silhouette at frame F with
the reprojected visual hull's outline and the view's IoU, the camera rig from
above and from the side, each IMU's quaternion over the take, and the take's
facts. Exit codes: 0 written, 1 invalid take, bad frame or failed write (one line
on stderr, no file left), 2 usage.
"""

from __future__ import annotations

import argparse
import sys

from mpi08_ros import signals
from mpi08_ros.cli._common import (
    EXIT_OK,
    add_option,
    add_take_arguments,
    open_take_from_args,
    print_warnings,
    run_main,
)
from mpi08_ros.options import FRAME


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        description='Draw one frame of an MPI08 take as a PNG: silhouettes '
        'with the reprojected visual hull and its IoU, the camera rig, the IMU quaternions '
        'and the take\'s facts.')
    add_take_arguments(p)
    # Checked against the take once it is open: a negative frame and one past the end
    # are the same one-line error (exit 1), not a usage error.
    add_option(p, FRAME, type=int, metavar='F', help=FRAME.help)
    p.add_argument('-o', '--output', required=True, help='output PNG file')
    p.add_argument('--quiet', action='store_true', help='no progress bar and no summary')
    return p


def _progress_bar(total: int, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    import shutil

    from tqdm import tqdm

    size = shutil.get_terminal_size(fallback=(80, 24))  # a pty may report 0 x 0
    return tqdm(total=total, unit='step', desc='preview', file=sys.stderr, ncols=size.columns,
                nrows=size.lines)


def run(args: argparse.Namespace) -> int:
    """Draw and write the preview; print where it went."""
    from mpi08_ros.preview import STEPS, write_preview

    take = open_take_from_args(args)
    if not args.quiet:
        print_warnings(take.warnings)
    bar = _progress_bar(len(STEPS), args.quiet)

    def step(name: str) -> None:
        if name != 'write':  # once written, the preview is done: a stop changes nothing
            signals.checkpoint()  # a stop asked for: the PNG's .partial is removed
        if bar is not None:
            bar.set_postfix_str(name, refresh=False)
            bar.update(1)
    try:
        preview = write_preview(take, args.output, args.frame, progress=step)
    finally:
        if bar is not None:
            bar.close()
    if not args.quiet:
        mean = preview.hull.mean_iou
        figures = (f'mean IoU {mean:.2f}' if mean is not None
                   else preview.hull.problem or 'no hull')
        print(f'wrote {args.output}: {take.take_id} frame {preview.frame}, '
              f'{len(take.views)} views, {figures} ({preview.seconds:.2f} s)')
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))


if __name__ == '__main__':
    main()
