"""Timing figures of a playback: achieved rate and lateness percentiles."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class PlaybackStats:
    """Collects per-frame lateness (seconds after the deadline publishing began) and
    the time spent playing (paused time and stepped frames do not count)."""

    late_threshold: float
    lateness: list[float] = field(default_factory=list)
    _playing_seconds: float = 0.0
    _intervals: int = 0
    _previous: float | None = None

    def record(self, deadline: float, began: float, *, continuous: bool = True) -> None:
        """One frame published; ``began`` and ``deadline`` on the same monotonic clock.

        ``continuous``: the frame followed the previous one on schedule (no pause or
        step in between), so the gap between them was spent playing.
        """
        self.lateness.append(max(began - deadline, 0.0))
        if continuous and self._previous is not None:
            self._playing_seconds += began - self._previous
            self._intervals += 1
        self._previous = began

    @property
    def frames(self) -> int:
        """Frames published."""
        return len(self.lateness)

    @property
    def late_frames(self) -> int:
        """Frames that began later than the threshold after their deadline."""
        return sum(1 for value in self.lateness if value > self.late_threshold)

    def achieved_fps(self) -> float:
        """Frames per second while playing (pauses excluded)."""
        return self._intervals / self._playing_seconds if self._playing_seconds > 0 else 0.0

    def percentile_ms(self, q: float) -> float:
        """A lateness percentile in milliseconds."""
        return float(np.percentile(self.lateness, q) * 1e3) if self.lateness else 0.0

    def summary(self, target_fps: float) -> str:
        """The one-line summary logged at the end."""
        return (f'played {self.frames} frames: {self.achieved_fps():.2f} fps achieved (target '
                f'{target_fps:.2f}), lateness p50 {self.percentile_ms(50):.2f} ms, p99 '
                f'{self.percentile_ms(99):.2f} ms, max {self.percentile_ms(100):.2f} ms, '
                f'{self.late_frames} frames late by more than '
                f'{self.late_threshold * 1e3:.1f} ms')
