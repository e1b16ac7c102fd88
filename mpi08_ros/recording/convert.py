"""Offline conversion of a take to MCAP: the same topics, bytes and stamps as playback."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..dataset import Take, frame_range
from ..errors import OptionError
from ..mapping import names
from ..mapping.stamps import DEFAULT_ORIGIN_NS, frame_stamp_ns
from ..mapping.stream import TakeStream
from ..options import COMPRESSION, END_FRAME, START_FRAME, StreamOptions
from .recorder import (
    RecordingSummary,
    TakeRecorder,
    calibration_attachments,
    provenance,
    recorded_topics,
)


@dataclass(frozen=True)
class ConvertOptions:
    """How to convert.

    Attributes:
        start_frame, end_frame: inclusive frame range (-1 = the last frame).
        compression: chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
        stamp_origin_ns: header stamp of the first converted frame (fixed default,
            2010-06-01T00:00:00Z, so conversions are deterministic).
        stream: naming and QoS of the topics (as the node offers them).
        include_tf: write ``/tf_static`` where tf2_msgs is available.
        chunk_crc, zstd_level, chunk_size, background: MCAP writer tuning.
    """

    start_frame: int = START_FRAME.default
    end_frame: int = END_FRAME.default
    compression: str = COMPRESSION.default
    stamp_origin_ns: int = DEFAULT_ORIGIN_NS
    stream: StreamOptions = StreamOptions()
    include_tf: bool = True
    chunk_crc: bool = True
    zstd_level: int = 1
    chunk_size: int = 4 << 20
    background: bool = True


def convert_take(take: Take, out_path: Path | str, options: ConvertOptions = ConvertOptions(),
                 progress: Callable[[int], None] | None = None) -> RecordingSummary:
    """Write frames ``start..end`` of ``take`` to ``out_path`` (atomically).

    Static (latched) topics are written once, stamped like the first frame,
    before it; every frame's messages share one stamp, ``origin + k / fps``;
    log time = publish time = that stamp.

    Args:
        progress: called with the number of frames done after each frame.
    """
    start, end = frame_range(take.num_frames, options.start_frame, options.end_frame)
    if options.stamp_origin_ns <= 0:
        raise OptionError('stamp_origin', 'must be after 1970 (stamps are never 0)')
    stream = TakeStream(take, options.stream, include_tf=options.include_tf)
    topics = recorded_topics(stream.topics, [names.absolute(t.name) for t in stream.topics],
                             options.stream.qos_depth)
    origin = options.stamp_origin_ns
    recorder = TakeRecorder(
        out_path, topics,
        metadata=provenance(take, start_frame=start, end_frame=end,
                            world_frame=options.stream.world_frame),
        attachments=calibration_attachments(take), attachment_time=origin,
        compression=options.compression, chunk_crc=options.chunk_crc,
        zstd_level=options.zstd_level, chunk_size=options.chunk_size,
        background=options.background, protect=take.inputs)
    try:
        for topic, data in stream.static_messages(origin):
            recorder.write(topic, data, origin)
        for done, index in enumerate(range(start, end + 1), 1):
            stamp = frame_stamp_ns(origin, index, start, take.fps)
            # Silhouettes are decoded straight into the MCAP chunk: written once.
            stream.write_frame(
                index, stamp,
                lambda topic, data, stamp=stamp: recorder.write(topic, data, stamp),
                lambda topic, length, stamp=stamp: recorder.reserve(topic, length, stamp))
            if progress is not None:
                progress(done)
        return recorder.finish()
    except BaseException:
        recorder.abort()
        raise
