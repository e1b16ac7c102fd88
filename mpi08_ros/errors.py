"""The package's one error family.

Everything a user can cause -- a bad file, a bad option, an output that cannot be
written -- raises a subclass of :class:`Mpi08Error`. The commands and the playback
node catch this root only: it becomes one line and exit code 1. Any other
exception is a bug and keeps its traceback.

Pure Python (no ROS, no numpy), so every layer can import it.
"""

from __future__ import annotations

from pathlib import Path


class Mpi08Error(Exception):
    """Root of every error mpi08_ros raises for bad input, options or outputs."""


class OptionError(Mpi08Error, ValueError):
    """An option or parameter value outside what is allowed.

    Attributes:
        name: the option's name as the Python API and ROS spell it (``up_axis``).
        problem: what is wrong, in words, without the name.
    """

    def __init__(self, name: str, problem: str) -> None:
        self.name = name
        self.problem = problem
        super().__init__(f'{name}: {problem}')


class OutputError(Mpi08Error):
    """An output file could not be written, or writing it was refused.

    The message names the path (and, for a refused path, the input it would
    overwrite).
    """

    def __init__(self, path: Path | str, what: str) -> None:
        self.path = Path(path)
        self.what = what
        super().__init__(what)


class InputError(Mpi08Error):
    """A file given to a command that is not part of a take cannot be used.

    A tracker's recording without what is asked of it, of another take, ...: the message
    names the file and what is wrong or missing.
    """

    def __init__(self, path: Path | str, what: str) -> None:
        self.path = Path(path)
        self.what = what
        super().__init__(f'{path}: {what}')


class SchemaError(Mpi08Error):
    """A message type's definition is not installed (a broken ROS installation)."""


class Interrupted(Exception):
    """The work was stopped on request (SIGINT or SIGTERM), at a frame boundary.

    Not an :class:`Mpi08Error`: nothing was wrong with the input. Whatever the work had
    begun to write was removed before this was raised (a live recording is finalised
    instead, see the playback node).

    Attributes:
        signum: the signal that asked for the stop (None if not a signal).
    """

    def __init__(self, signum: int | None = None) -> None:
        self.signum = signum
        super().__init__('interrupted')
