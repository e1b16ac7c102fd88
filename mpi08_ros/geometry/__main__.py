"""``python -m mpi08_ros.geometry TAKE_DIR``: a take's consistency report and RLE
pixel-order decision as JSON (exit 0 if consistent, 1 otherwise)."""

from __future__ import annotations

from collections.abc import Sequence

from .consistency import ORDERS, take_consistency, take_rle_order
from .hull import DEFAULT_VOXEL_SIZE_M


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mpi08_ros.geometry TAKE_DIR``: the report and the
    order decision of a take, as JSON; exit 0 if consistent, 1 otherwise."""
    import argparse
    import json

    parser = argparse.ArgumentParser(prog='python -m mpi08_ros.geometry',
                                     description=main.__doc__)
    parser.add_argument('take_dir')
    parser.add_argument('--take', default=None, help='<actor>_<seq>_<take> selector')
    parser.add_argument('--frames', type=int, default=5, help='frames to check (default 5)')
    parser.add_argument('--rle-order', default='column', choices=ORDERS)
    parser.add_argument('--length-unit', default='auto', choices=('auto', 'm', 'cm', 'mm'))
    parser.add_argument('--voxel-size-m', type=float, default=DEFAULT_VOXEL_SIZE_M)
    args = parser.parse_args(argv)
    import sys

    from .. import DatasetError, open_take  # a command, not the library: dataset is loaded
    try:
        take = open_take(args.take_dir, take=args.take, rle_order=args.rle_order,
                         length_unit=args.length_unit)
    except DatasetError as error:
        print(f'error: {error}', file=sys.stderr)
        return 1
    report = take_consistency(take, args.frames, voxel_size_m=args.voxel_size_m)
    decision = take_rle_order(take, voxel_size_m=args.voxel_size_m)
    print(json.dumps({'report': report.to_dict(), 'rle_order': decision.to_dict()}, indent=2))
    return 0 if report.ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
