"""``visual_hull``: carve each frame's visual hull from a playing stream, publish a point cloud.

Usage: ``visual_hull [--ros-args -p voxel_size:=0.02 -p views:=[0,1,2,3] ...]`` or
``ros2 run mpi08_ros visual_hull --ros-args ...``. Runs until Ctrl-C / SIGTERM, then
finishes the frame it is carving, logs a one-line summary (frames carved, skipped,
average carve time) and exits 0; a bad parameter or unusable calibration is logged
in one line and exits 1.
"""

from __future__ import annotations

import argparse

from mpi08_ros.cli._common import EXIT_ERROR
from mpi08_ros.options import VISUAL_HULL_PARAMETERS
from mpi08_ros.ros.parameters import parameter_table
from mpi08_ros.ros.session import created_node, node_main, ros_session


def parser() -> argparse.ArgumentParser:
    """The non-ROS command line (only --help); parameters come as ROS arguments."""
    return argparse.ArgumentParser(
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Carve the visual hull of every frame of a playing MPI08 stream '
        '(mpi08/cam<NN>/silhouette + camera_info, paired by stamp; extrinsics from the '
        'latched mpi08/cam<NN>/pose) and publish it on mpi08/visual_hull '
        '(sensor_msgs/PointCloud2, x y z float32, world frame).',
        epilog='parameters (--ros-args -p name:=value):\n' +
        parameter_table(VISUAL_HULL_PARAMETERS))


def run(argv: list[str]) -> int:
    """Start rclpy and the node; spin until a signal arrives (or the node fails)."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from mpi08_ros.nodes.visual_hull.node import NODE_NAME, VisualHullNode

    with ros_session(argv, NODE_NAME) as (stop, logger), \
            created_node(lambda: VisualHullNode(stop=stop), logger) as node:
        if node is None:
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


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    node_main(parser(), run, argv)


if __name__ == '__main__':
    main()
