"""``visual_hull``: carve each frame's visual hull from a playing stream, publish it
as a point cloud.

Usage: ``visual_hull [--ros-args -p voxel_size:=0.02 -p views:=[0,1,2,3] ...]`` or
``ros2 run mpi08_ros visual_hull --ros-args ...``. Runs until Ctrl-C / SIGTERM, then
finishes the frame it is carving, logs a one-line summary (frames carved, skipped,
average carve time) and exits 0; a bad parameter or unusable calibration is logged
in one line and exits 1.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from ..options import VISUAL_HULL_PARAMETERS
from ._common import EXIT_ERROR
from .playback import parameter_table


def parser() -> argparse.ArgumentParser:
    """The non-ROS command line (only --help); parameters come as ROS arguments."""
    return argparse.ArgumentParser(
        prog='visual_hull', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Carve the visual hull of every frame of a playing MPI08 stream '
        '(mpi08/cam<NN>/silhouette + camera_info, paired by stamp; extrinsics from the '
        'latched mpi08/cam<NN>/pose) and publish it on mpi08/visual_hull '
        '(sensor_msgs/PointCloud2, x y z float32, world frame).',
        epilog='parameters (--ros-args -p name:=value):\n' +
        parameter_table(VISUAL_HULL_PARAMETERS))


def run(argv: list[str]) -> int:
    """Start rclpy and the node; spin until a signal arrives (or the node fails)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ..errors import Mpi08Error, OptionError
    from ..tracking.visual_hull import NODE_NAME, VisualHullNode

    # Our own handlers: a signal lets the frame being carved finish and the summary
    # go out before rclpy shuts down.
    stop = threading.Event()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    logger = rclpy.logging.get_logger(NODE_NAME)
    node = None
    try:
        try:
            node = VisualHullNode(stop=stop)
        except OptionError as exc:
            logger.error(f'parameter {exc.name}: {exc.problem}')
            return EXIT_ERROR
        except Mpi08Error as exc:
            logger.error(str(exc))
            return EXIT_ERROR
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.start()
        try:
            while not stop.is_set() and not node.done.is_set():
                executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass
        return node.close()
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for signum in (signal.SIGINT, signal.SIGTERM):  # the work is done: exit quietly
            signal.signal(signum, signal.SIG_IGN)


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    parser().parse_args(remove_ros_args(argv)[1:])  # --help, or a usage error (exit 2)
    sys.exit(run(argv))


if __name__ == '__main__':
    main()
