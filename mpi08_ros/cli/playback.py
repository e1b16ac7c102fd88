"""``playback``: the rclpy node that plays a take as live topics.

Usage: ``playback [--ros-args -p take_dir:=... -p rate:=2.0 ...]`` or
``ros2 run mpi08_ros playback --ros-args ...``. Ctrl-C / SIGTERM stop cleanly
(the current frame is finished and a recording finalised) with exit 0; a bad
parameter, an invalid take or an output that cannot be written is logged in one
line and exits 1.
"""

from __future__ import annotations

import argparse
import os
import threading
from collections.abc import MutableMapping, Sequence
from pathlib import Path

from ..options import PLAYBACK_PARAMETERS, Option, describe_value
from ._common import EXIT_ERROR
from ._ros import created_node, node_main, ros_session


def _default_text(option: Option) -> str:
    return f"'{option.default}'" if option.kind == 'string' else describe_value(option.default)


def parameter_table(options: Sequence[Option] = PLAYBACK_PARAMETERS) -> str:
    """The parameter table of a node's ``--help`` (``playback``'s by default): one line per
    parameter."""
    lines = []
    for option in options:
        allowed = f' [{" | ".join(option.choices)}]' if option.choices else ''
        lines.append(f'  {option.name:<30} {option.kind:<12} default {_default_text(option):<14} '
                     f'{option.help}{allowed}')
    return '\n'.join(lines) + '\n'


def parser() -> argparse.ArgumentParser:
    """The non-ROS command line (only --help); parameters come as ROS arguments."""
    return argparse.ArgumentParser(
        prog='playback', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Play an MPI08 take as ROS 2 topics (IMU, camera_info, silhouettes, mesh) '
        'at its frame rate, like ros2 bag play.',
        epilog='parameters (--ros-args -p name:=value):\n' + parameter_table() +
        '\nservices: ~/pause ~/resume ~/toggle_paused ~/step (std_srvs/srv/Trigger)')


_DDS_SETTINGS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
                 'FASTDDS_BUILTIN_TRANSPORTS')


def configure_fastdds(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Use our large-shared-memory Fast DDS profile unless the user configured DDS.

    Returns the profile path when it was applied. Must run before rclpy.init.
    """
    if environ.get('MPI08_ROS_FASTDDS_PROFILE', '1').lower() in ('0', 'false', 'no', 'off'):
        return None
    if environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return None
    if any(environ.get(name) for name in _DDS_SETTINGS):
        return None
    profile = Path(__file__).resolve().parents[1] / 'playback' / 'fastdds_large_data.xml'
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    return str(profile)


def run(argv: list[str]) -> int:
    """Start rclpy and the node, spin until the take ends or a signal arrives."""
    from rclpy.executors import SingleThreadedExecutor

    from ..playback.node import NODE_NAME, PlaybackNode, name_os_thread

    configure_fastdds()
    with ros_session(argv, NODE_NAME) as (stop, logger), \
            created_node(lambda: PlaybackNode(stop=stop), logger) as node:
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
