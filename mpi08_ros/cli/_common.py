"""What every command shares: one-line errors, exit codes, warnings on stderr.

Exit codes: 0 success, 1 invalid take or failed run (one plain line on stderr,
no traceback), 2 usage (argparse), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable, Sequence

from ..dataset import DatasetError, DatasetWarning

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class CommandError(Exception):
    """A run failed for a reason that is not the take's (disk full, bad option)."""


def print_error(message: object) -> None:
    """``error: <message>`` on stderr."""
    print(f'error: {message}', file=sys.stderr, flush=True)


def print_warnings(warnings: Iterable[DatasetWarning]) -> None:
    """``warning: <message>`` on stderr, one line each."""
    for warning in warnings:
        print(f'warning: {warning}', file=sys.stderr)


def run_main(parser: argparse.ArgumentParser, run: Callable[[argparse.Namespace], int],
             argv: Sequence[str] | None = None) -> int:
    """Parse (usage errors exit 2), run, and translate known failures to exit 1."""
    args = parser.parse_args(argv)
    try:
        return run(args)
    except (DatasetError, CommandError, ValueError) as exc:
        print_error(exc)
        return EXIT_ERROR
    except RuntimeError as exc:
        from ..recording.mcap_writer import WriterError

        if not isinstance(exc, WriterError):
            raise
        print_error(exc)
        return EXIT_ERROR
    except OSError as exc:
        print_error(f'{exc.filename or ""}: {exc.strerror or exc}'.lstrip(': '))
        return EXIT_ERROR
    except KeyboardInterrupt:
        print_error('interrupted')
        return EXIT_INTERRUPTED


def views_argument(text: str) -> list[int]:
    """``0,1,3`` -> [0, 1, 3] for argparse (ArgumentTypeError -> exit 2)."""
    try:
        views = [int(part) for part in text.split(',') if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected view numbers like 0,1,3, got {text!r}') \
            from None
    if any(view < 0 for view in views):
        raise argparse.ArgumentTypeError('view numbers are not negative')
    return views


def add_take_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that select and interpret a take, shared by info and convert."""
    parser.add_argument('take_dir', help='take directory or MPI08 database root')
    parser.add_argument('--take', help='take selector <actor>_<seq>_<take> (when several)')
    parser.add_argument('--orientations', choices=('calibrated', 'global', 'aligned'),
                        default='calibrated',
                        help='IMU variant: SensorOrisTaSa (calibrated, default), '
                        'SensorOrisTaSaOnlyGlobal (global), SensorOrisTa (aligned)')
    parser.add_argument('--rle-order', choices=('column', 'row'), default='column',
                        help='pixel order of the silhouette runs (default: column, MATLAB)')
    parser.add_argument('--rle-layout', choices=('auto', 'A', 'B', 'C'), default='auto',
                        help='run-length layout (default: auto-detect per file)')
    parser.add_argument('--length-unit', choices=('auto', 'm', 'cm', 'mm'), default='auto',
                        help='length unit of the mesh and calibration (default: auto)')
    parser.add_argument('--up-axis', choices=('y', 'z'), default='y',
                        help='world up axis handed to ROS: y as stored, z rotated (REP-103)')
    parser.add_argument('--mesh-file', help='override: the MeshModel.dat to use')
    parser.add_argument('--sensor-file', help='override: the SensorOris*.dat to use')
    parser.add_argument('--projection-dir', help='override: directory of proj??.dat files')
    parser.add_argument('--silhouette-files', nargs='+', metavar='FILE',
                        help='override: the silhouette files to use')


def open_take_from_args(args: argparse.Namespace, views: list[int] | None = None):
    """open_take with the shared options."""
    from ..dataset import open_take

    return open_take(
        args.take_dir, take=args.take, orientations=args.orientations, views=views,
        rle_order=args.rle_order, rle_layout=args.rle_layout, length_unit=args.length_unit,
        up_axis=args.up_axis, mesh_file=args.mesh_file, sensor_file=args.sensor_file,
        projection_dir=args.projection_dir, silhouette_files=args.silhouette_files)
