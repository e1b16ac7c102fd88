"""One status line on a terminal, rewritten in place at most 4 times a second.

Only where stderr is a terminal: a log file or a pipe never gets it. Written straight to
the file descriptor (as rclpy's logger writes its lines), each time as carriage return,
the text, and erase-to-end-of-line, so a log line printed meanwhile is overwritten only
until the next refresh; :meth:`StatusLine.clear` erases it for good at the end.
"""

from __future__ import annotations

import os
import time

#: Seconds between two refreshes.
REFRESH_S = 0.25


def status_text(*, frame: int | None, last_frame: int, seconds: float, duration: float,
                rate: float, state: str, late: int) -> str:
    """The status line: frame / last frame, dataset time / duration, rate, state, late."""
    shown = '-' if frame is None else str(frame)
    return (f'frame {shown}/{last_frame}  {seconds:7.2f}/{duration:.2f} s  rate {rate:g}  '
            f'{state}  {late} late')


class StatusLine:
    """The line, on ``fd`` (stderr) if it is a terminal and ``enabled``."""

    def __init__(self, enabled: bool, fd: int = 2) -> None:
        self._fd = fd
        self.enabled = enabled and os.isatty(fd)
        self._shown = False
        self._last = 0.0

    def due(self) -> bool:
        """Whether a refresh is due (4 Hz)."""
        return self.enabled and time.monotonic() - self._last >= REFRESH_S

    def show(self, text: str) -> None:
        """Rewrite the line with ``text``."""
        if not self.enabled:
            return
        self._last = time.monotonic()
        self._write(f'\r{text}\x1b[K')
        self._shown = True

    def clear(self) -> None:
        """Erase the line (before the last log lines)."""
        if self.enabled and self._shown:
            self._write('\r\x1b[K')
            self._shown = False

    def _write(self, text: str) -> None:
        try:
            os.write(self._fd, text.encode())
        except OSError:  # the terminal went away
            self.enabled = False
