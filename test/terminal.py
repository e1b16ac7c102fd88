"""Run a command with its stderr on a pseudo-terminal, as a user sees its progress bar."""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import subprocess
import termios
from collections.abc import Sequence


def run_on_a_terminal(command: Sequence[str], *, columns: int = 100, timeout: float = 120,
                      env: dict | None = None) -> tuple[int, str, str]:
    """``(exit code, what the terminal showed, stdout)``: stderr goes to a 24 x ``columns``
    pseudo-terminal (so tqdm draws its bar), stdout to a pipe."""
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack('HHHH', 24, columns, 0, 0))
    process = subprocess.Popen(list(command), stdout=subprocess.PIPE, stderr=follower,
                               text=True, env=env)
    os.close(follower)
    shown = b''
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:  # EIO: the last writer of the terminal closed it
            break
        if not data:
            break
        shown += data
    os.close(leader)
    assert process.stdout is not None
    stdout = process.stdout.read()
    return process.wait(timeout), shown.decode(errors='replace'), stdout
