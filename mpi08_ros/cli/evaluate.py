"""``evaluate``: score a tracker against MPI08's ground truth (IMU orientations, silhouettes).

Offline: ``mpi08 evaluate TAKE --tracker TRACKER.mcap [--json] [--report R.json]
[--plot P.png]`` reads the tracker's ``/tf`` (or pose topics) and body (cloud or mesh) from
a recording; the frames come from the recorded ``mpi08/take_info`` (else
``--stamp-origin``). Live: ``mpi08 evaluate --ros-args -p ...`` runs the node
``mpi08_evaluate`` beside ``playback`` (docs/trackers.md). Exit codes: 0 scored, 1 bad
input (one line naming what is missing), 2 usage, 130/143 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from mpi08_ros import signals
from mpi08_ros.cli._common import (
    EXIT_OK,
    add_options,
    add_take_arguments,
    open_take_from_args,
    print_warnings,
    run_main,
    stream_options,
)
from mpi08_ros.errors import InputError
from mpi08_ros.options import EVALUATE_OPTIONS, EVALUATE_PARAMETERS, STREAM_OPTIONS


def parser() -> argparse.ArgumentParser:
    """The offline command line."""
    p = argparse.ArgumentParser(
        description='Score a tracker against an MPI08 take: its bone orientations against '
        'the IMUs (angle, offset, failure runs) and its body against the silhouettes (IoU, '
        'precision, recall), from an MCAP recording of the tracker. Without --tracker, '
        'runs the live node (mpi08 evaluate --ros-args -p ...).')
    add_take_arguments(p)
    add_options(p, [o for o in STREAM_OPTIONS if o.name in ('frame_prefix', 'world_frame')])
    add_options(p, EVALUATE_OPTIONS)
    p.add_argument('--tracker', required=True, metavar='MCAP',
                   help='the tracker\'s recording (its /tf or pose topics, and its body)')
    p.add_argument('--stamp-origin', type=float, default=None, metavar='SECONDS',
                   help='stamp of frame 0 when the recording has no mpi08/take_info (default '
                   '1275350400 = 2010-06-01, convert\'s)')
    p.add_argument('--json', action='store_true', help='print the report as JSON')
    return p


def node_parser() -> argparse.ArgumentParser:
    """The live node's command line (only --help); parameters come as ROS arguments."""
    from mpi08_ros.ros.parameters import parameter_table

    return argparse.ArgumentParser(
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Score a tracker live against the take playback plays: its /tf (or '
        'pose topics) against the IMUs, its cloud or mesh against the silhouettes; publishes '
        'mpi08/evaluation/<sensor> and mpi08/evaluation/iou per frame and writes the report '
        'at shutdown. Offline: mpi08 evaluate TAKE --tracker TRACKER.mcap.',
        epilog='parameters (--ros-args -p name:=value):\n' +
        parameter_table(EVALUATE_PARAMETERS) + '\noffline: mpi08 evaluate TAKE --tracker '
        'TRACKER.mcap [--json] [--report R.json] [--plot P.png] (mpi08 evaluate --tracker x '
        '--help lists its flags)')


def _origin(args: argparse.Namespace, recording: Any, take: Any, options: Any) -> tuple:
    """(stamp origin ns, first frame, last frame) of the stream the tracker followed."""
    from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS

    info = recording.take_info
    if info is not None:
        if info.get('take') != take.take_id:
            raise InputError(recording.path, f'is a recording of take {info.get("take")!r} '
                             f'(its mpi08/take_info), not of {take.take_id!r}')
        return int(info['stamp_origin_ns']), int(info['first_frame']), int(info['last_frame'])
    origin = DEFAULT_ORIGIN_NS if args.stamp_origin is None else round(args.stamp_origin * 1e9)
    return origin, 0, take.num_frames - 1


def evaluate_recording(args: argparse.Namespace):
    """The evaluation of the recording ``args.tracker`` (see :func:`run`)."""
    from mpi08_ros.messages.names import FrameIds
    from mpi08_ros.messages.stamps import frame_at
    from mpi08_ros.options import EvaluateOptions
    from mpi08_ros.recording.tracker import read_tracker_recording
    from mpi08_ros.scoring.evaluation import Evaluation, GroundTruth

    options = EvaluateOptions.from_values(vars(args))
    take = open_take_from_args(args)
    print_warnings(take.warnings)
    frames_ids = FrameIds.of(stream_options(args))
    recording = read_tracker_recording(args.tracker, pose_topics=options.pose_topics,
                                       cloud_topic=options.cloud_topic,
                                       mesh_topic=options.mesh_topic)
    origin, first, last = _origin(args, recording, take, options)
    truth = GroundTruth.of(take, first, last)
    sensor_frames = options.frames_of_sensors(truth.sensors, frames_ids.prefix)
    evaluation = Evaluation(truth, sensor_frames, align=options.align,
                            failure_deg=options.failure_deg, iou_step=options.iou_step)
    reference = options.reference_frame or frames_ids.world

    off_stream = 0  # values whose stamp names no frame of the stream

    def frame(stamp_ns: int) -> int | None:
        nonlocal off_stream
        found_frame = frame_at(stamp_ns, origin, take.fps, first, last)
        off_stream += found_frame is None
        return found_frame
    found: list[int] = [0] * len(truth.sensors)
    if options.pose_topics:
        for sensor, topic in enumerate(options.pose_topics):
            for value in recording.poses.get(_absolute(topic), []):
                at = frame(value.stamp_ns)
                if at is not None:
                    found[sensor] += evaluation.add_orientation(sensor, at, value.xyzw) \
                        is not None
    else:
        index = {name: sensor for sensor, name in enumerate(sensor_frames) if name}
        for value in recording.transforms:
            child = index.get(value.child)
            if child is not None and value.parent == reference:
                at = frame(value.stamp_ns)
                if at is not None:
                    found[child] += evaluation.add_orientation(child, at, value.xyzw) \
                        is not None
        if not recording.clouds and not recording.meshes:  # a body alone needs no /tf
            _check_frames_found(recording, sensor_frames, reference)
    signals.checkpoint()
    bodies = 0
    for stamp, points, _ in recording.clouds:
        at = frame(stamp)
        if at is not None:
            bodies += evaluation.add_points(at, points) is not None
        signals.checkpoint()  # scoring a body costs: a stop asked for ends it here
    for stamp, vertices, _ in recording.meshes:
        import numpy as np

        at = frame(stamp)
        if at is not None:
            faces = np.arange(len(vertices) // 3 * 3).reshape(-1, 3)
            bodies += evaluation.add_mesh(at, vertices, faces) is not None
        signals.checkpoint()
    if not any(found) and not bodies:
        source = (', from its mpi08/take_info' if recording.take_info else
                  ': record mpi08/take_info with the tracker, or give --stamp-origin')
        why = (f'; {off_stream} stamps name no frame of the stream (origin {origin} ns'
               f'{source})' if off_stream else '')
        raise InputError(recording.path, f'holds no value of the tracker for frames '
                         f'{first}..{last} of {take.take_id} (looked for '
                         f'{"the pose topics" if options.pose_topics else "/tf"} and the body '
                         f'topic{why})')
    if off_stream:
        print(f'warning: {recording.path}: {off_stream} stamps name no frame of the stream '
              f'(not scored)', file=sys.stderr)
    return evaluation


def _absolute(topic: str) -> str:
    from mpi08_ros.messages import names

    return topic if topic.startswith('/') else names.absolute(topic)


def _check_frames_found(recording: Any, sensor_frames: tuple[str, ...],
                        reference: str) -> None:
    """Refuse a recording in which a sensor frame never appears in /tf under ``reference``.

    Such a frame is a mistake of the options or of the tracker: the error is one line
    saying what the recording has instead.

    Raises:
        InputError: a sensor frame that ``recording`` never holds under ``reference``.
    """
    held = {t.child for t in recording.transforms if t.parent == reference}
    missing = [name for name in sensor_frames if name and name not in held]
    if not missing:
        return
    seen = sorted({f'{t.parent} -> {t.child}' for t in recording.transforms})
    listed = ', '.join(seen[:8]) + (' ...' if len(seen) > 8 else '') if seen else 'none'
    more = f' (nor {len(missing) - 1} more sensor frames)' if len(missing) > 1 else ''
    raise InputError(recording.path, f'/tf never holds {reference} -> {missing[0]}{more}; '
                     f'its transforms: {listed} (set sensor_frames / reference_frame)')


def _print_text(report: dict) -> None:
    print(f'take {report["take"]}: {report["frames_scored"]} frames scored, align '
          f'{report["align"]}, failure above {report["failure_deg"]:g} deg')
    for sensor in report['sensors']:
        mean = '-' if sensor['mean_deg'] is None else f'{sensor["mean_deg"]:.2f}'
        worst = '-' if sensor['max_deg'] is None else f'{sensor["max_deg"]:.2f}'
        runs = ', '.join(f'{a}-{b}' for a, b in sensor['failures']) or 'none'
        print(f'  {sensor["name"]:<12} ({sensor["frame_id"]}): mean {mean} deg, max {worst}, '
              f'{sensor["frames"]} frames, {sensor["missing"]} missing, failures {runs}')
    for view in report.get('views', []):
        iou = '-' if view['mean_iou'] is None else f'{view["mean_iou"]:.3f}'
        print(f'  view {view["view"]:02d}: mean IoU {iou}, min '
              f'{"-" if view["min_iou"] is None else format(view["min_iou"], ".3f")}')


def run(args: argparse.Namespace) -> int:
    """Score the recording; print the report; write it and the plot when asked."""
    from mpi08_ros.outputs import atomic_output
    from mpi08_ros.scoring.plot import write_plot

    evaluation = evaluate_recording(args)
    report = evaluation.report()
    text = json.dumps(report, indent=2, allow_nan=False)
    if args.report:
        with atomic_output(Path(args.report), evaluation.truth.take.inputs) as partial:
            partial.write_text(text + '\n')
    if args.plot:
        write_plot(evaluation, args.plot)
    if args.json:
        print(text)
    else:
        _print_text(report)
    return EXIT_OK


def main(argv: list[str] | None = None) -> None:
    """Entry point: offline with ``--tracker``, else the live node."""
    args = list(sys.argv[1:] if argv is None else argv)
    if any(a == '--tracker' or a.startswith('--tracker=') for a in args):
        sys.exit(run_main(parser(), run, args))
    from mpi08_ros.ros.session import node_main

    node_main(node_parser(), run_node, None if argv is None else [sys.argv[0], *argv])


def run_node(argv: list[str]) -> int:
    """Start rclpy and the evaluate node; spin until a signal; write the report."""
    from rclpy.executors import SingleThreadedExecutor

    from mpi08_ros.nodes.evaluate.node import NODE_NAME, EvaluateNode
    from mpi08_ros.ros.session import created_node, ros_session

    with ros_session(argv, NODE_NAME) as (stop, logger), \
            created_node(lambda: EvaluateNode(stop=stop), logger) as node:
        if node is None:
            return 1
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.start()
        while not stop.is_set() and not node.done.is_set():
            executor.spin_once(timeout_sec=0.05)
        return node.close()


if __name__ == '__main__':
    main()
