"""Frame index to header stamp: exact integer nanoseconds, never 0.

Frame ``i`` of a playback starting at ``start`` gets ``origin + (i - start) / fps``;
each loop pass adds the played range's length, so stamps never go backwards.
Stamps are computed from the origin for every frame (never accumulated), so at
40 fps they are exactly 25 000 000 ns apart.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time

#: Default origin of offline conversions: 2010-06-01T00:00:00Z (CVPR 2010), fixed
#: so that the same inputs give the same file, and far from 0.
DEFAULT_ORIGIN_NS = 1_275_350_400 * 1_000_000_000
NS_PER_S = 1_000_000_000


def frame_offset_ns(frames_since_start: int, fps: float) -> int:
    """Nanoseconds from the first played frame to one ``frames_since_start`` later."""
    if float(fps).is_integer() and NS_PER_S % int(fps) == 0:
        return frames_since_start * (NS_PER_S // int(fps))  # exact: 25 000 000 ns at 40 fps
    return round(frames_since_start * NS_PER_S / fps)


def frame_stamp_ns(origin_ns: int, index: int, start: int, fps: float,
                   loop_pass: int = 0, frames_per_pass: int = 0) -> int:
    """Stamp (ns) of frame ``index`` in loop pass ``loop_pass`` (0-based)."""
    return origin_ns + frame_offset_ns(loop_pass * frames_per_pass + index - start, fps)


def time_msg(stamp_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)
