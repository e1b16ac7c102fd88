"""Timing figures of a playback: achieved rate and lateness percentiles, in bounded memory.

A looping playback runs for days, so lateness is not kept per frame: the whole run
goes into a histogram with 2 %-wide bins (percentiles to within 1 %), and only the
current loop pass keeps its values (for the pass line a looping node logs).
"""

from __future__ import annotations

import math

import numpy as np

#: Lateness below this (seconds) falls in the first bin.
_FLOOR_S = 1e-5
#: Width ratio of the histogram bins above the floor.
_RATIO = 1.02
_BINS = 1 + math.ceil(math.log(1e4 / _FLOOR_S) / math.log(_RATIO))  # up to ~3 hours
_LOG_RATIO = math.log(_RATIO)


def _bin(seconds: float) -> int:
    if seconds < _FLOOR_S:
        return 0
    return min(1 + int(math.log(seconds / _FLOOR_S) / _LOG_RATIO), _BINS - 1)


def _bin_value(index: int) -> float:
    """A representative lateness of bin ``index`` (its geometric middle; 0 for the first)."""
    if index == 0:
        return 0.0
    return _FLOOR_S * _RATIO ** (index - 0.5)


class _Window:
    """Frames and playing time between two points (a whole run, or one loop pass)."""

    __slots__ = ('frames', 'intervals', 'seconds', 'late', 'maximum', 'target_frames')

    def __init__(self) -> None:
        self.frames = 0
        self.intervals = 0
        self.seconds = 0.0
        self.late = 0
        self.maximum = 0.0
        self.target_frames = 0.0  # sum over playing intervals of target fps x seconds

    def fps(self) -> float:
        return self.intervals / self.seconds if self.seconds > 0 else 0.0


class PlaybackStats:
    """Collects per-frame lateness and the time spent playing.

    Lateness is how many seconds after the deadline publishing began; paused time and
    stepped frames do not count as playing.

    Args:
        late_threshold: frames later than this (seconds) count as late.
        target_fps: the frame rate asked for at the start (what the summary says before
            any frame was played).
    """

    def __init__(self, late_threshold: float, target_fps: float = 0.0) -> None:
        self.late_threshold = late_threshold
        self._counts = np.zeros(_BINS, np.int64)
        self._all = _Window()
        self._pass = _Window()
        self._pass_lateness: list[float] = []
        self._previous: float | None = None
        self._last_target = target_fps
        #: Frames whose publication waited for the tracker's echo (lock-step), and waits
        #: that ended by ``pace_timeout``.
        self.paced = 0
        self.pace_timeouts = 0

    def record(self, deadline: float, began: float, *, continuous: bool = True,
               target_fps: float = 0.0) -> None:
        """One frame published; ``began`` and ``deadline`` on the same monotonic clock.

        ``continuous``: the frame followed the previous one on schedule (no pause or
        step in between), so the gap between them was spent playing. ``target_fps``: the
        frame rate asked for then (fps x rate), averaged over playing time in the summary.
        """
        self._last_target = target_fps or self._last_target
        lateness = max(began - deadline, 0.0)
        self._counts[_bin(lateness)] += 1
        self._pass_lateness.append(lateness)
        for window in (self._all, self._pass):
            window.frames += 1
            window.maximum = max(window.maximum, lateness)
            if lateness > self.late_threshold:
                window.late += 1
            if continuous and self._previous is not None:
                window.seconds += began - self._previous
                window.intervals += 1
                window.target_frames += target_fps * (began - self._previous)
        self._previous = began

    @property
    def frames(self) -> int:
        """Frames published."""
        return self._all.frames

    @property
    def intervals(self) -> int:
        """Gaps between consecutive frames spent playing (a pause or step breaks one)."""
        return self._all.intervals

    @property
    def late_frames(self) -> int:
        """Frames that began later than the threshold after their deadline."""
        return self._all.late

    def achieved_fps(self) -> float:
        """Frames per second while playing (pauses excluded)."""
        return self._all.fps()

    def target_fps(self) -> float:
        """The frame rate asked for, averaged over playing time (it follows rate changes).

        Before any playing interval, it is the last target asked for.
        """
        window = self._all
        return window.target_frames / window.seconds if window.seconds > 0 else \
            self._last_target

    def percentile_ms(self, q: float) -> float:
        """A lateness percentile in milliseconds (to within 1 %; q = 100: the maximum)."""
        if not self._all.frames:
            return 0.0
        if q >= 100:
            return self._all.maximum * 1e3
        rank = q / 100 * (self._all.frames - 1)
        index = int(np.searchsorted(np.cumsum(self._counts), math.floor(rank) + 1))
        return min(_bin_value(index), self._all.maximum) * 1e3

    def summary(self, pace_topic: str = '') -> str:
        """The one-line summary logged at the end.

        With ``pace_topic``, it also says how many frames waited for the tracker, and how
        many waits timed out.
        """
        line = (f'played {self.frames} frames: {self.achieved_fps():.2f} fps achieved (target '
                f'{self.target_fps():.2f}), lateness p50 {self.percentile_ms(50):.2f} ms, p99 '
                f'{self.percentile_ms(99):.2f} ms, max {self.percentile_ms(100):.2f} ms, '
                f'{self.late_frames} frames late by more than '
                f'{self.late_threshold * 1e3:.1f} ms')
        if pace_topic:
            line += (f'; {self.paced} frames paced by {pace_topic}, {self.pace_timeouts} '
                     f'timeouts')
        return line

    def end_pass(self, loop_pass: int) -> str:
        """The line of a finished loop pass (its own frames, exact percentiles).

        The next frames count towards the next pass.
        """
        window, lateness = self._pass, np.asarray(self._pass_lateness) * 1e3
        p50, p99 = np.percentile(lateness, (50, 99)) if len(lateness) else (0.0, 0.0)
        line = (f'pass {loop_pass}: {window.frames} frames, {window.fps():.2f} fps, lateness '
                f'p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {window.maximum * 1e3:.2f} ms, '
                f'{window.late} late')
        self._pass = _Window()
        self._pass_lateness = []
        return line
