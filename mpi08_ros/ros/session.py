"""What every node command shares: rclpy start-up, one-line start-up errors, early ``--help``.

It starts rclpy without its own signal handlers (our stop flag stays in charge), and
answers ``--help`` before ROS starts.
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

from mpi08_ros import signals
from mpi08_ros.errors import Mpi08Error, OptionError

if TYPE_CHECKING:
    from rclpy.node import Node

NodeT = TypeVar('NodeT', bound='Node')


@contextmanager
def ros_session(argv: Sequence[str], node_name: str) -> Iterator[tuple[threading.Event, Any]]:
    """Initialise rclpy from ``argv`` without its own signal handlers; yield ``(stop, logger)``.

    SIGINT and SIGTERM keep setting the command's stop flag
    (:data:`mpi08_ros.signals.STOP`, installed before the imports), so the node finishes
    its frame and closes its outputs before rclpy shuts down (at the end of the ``with``).
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(argv), signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield signals.STOP, rclpy.logging.get_logger(node_name)
    finally:
        rclpy.try_shutdown()


@contextmanager
def created_node(build: Callable[[], NodeT], logger: Any) -> Iterator[NodeT | None]:
    """The node built by ``build``, destroyed at the end; or None if it cannot start.

    Then why it cannot start is logged first, in one line (a bad parameter names itself; a
    bad take names the file and line).
    """
    node = None
    try:
        node = build()
    except OptionError as exc:
        logger.error(f'parameter {exc.name}: {exc.problem}')
    except Mpi08Error as exc:
        logger.error(str(exc))
    try:
        yield node
    finally:
        if node is not None:
            node.destroy_node()


def node_main(parser: argparse.ArgumentParser, run: Callable[[list[str]], int],
              argv: Sequence[str] | None = None) -> NoReturn:
    """Entry point of a node command: parse the non-ROS arguments, then ``run``.

    ``--help`` and usage errors (exit 2) come from the non-ROS arguments, then ``run`` is
    called with the whole command line (ROS arguments too).
    """
    from rclpy.utilities import remove_ros_args

    signals.install()  # a no-op after mpi08_ros.cli.main; not when called from Python
    args = list(sys.argv if argv is None else argv)
    parser.parse_args(remove_ros_args(args)[1:])
    sys.exit(run(args))
