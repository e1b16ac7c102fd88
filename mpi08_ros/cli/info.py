"""``info TAKE_DIR [--take T] [--json]``: what a take holds, and whether it is valid.

Exit 0 when the take is valid, 1 when it is not, 2 on usage errors. At a
database root with several takes and without ``--take`` it lists every take with
its frames, views and fps, read from the files' headers only (fast: no runs or
quaternions are read); a take whose files cannot be found or whose headers cannot
be read is listed with its error, and the exit status is then 1 (one line on
stderr names those takes). The JSON output always has ``takes``: the listing
entries of the takes described (one for a single take).
"""

from __future__ import annotations

import argparse
import json
import sys

from mpi08_ros import signals
from mpi08_ros.cli._common import (
    EXIT_ERROR,
    EXIT_OK,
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
from mpi08_ros.options import STREAM_OPTIONS

#: Frames the consistency check carves (evenly spaced over the take).
GEOMETRY_FRAMES = 5


def parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        description='Inspect and validate an MPI08 take: files, frames, views, '
        'sensors, mesh and calibration checks.')
    add_take_arguments(p)
    add_options(p, [o for o in STREAM_OPTIONS if o.name in ('frame_prefix', 'world_frame')])
    p.add_argument('--json', action='store_true', help='print a JSON object instead of text')
    p.add_argument('--no-geometry', dest='geometry', action='store_false',
                   help='skip the consistency check of silhouettes and calibration (a visual '
                   f'hull carved from {GEOMETRY_FRAMES} evenly spaced frames)')
    return p


def _percent(value) -> str:
    return '-' if value is None else f'{100 * value:.0f}%'


def _print_geometry(geometry: dict, rle_order: dict) -> None:
    print(f'geometry (visual hull of {len(geometry["frames"])} frames, '
          f'{100 * geometry["voxel_size_m"]:g} cm voxels): {geometry["verdict"]}')
    for view, figures in geometry['views'].items():
        iou = '-' if figures['iou'] is None else f'{figures["iou"]:.2f}'
        print(f'  view {view}: IoU {iou}, coverage {_percent(figures["coverage"])}; rest-pose '
              f'mesh in front {_percent(figures["mesh_in_front"])}, in the image '
              f'{_percent(figures["mesh_in_image"])}')
    if rle_order['chosen_by'] == 'auto':
        print(f'  RLE pixel order: {rle_order["reason"]}')


def _print_text(info: dict) -> None:
    files = info['files']
    print(f'take {info["take"]} (actor {info["actor"]}, sequence {info["sequence"]}, '
          f'take {info["take_number"]}) under {files["root"]}')
    print('files:')
    print(f'  mesh           {files["mesh"]}')
    for variant, path in files['sensors'].items():
        marker = '*' if variant == info['orientations'] else ' '
        print(f'  sensors{marker}{variant:<11}{path}')
    for view in files['projections']:
        print(f'  view {view}        {files["projections"][view]}')
        print(f'                 {files["silhouettes"][view]}')
    for view, why in files['skipped_views'].items():
        print(f'  view {view} skipped: {why}')
    print(f'frames: {info["frames"]} at {info["fps"]:g} fps ({info["duration_s"]:.3f} s)')
    width, height = info['image_size']
    print(f'views: {" ".join(f"{v:02d}" for v in info["views"])} (image {width}x{height})')
    print(f'sensors ({info["orientations"]}):')
    for sensor in info['sensors']:
        print(f'  {sensor["name"]:<14} label {sensor["label"]!r:<18} joint '
              f'{sensor["joint_id"]:<6} {sensor["topic"]:<26} frame {sensor["frame_id"]}')
    mesh = info['mesh']
    print(f'mesh: {mesh["vertices"]} vertices, {mesh["faces"]} faces ({mesh["face_index_base"]}-'
          f'based ids), {mesh["joints"]} joints, {mesh["skinning_weights"]} skinning weights; '
          f'height {mesh["height_m"]:.3f} m; unit {info["length_unit"]["reason"]}; '
          f'up axis {info["up_axis"]}')
    print(f'calibration (P vs [K|0]M relative error; max |A^T A - I| of M\'s rotation; camera '
          f'centre in m, {info["up_axis"]}, frame {info["world_frame"]}):')
    for view, check in info['calibration'].items():
        x, y, z = check['centre_m']
        rle = info['rle'][view]
        print(f'  view {view}: {check["p_relative_error"]:.2e}  rotation '
              f'{check["rotation_orthonormality_error"]:.1e}  centre ({x:.3f}, {y:.3f}, '
              f'{z:.3f})  RLE layout {rle["layout"]}, {rle["order"]}-major')
    if 'geometry' in info:
        _print_geometry(info['geometry'], info['rle_order'])


def _print_listing(root: str, listings) -> None:
    print(f'{len(listings)} takes under {root}:')
    width = max(len(listing.take) for listing in listings)
    for listing in listings:
        if listing.error is not None:
            print(f'  {listing.take:<{width}}  error: {describe_error(listing.error)}')
            continue
        views = ' '.join(f'{view:02d}' for view in listing.views)
        image_width, image_height = listing.image_size
        print(f'  {listing.take:<{width}}  {listing.frames:>6} frames at {listing.fps:g} fps '
              f'({listing.frames / listing.fps:8.3f} s), {len(listing.views)} views: {views} '
              f'(image {image_width}x{image_height})')


def run_listing(args: argparse.Namespace, inventory) -> int:
    """Every take under a root: 0, or 1 if any could not be read."""
    from mpi08_ros.dataset import take_listings

    listings = take_listings(inventory, take_options(args))
    if args.json:
        print(json.dumps({'root': args.take_dir,
                          'takes': [listing.as_dict(describe_error) for listing in listings]},
                         indent=2))
    else:
        _print_listing(args.take_dir, listings)
    broken = [listing.take for listing in listings if listing.error is not None]
    if broken:
        print_error(f'{args.take_dir} holds {len(listings)} takes: '
                    f'{", ".join(listing.take for listing in listings)}; {len(broken)} cannot '
                    f'be read: {", ".join(broken)}')
        return EXIT_ERROR
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    """Print the take's summary; list the takes at a root with several."""
    signals.interrupt_at_once()  # info writes nothing: Ctrl-C may stop it anywhere
    from mpi08_ros.dataset import TakeListing, scan

    if not args.take and not args.silhouette_files:
        inventory = scan(args.take_dir)
        if len(inventory.take_ids()) > 1:
            return run_listing(args, inventory)
    from mpi08_ros.dataset import take_consistency
    from mpi08_ros.messages.description import geometry_summary, take_summary
    from mpi08_ros.messages.names import FrameIds

    take = open_take_from_args(args)
    print_warnings(take.warnings)
    info = take_summary(take, FrameIds.of(stream_options(args)))
    if args.geometry:
        # With rle_order auto both orders were carved already; otherwise check the other.
        report = take_consistency(take, GEOMETRY_FRAMES,
                                  check_order=take.rle_order_decision is None)
        info['geometry'] = geometry_summary(report)
        for warning in report.warnings:
            print(f'warning: geometry: {warning}', file=sys.stderr)
    info['takes'] = [TakeListing.of(take).as_dict()]
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_text(info)
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    sys.exit(run_main(parser(), run, argv))


if __name__ == '__main__':
    main()
