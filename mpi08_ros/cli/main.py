"""``mpi08 <verb>``: the one command on a virtualenv's PATH, and every executable's entry point.

The console scripts import this module before anything else of the package, so
:func:`mpi08_ros.signals.install` runs before numpy, rclpy or the dataset layer are
imported: a Ctrl-C or SIGTERM during the start-up imports is a stop like any other.

``mpi08 convert TAKE -o OUT`` runs the verb ``convert`` (as ``ros2 bag`` has verbs); in a
colcon workspace each verb is also an executable of its own, ``ros2 run mpi08_ros convert``.
A pip install puts only ``mpi08`` on the PATH, so that nothing hides ImageMagick's
``convert`` or GNU ``info`` (see setup.py).
"""

from __future__ import annotations

import difflib
import importlib
import sys
from collections.abc import Sequence

from mpi08_ros import signals

signals.install()

#: verb -> (the module of mpi08_ros.cli that implements it, what it does).
VERBS = {
    'playback': ('playback', 'play a take as live ROS 2 topics, like ros2 bag play (a node)'),
    'convert': ('convert', 'convert a take (or a whole database) to MCAP, faster than real time'),
    'info': ('info', 'inspect and validate a take, or list the takes of a database'),
    'preview': ('preview', 'draw one frame of a take as a PNG: silhouettes, hull, rig, IMUs'),
    'visual_hull': ('visual_hull', 'carve each frame\'s visual hull from a playing stream (a '
                    'node)'),
    'make_demo_take': ('make_demo_take', 'write a small synthetic take in the real formats'),
    'evaluate': ('evaluate', 'score a tracker against the IMUs and silhouettes, live (a node) or '
                 'from its recording'),
}


def usage() -> str:
    """The text of ``mpi08 --help``."""
    from mpi08_ros import __version__

    width = max(map(len, VERBS))
    lines = [f'usage: mpi08 <verb> [arguments]   (mpi08_ros {__version__})', '',
             'The MPI08 human-motion database as ROS 2 topics and MCAP recordings.', '',
             'verbs:']
    lines += [f'  {verb:<{width}}  {summary}' for verb, (_, summary) in VERBS.items()]
    lines += ['', 'mpi08 <verb> --help describes a verb. In a ROS 2 workspace the verbs are '
              'also executables:', 'ros2 run mpi08_ros <verb> ...']
    return '\n'.join(lines) + '\n'


def run_verb(verb: str, argv: Sequence[str] | None = None) -> None:
    """Run one verb's ``main`` with ``argv`` (None: this process's arguments)."""
    try:
        module = importlib.import_module(f'mpi08_ros.cli.{VERBS[verb][0]}')
        module.main(None if argv is None else list(argv))
    finally:
        signals.ignore_stop_signals()


def main(argv: Sequence[str] | None = None) -> None:
    """``mpi08 <verb> [arguments]``: exit 2 with the list of verbs for an unknown one."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ('-h', '--help'):
        sys.stdout.write(usage())
        sys.exit(0 if args else 2)
    if args[0] == '--version':
        from mpi08_ros import __version__

        print(f'mpi08_ros {__version__}')
        sys.exit(0)
    verb = args[0]
    if verb not in VERBS:
        close = difflib.get_close_matches(verb, VERBS, n=1)
        hint = f' (did you mean {close[0]}?)' if close else ''
        sys.stderr.write(f'mpi08: unknown verb {verb!r}{hint}; one of: {", ".join(VERBS)}\n')
        sys.exit(2)
    sys.argv = [f'mpi08 {verb}', *args[1:]]  # argparse names the verb in its usage lines
    run_verb(verb)


def playback() -> None:
    """``playback`` (``ros2 run mpi08_ros playback``)."""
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


def evaluate() -> None:
    """``evaluate``."""
    run_verb('evaluate')
