"""The entry point of every command: stop handlers first, then the verb.

The console scripts import this module before anything else of the package, so
:func:`mpi08_ros.cli.startup.install` runs before numpy, rclpy or the dataset layer are
imported: a Ctrl-C or SIGTERM during the start-up imports is a stop like any other.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from . import startup

startup.install()

#: verb -> the module of mpi08_ros.cli that implements it (its ``main(argv)``).
VERBS = {
    'playback': 'playback',
    'convert': 'convert',
    'info': 'info',
    'preview': 'preview',
    'visual_hull': 'visual_hull',
    'make_demo_take': 'make_demo_take',
}


def run_verb(verb: str, argv: Sequence[str] | None = None) -> None:
    """Run one verb's ``main`` with ``argv`` (None: this process's arguments)."""
    try:
        module = importlib.import_module(f'.{VERBS[verb]}', __package__)
        module.main(None if argv is None else list(argv))
    finally:
        startup.ignore_stop_signals()


def playback() -> None:
    """``playback``."""
    run_verb('playback')


def convert() -> None:
    """``convert``."""
    run_verb('convert')


def info() -> None:
    """``info``."""
    run_verb('info')


def preview() -> None:
    """``preview``."""
    run_verb('preview')


def visual_hull() -> None:
    """``visual_hull``."""
    run_verb('visual_hull')


def make_demo_take() -> None:
    """``make_demo_take``."""
    run_verb('make_demo_take')


if __name__ == '__main__':  # pragma: no cover
    sys.exit('use the console scripts')
