"""``playback``: the rclpy node that plays a take as live topics.

Usage: ``playback [--ros-args -p take_dir:=... -p rate:=2.0 ...]`` or
``ros2 run mpi08_ros playback --ros-args ...``. Ctrl-C / SIGTERM stop cleanly
(the current frame is finished and a recording finalised) with exit 0; a bad
parameter, an invalid take or an output that cannot be written is logged in one
line and exits 1.
"""

from __future__ import annotations

import argparse
import threading

from mpi08_ros.cli._common import EXIT_ERROR
from mpi08_ros.options import PLAYBACK_PARAMETERS
from mpi08_ros.ros.fastdds import configure_fastdds
from mpi08_ros.ros.parameters import parameter_table
from mpi08_ros.ros.session import created_node, node_main, ros_session


def parser() -> argparse.ArgumentParser:
    """The non-ROS command line (only --help); parameters come as ROS arguments."""
    return argparse.ArgumentParser(
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Play an MPI08 take as ROS 2 topics (IMU, camera_info, silhouettes, mesh) '
        'at its frame rate, like ros2 bag play.',
        epilog='parameters (--ros-args -p name:=value):\n' + parameter_table(PLAYBACK_PARAMETERS) +
        '\nservices: ~/pause ~/resume ~/toggle_paused ~/step (std_srvs/srv/Trigger)\n'
        'command topics: ~/seek (std_msgs/msg/Int64: the frame to publish next), ~/burst '
        '(std_msgs/msg/UInt32: while paused, N frames at once); state: ~/status '
        '(std_msgs/msg/String, JSON, latched)\n'
        'keys (stdin a terminal): SPACE pause/resume, RIGHT/LEFT next/previous frame, '
        'UP/DOWN rate x1.1 / /1.1, HOME start_frame')


def run(argv: list[str]) -> int:
    """Start rclpy and the node, spin until the take ends or a signal arrives."""
    from rclpy.executors import SingleThreadedExecutor

    from mpi08_ros.nodes.playback.node import NODE_NAME, PlaybackNode, name_os_thread

    configure_fastdds()
    with ros_session(argv, NODE_NAME) as (stop, logger), \
            created_node(lambda: PlaybackNode(stop=stop, keyboard=True), logger) as node:
        if node is None:
            return EXIT_ERROR
        # Services and parameters are served by a thread that sleeps in rcl_wait until a
        # request comes; the main thread only waits (signals interrupt that wait at once).
        executor = SingleThreadedExecutor()
        executor.add_node(node)

        def spin() -> None:
            name_os_thread('mpi08-executor')
            executor.spin()
        spinner = threading.Thread(target=spin, name='executor', daemon=True)
        spinner.start()
        try:
            node.start()
            while not stop.is_set() and not node.done.wait(0.25):
                pass
            return node.close()
        finally:
            executor.shutdown()
            spinner.join()


def main(argv: list[str] | None = None) -> None:
    """Entry point."""
    node_main(parser(), run, argv)


if __name__ == '__main__':
    main()
