"""The one stamp rule: frame index to header stamp, in exact integer nanoseconds.

Frame ``f`` (absolute, 0-based) in loop pass ``p`` of a played range of ``N``
frames is stamped ``origin + (p*N + f) / fps``. A frame's stamp therefore does not
depend on where playback or conversion started, stamps never go backwards across
loop passes, and a subscriber recovers the frame as
``f = start + (round((stamp - origin) * fps) - start) mod N``. Stamps are computed
from the origin for every frame (never accumulated), so at 40 fps they are exactly
25 000 000 ns apart.

``convert`` uses a fixed origin (``--stamp-origin``, default 2010-06-01T00:00:00Z)
so the same inputs give the same file; the playback node picks the origin that
stamps its first played frame with the node's clock at start.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time

#: Default origin of offline conversions: 2010-06-01T00:00:00Z (CVPR 2010), fixed
#: so that the same inputs give the same file, and far from 0.
DEFAULT_ORIGIN_NS = 1_275_350_400 * 1_000_000_000
NS_PER_S = 1_000_000_000
#: The rule in words, for take_info and the README.
STAMP_RULE = ('frame f (absolute, 0-based) in loop pass p of a played range of N frames is '
              'stamped stamp_origin_ns + (p*N + f) / fps, in integer nanoseconds; so '
              'f = first_frame + (round((stamp - stamp_origin_ns) * fps / 1e9) - first_frame) '
              'mod N, with N = last_frame - first_frame + 1')


def frame_offset_ns(frames: int, fps: float) -> int:
    """Nanoseconds spanned by ``frames`` frame periods."""
    if float(fps).is_integer() and NS_PER_S % int(fps) == 0:
        return frames * (NS_PER_S // int(fps))  # exact: 25 000 000 ns at 40 fps
    return round(frames * NS_PER_S / fps)


def frame_stamp_ns(origin_ns: int, frame: int, fps: float, loop_pass: int = 0,
                   frames_per_pass: int = 0) -> int:
    """Stamp (ns) of frame ``frame`` (absolute index) in loop pass ``loop_pass``."""
    return origin_ns + frame_offset_ns(loop_pass * frames_per_pass + frame, fps)


def origin_for(first_stamp_ns: int, first_frame: int, fps: float) -> int:
    """The origin that stamps ``first_frame`` (pass 0) with ``first_stamp_ns``."""
    return first_stamp_ns - frame_offset_ns(first_frame, fps)


def frame_of(stamp_ns: int, origin_ns: int, fps: float, first_frame: int,
             last_frame: int) -> int:
    """The frame index a stamp names (the inverse of :func:`frame_stamp_ns`)."""
    frames = last_frame - first_frame + 1
    count = round((stamp_ns - origin_ns) * fps / NS_PER_S)
    return first_frame + (count - first_frame) % frames


#: How far a stamp may be from a frame's stamp and still name it (ns): a tracker echoes the
#: frame's header, or computes the stamp in floating point.
STAMP_TOLERANCE_NS = 1_000_000


def frame_at(stamp_ns: int, origin_ns: int, fps: float, first_frame: int, last_frame: int,
             tolerance_ns: int = STAMP_TOLERANCE_NS) -> int | None:
    """The frame a stamp names, or None when it names none.

    Unlike :func:`frame_of`, which maps any stamp into the played range, a stamp before the
    first frame's stamp (``/tf_static``'s zero, a wall clock against another origin) or more
    than ``tolerance_ns`` from every frame's stamp names no frame.
    """
    count = round((stamp_ns - origin_ns) * fps / NS_PER_S)
    if count < first_frame or abs(stamp_ns - origin_ns - frame_offset_ns(count, fps)) > \
            tolerance_ns:
        return None
    return frame_of(stamp_ns, origin_ns, fps, first_frame, last_frame)


def time_msg(stamp_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)
