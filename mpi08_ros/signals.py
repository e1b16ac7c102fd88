"""The process-wide stop flag and closed-pipe guards every command installs first.

They go in before any heavy import: stop on a flag, not an exception, and treat a closed
stdout as the end of the reader, not as an error.

* **Signals.** SIGINT and SIGTERM only set :data:`STOP` (and remember which came first).
  No ``KeyboardInterrupt`` is ever raised into arbitrary code -- inside numpy, a lock, the
  MCAP writer's thread hand-over -- so the work stops where it checks the flag, at a frame
  boundary (:func:`checkpoint`), and removes what it had begun to write. Installed by the
  console scripts' first import (:mod:`mpi08_ros.cli.main`), so a signal during the start-up
  imports is handled too; the nodes take :data:`STOP` as their stop event.
* **Closed pipes.** ``mpi08 info DB --json | head`` closes our stdout early. Writes to a
  closed stdout or stderr are then dropped (the descriptor is pointed at /dev/null, so the
  interpreter's last flush is quiet too) and the command finishes as usual, as
  ``ros2 topic echo | head`` does: no ``BrokenPipeError`` traceback, the exit status of the
  work.

Standard library only (a foundation module, like :mod:`mpi08_ros.errors`): it runs before
numpy, rclpy or the dataset layer load.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Any

from mpi08_ros.errors import Interrupted

#: Set by SIGINT or SIGTERM: every command's frame loop checks it.
STOP = threading.Event()
_received: list[int] = []
#: The signals that stop a command.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _on_signal(signum: int, frame: Any) -> None:
    if not _received:
        _received.append(signum)
    STOP.set()


def install() -> None:
    """Install the stop handlers and the closed-pipe guards (idempotent). Call it first."""
    if threading.current_thread() is threading.main_thread():
        for signum in STOP_SIGNALS:
            signal.signal(signum, _on_signal)
    for name in ('stdout', 'stderr'):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, ClosedPipeGuard):
            setattr(sys, name, ClosedPipeGuard(stream))


def _raise(signum: int, frame: Any) -> None:
    if not _received:
        _received.append(signum)
    STOP.set()
    raise Interrupted(signum)


def interrupt_at_once() -> None:
    """Make a stop signal raise at once, for a command that writes nothing (``info``).

    From now on a stop signal raises :class:`~mpi08_ros.errors.Interrupted` where the
    main thread is, so reading a large database stops at once; there is nothing to clean
    up. A signal already received (during the imports) raises it now.
    """
    if threading.current_thread() is threading.main_thread():
        for signum in STOP_SIGNALS:
            signal.signal(signum, _raise)
    checkpoint()


def ignore_stop_signals() -> None:
    """Ignore SIGINT and SIGTERM once the work is over.

    A late SIGINT or SIGTERM must not kill the interpreter's exit (Python restores the
    default handlers of its own ones while it finalises). Only the main thread can set
    the handlers; called from another thread, this does nothing.
    """
    if threading.current_thread() is threading.main_thread():
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


def stop_signal() -> int | None:
    """The first stop signal received, or None."""
    return _received[0] if _received else None


def exit_code() -> int:
    """The exit code of an interrupted command: 128 + the signal.

    That is 130 for SIGINT and 143 for SIGTERM, as a shell reports a process the signal
    ended.
    """
    return 128 + (stop_signal() or signal.SIGINT)


def checkpoint(*_: Any) -> None:
    """Raise :class:`~mpi08_ros.errors.Interrupted` if a stop was asked for.

    It is called at frame boundaries (it takes and ignores a progress callback's
    arguments).
    """
    if STOP.is_set():
        raise Interrupted(stop_signal())


class ClosedPipeGuard:
    """A text stream whose writes are dropped once its reader has gone (EPIPE).

    Everything else is the wrapped stream's (``isatty``, ``fileno``, ``encoding``, ...).
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self.closed_by_reader = False

    def write(self, text: str) -> int:
        """Write, or drop the text once the reader has gone."""
        if not self.closed_by_reader:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._reader_gone()
        return len(text)

    def flush(self) -> None:
        """Flush, quietly once the reader has gone."""
        if not self.closed_by_reader:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._reader_gone()

    def _reader_gone(self) -> None:
        self.closed_by_reader = True
        try:  # what is still buffered, and the interpreter's flush at exit, go nowhere
            devnull = os.open(os.devnull, os.O_WRONLY)
            try:
                os.dup2(devnull, self._stream.fileno())
            finally:
                os.close(devnull)
        except (OSError, ValueError, AttributeError):  # a stream without a descriptor
            pass

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)
