"""Keys on the terminal, as ``ros2 bag play`` has them, plus the keys a take allows.

Space toggles pause; → publishes the next frame and ← the previous one (while paused:
frames are random access here, not in a bag); ↑ and ↓ multiply and divide the rate by
1.1; Home seeks to ``start_frame``. Keys are read only when stdin is a terminal and this
process is in its foreground (not under ``ros2 launch``, in CI, or started with ``&``);
then the terminal is put in cbreak mode (keys arrive one by one, unechoed; Ctrl-C still
sends SIGINT) and always restored: on stop, at exit, after an error.
"""

from __future__ import annotations

import atexit
import os
import select
import threading
from collections.abc import Callable
from typing import Any

#: Key sequences (what a terminal sends) -> command names.
KEYS: dict[bytes, str] = {
    b' ': 'toggle_pause',
    b'\x1b[C': 'step', b'\x1bOC': 'step',
    b'\x1b[D': 'step_back', b'\x1bOD': 'step_back',
    b'\x1b[A': 'faster', b'\x1bOA': 'faster',
    b'\x1b[B': 'slower', b'\x1bOB': 'slower',
    b'\x1b[H': 'home', b'\x1bOH': 'home', b'\x1b[1~': 'home', b'\x1b[7~': 'home',
}

#: What is printed once at start (as ``ros2 bag play`` prints its key map).
KEY_MAP = ('keys: SPACE pause/resume; RIGHT next frame, LEFT previous frame (paused); '
           'UP rate x1.1, DOWN rate /1.1; HOME seek to start_frame; '
           '(parameter disable_keyboard_controls turns them off)')


def split_keys(data: bytes) -> tuple[list[str], bytes]:
    """Split bytes read from the terminal into commands and an unfinished escape sequence.

    Returns the commands in ``data`` and the unfinished escape sequence at its end, left
    over for the next read. Unknown keys are dropped.
    """
    commands = []
    while data:
        if data[:1] != b'\x1b':
            command = KEYS.get(data[:1])
            if command:
                commands.append(command)
            data = data[1:]
            continue
        for sequence in sorted((k for k in KEYS if k.startswith(b'\x1b')), key=len,
                               reverse=True):
            if data.startswith(sequence):
                commands.append(KEYS[sequence])
                data = data[len(sequence):]
                break
        else:
            if any(k.startswith(data) for k in KEYS) and len(data) < 4:
                return commands, data  # the rest of the sequence is still to come
            data = data[1:]  # an escape sequence we do not know: skip its ESC
    return commands, b''


def controls_terminal(fd: int = 0) -> bool:
    """Whether ``fd`` is a terminal whose foreground process group is this process's."""
    try:
        return os.isatty(fd) and os.tcgetpgrp(fd) == os.getpgrp()
    except OSError:
        return False


class Keyboard:
    """Reads keys from ``fd`` on a thread of its own and calls ``on_command(name)``.

    Args:
        on_command: called with each command of :data:`KEYS` (on the keyboard thread).
        fd: the terminal (stdin).
    """

    def __init__(self, on_command: Callable[[str], None], fd: int = 0) -> None:
        self._on_command = on_command
        self._fd = fd
        self._saved: Any = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name='keyboard', daemon=True)

    def start(self) -> None:
        """Put the terminal in cbreak mode and start reading keys."""
        import termios
        import tty

        self._saved = termios.tcgetattr(self._fd)
        atexit.register(self.restore)  # whatever happens, the user gets their terminal back
        tty.setcbreak(self._fd, termios.TCSANOW)
        self._thread.start()

    def _read(self) -> None:
        pending = b''
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self._fd], [], [], 0.1)
                if not ready:
                    continue
                data = os.read(self._fd, 64)
                if not data:  # the terminal went away
                    return
                commands, pending = split_keys(pending + data)
                for command in commands:
                    self._on_command(command)
        except OSError:
            return
        finally:
            self.restore()

    def stop(self) -> None:
        """Stop reading and restore the terminal (idempotent)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        self.restore()

    def restore(self) -> None:
        """Restore the terminal's mode as it was before :meth:`start`."""
        saved, self._saved = self._saved, None
        if saved is not None:
            import termios

            try:
                termios.tcsetattr(self._fd, termios.TCSADRAIN, saved)
            except (OSError, termios.error):
                pass
