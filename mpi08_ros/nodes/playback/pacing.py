"""Lock-step: the stamps a tracker echoes on ``pace_topic``, and the wait for one of them.

A tracker that finished frame f publishes a ``std_msgs/msg/Header`` with frame f's stamp;
the playback thread publishes frame f+1 only once that echo arrived (or ``pace_timeout``
passed). Pure Python: the subscription callback calls :meth:`Echoes.add`.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

#: Outcomes of :meth:`Echoes.wait_for`.
ECHOED, TIMED_OUT, CANCELLED = 'echoed', 'timed_out', 'cancelled'


class Echoes:
    """The stamps echoed so far (the latest ``keep`` of them), thread-safe."""

    def __init__(self, keep: int = 1024) -> None:
        self._order: deque[int] = deque()
        self._stamps: set[int] = set()
        self._keep = keep
        self._changed = threading.Condition()

    def add(self, stamp_ns: int) -> None:
        """A tracker echoed the frame stamped ``stamp_ns`` (integer nanoseconds)."""
        with self._changed:
            if stamp_ns not in self._stamps:
                self._order.append(stamp_ns)
                self._stamps.add(stamp_ns)
                if len(self._order) > self._keep:
                    self._stamps.discard(self._order.popleft())
            self._changed.notify_all()

    def wait_for(self, stamp_ns: int, timeout: float,
                 cancelled: Callable[[], bool] = lambda: False) -> str:
        """Wait until ``stamp_ns`` is echoed, ``timeout`` seconds pass or ``cancelled()`` is true.

        Returns :data:`ECHOED` once ``stamp_ns`` was echoed, :data:`TIMED_OUT` once
        ``timeout`` seconds passed, or :data:`CANCELLED` once ``cancelled()`` became true (a
        stop or a seek); ``cancelled`` is looked at every 50 ms.
        """
        deadline = time.monotonic() + timeout
        with self._changed:
            while stamp_ns not in self._stamps:
                if cancelled():
                    return CANCELLED
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return TIMED_OUT
                self._changed.wait(min(remaining, 0.05))
        return ECHOED
