"""Exact-time pairing of several topics' messages, and a mailbox for a slower worker.

Messages of several topics are paired by identical stamp, and the newest complete set is
handed to a slower worker. Pure Python (no ROS): the node feeds them.

:class:`ExactTimeSync` does what ``message_filters.TimeSynchronizer`` does (that
package is not on PyPI): it buffers messages per stamp and emits a stamp's set as
soon as every wanted key has delivered it. It relies on what DDS gives a reliable
subscription: each topic's messages arrive in publication order. So once a newer
stamp is complete, an older incomplete one can never complete (every topic has
already delivered past it) and is dropped, and the buffer holds at most
``max_pending`` stamps (the oldest is dropped beyond that). A message for a stamp
at or before the newest emitted or dropped one is late and dropped.

:class:`Newest` is a one-slot mailbox between the callbacks and the worker: a
put replaces a set the worker has not taken yet, and counts it as skipped, so
the worker always carves the newest complete frame and never falls behind.
"""

from __future__ import annotations

import threading
from collections.abc import Hashable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

T = TypeVar('T')

#: Default bound on buffered incomplete stamps (10 frames: 250 ms at 40 fps).
MAX_PENDING = 10


@dataclass(frozen=True)
class Synced:
    """One stamp's messages, one per wanted key.

    Attributes:
        stamp_ns: the shared header stamp, integer nanoseconds.
        messages: key -> message, every wanted key present.
    """

    stamp_ns: int
    messages: Mapping[Hashable, Any]


class ExactTimeSync:
    """Emit the messages of all ``keys`` that share a stamp (see the module docstring).

    Not thread-safe: call :meth:`add` from one thread (an rclpy executor's).

    Args:
        keys: the wanted keys, e.g. ``(view, 'camera_info')`` per topic; at least one.
        max_pending: most incomplete stamps buffered.

    Attributes:
        emitted: complete stamps returned by :meth:`add`.
        dropped: incomplete stamps given up (a newer stamp completed first, or the
            buffer was full).
        late: messages for a stamp already emitted or dropped (or a duplicate).
    """

    def __init__(self, keys: Iterable[Hashable], max_pending: int = MAX_PENDING) -> None:
        self.keys = frozenset(keys)
        if not self.keys:
            raise ValueError('an exact-time synchroniser needs at least one key')
        if max_pending < 1:
            raise ValueError(f'max_pending must be at least 1, not {max_pending}')
        self.max_pending = max_pending
        self._pending: dict[int, dict[Hashable, Any]] = {}
        self._watermark: int | None = None  # newest stamp emitted or dropped
        self.emitted = 0
        self.dropped = 0
        self.late = 0

    @property
    def pending(self) -> int:
        """Incomplete stamps buffered now."""
        return len(self._pending)

    def add(self, key: Hashable, stamp_ns: int, message: Any) -> Synced | None:
        """Buffer one message; the complete set of its stamp if this completed it.

        Raises:
            KeyError: ``key`` is not one of the wanted keys (a wiring bug).
        """
        if key not in self.keys:
            raise KeyError(f'{key!r} is not synchronised here')
        if self._watermark is not None and stamp_ns <= self._watermark:
            self.late += 1
            return None
        slot = self._pending.get(stamp_ns)
        if slot is None:
            slot = self._pending[stamp_ns] = {}
            while len(self._pending) > self.max_pending:
                self._drop(min(self._pending))
            if stamp_ns not in self._pending:  # older than every buffered stamp: dropped
                return None
        elif key in slot:
            self.late += 1  # a duplicate: keep the first
            return None
        slot[key] = message
        if len(slot) < len(self.keys):
            return None
        del self._pending[stamp_ns]
        for older in [stamp for stamp in self._pending if stamp < stamp_ns]:
            del self._pending[older]
            self.dropped += 1
        self._watermark = stamp_ns
        self.emitted += 1
        return Synced(stamp_ns, slot)

    def _drop(self, stamp_ns: int) -> None:
        del self._pending[stamp_ns]
        self.dropped += 1
        if self._watermark is None or stamp_ns > self._watermark:
            self._watermark = stamp_ns


class Newest(Generic[T]):
    """A one-slot mailbox: :meth:`put` replaces what was not taken yet.

    Thread-safe: callbacks put, one worker takes.

    Attributes:
        replaced: items overwritten before the worker took them, plus the one left
            when :meth:`close` was called (the frames that were skipped).
    """

    def __init__(self) -> None:
        self._ready = threading.Condition()
        self._item: T | None = None
        self._closed = False
        self.replaced = 0

    def put(self, item: T) -> bool:
        """Offer the newest item; True if it replaced one not taken yet.

        Once closed, every item is dropped and counted as replaced.
        """
        with self._ready:
            if self._closed:
                self.replaced += 1
                return True
            replaced = self._item is not None
            self.replaced += int(replaced)
            self._item = item
            self._ready.notify()
            return replaced

    def take(self, timeout: float | None = None) -> T | None:
        """The newest item, waiting up to ``timeout`` seconds; None on timeout or once closed.

        A ``timeout`` of None waits until one comes or :meth:`close`.
        """
        with self._ready:
            self._ready.wait_for(lambda: self._item is not None or self._closed, timeout)
            if self._closed:
                return None
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        """Wake the worker for good; an item not taken yet counts as replaced."""
        with self._ready:
            if not self._closed and self._item is not None:
                self.replaced += 1
                self._item = None
            self._closed = True
            self._ready.notify_all()
