"""When is each frame due: a pure playback clock with pause, resume, step, seek and rate.

The scheduler runs a *dataset clock*: while playing, dataset time advances at
``rate`` x wall (monotonic) time; pausing stops it, resuming restarts it where it
stopped, and a rate change re-anchors it, as rosbag2's player clock does. Frame
number ``c`` of the playback (counting across loop passes) is due when the
dataset clock reaches ``c / fps``, so every deadline is computed from one anchor
and errors never accumulate. Times are seconds from any monotonic clock; the
scheduler never reads a clock itself.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass


@dataclass(frozen=True)
class PlayItem:
    """One frame in play order.

    Attributes:
        count: frames played before it (across loop passes): its position.
        index: its frame index in the take (0-based).
        loop_pass: the 0-based pass of the played range it belongs to.
    """

    count: int
    index: int
    loop_pass: int


def play_order(start: int, end: int, loop: bool, first: int = 0) -> Iterator[PlayItem]:
    """The frames of the inclusive range ``start..end`` in the order they are played.

    Once, or (``loop``) pass after pass without end, from position ``first`` on (the
    ``count`` of the first item; after a seek it is not 0).
    """
    per_pass = end - start + 1
    count = first
    while loop or count < per_pass:
        yield PlayItem(count, start + count % per_pass, count // per_pass)
        count += 1


@dataclass
class Scheduler:
    """Playback position and timing.

    Args:
        start, end: inclusive frame range.
        fps: dataset frame rate.
        rate: speed factor (> 0).
        loop: wrap around after ``end``.
        paused: start paused.
        now: the monotonic time at construction.
    """

    start: int
    end: int
    fps: float
    rate: float
    loop: bool
    paused: bool
    now: float

    def __post_init__(self) -> None:
        if self.end < self.start:
            raise ValueError('end before start')
        if not self.rate > 0 or not self.fps > 0:
            raise ValueError('rate and fps must be > 0')
        self.played = 0  # frames published so far (across loop passes)
        self._anchor_wall = self.now
        self._anchor_data = 0.0  # dataset seconds at the anchor

    def play_order(self) -> Iterator[PlayItem]:
        """The frames this scheduler plays from its position on (see :func:`play_order`)."""
        return play_order(self.start, self.end, self.loop, self.played)

    @property
    def frames_per_pass(self) -> int:
        """Frames in one pass of the range."""
        return self.end - self.start + 1

    @property
    def finished(self) -> bool:
        """True once every frame of a non-looping playback has been played."""
        return not self.loop and self.played >= self.frames_per_pass

    @property
    def next_index(self) -> int:
        """Frame index (in the take) of the next frame."""
        return self.start + self.played % self.frames_per_pass

    @property
    def loop_pass(self) -> int:
        """0-based pass of the next frame."""
        return self.played // self.frames_per_pass

    def data_time(self, now: float) -> float:
        """Dataset seconds since the first frame, at monotonic time ``now``."""
        if self.paused:
            return self._anchor_data
        return self._anchor_data + (now - self._anchor_wall) * self.rate

    def due(self) -> float | None:
        """Monotonic deadline of the next frame; None when paused or finished."""
        if self.paused or self.finished:
            return None
        return self._anchor_wall + (self.played / self.fps - self._anchor_data) / self.rate

    def frame_done(self) -> None:
        """The next frame has been published."""
        self.played += 1

    def pause(self, now: float) -> bool:
        """Stop the dataset clock; False if already paused."""
        if self.paused:
            return False
        self._anchor_data = self.data_time(now)
        self._anchor_wall = now
        self.paused = True
        return True

    def resume(self, now: float) -> bool:
        """Restart the dataset clock where it stopped; False if not paused."""
        if not self.paused:
            return False
        self._anchor_wall = now
        self.paused = False
        return True

    def step(self, now: float) -> bool:
        """While paused, allow exactly the next frame now; False when not paused or finished.

        The caller publishes it and calls :meth:`frame_done`; the clock moves to that
        frame's time.
        """
        if not self.paused or self.finished:
            return False
        self._anchor_data = max(self._anchor_data, self.played / self.fps)
        self._anchor_wall = now
        return True

    def seek(self, index: int, now: float) -> None:
        """Make frame ``index`` (in the take, inside ``start..end``) the next one.

        It is played in the current loop pass (so its stamp follows the stamp rule of that
        pass), due at ``now`` when playing.

        Raises:
            ValueError: ``index`` outside ``start..end``.
        """
        if not self.start <= index <= self.end:
            raise ValueError(f'frame {index} is outside {self.start}..{self.end}')
        loop_pass = self.loop_pass if self.loop else 0  # a finished single pass: pass 0 again
        self.played = loop_pass * self.frames_per_pass + index - self.start
        self.restart_clock(now)

    def restart_clock(self, now: float) -> None:
        """Make the next frame due at ``now`` (e.g. once playback actually begins)."""
        self._anchor_data = self.played / self.fps
        self._anchor_wall = now

    def set_rate(self, rate: float, now: float) -> None:
        """Change speed from ``now`` on; the next deadline moves accordingly."""
        if not rate > 0:
            raise ValueError('rate must be > 0')
        self._anchor_data = self.data_time(now)
        self._anchor_wall = now
        self.rate = rate
