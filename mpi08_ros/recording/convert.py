"""Offline conversion of a take to MCAP: the same topics, bytes and stamps as playback."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from mpi08_ros.dataset import Take
from mpi08_ros.errors import OptionError
from mpi08_ros.messages import names
from mpi08_ros.messages.description import as_metadata
from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.options import (
    COMPRESSION,
    END_FRAME,
    IMAGES,
    START_FRAME,
    StreamOptions,
    TakeOptions,
)
from mpi08_ros.recording.recorder import (
    RecordingSummary,
    TakeRecorder,
    calibration_attachments,
    recorded_topics,
)


@dataclass(frozen=True)
class ConvertOptions:
    """How to convert.

    Attributes:
        start_frame, end_frame: inclusive frame range (-1 = the last frame).
        compression: chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
        images: which silhouettes: ``raw`` (sensor_msgs/Image, default), ``compressed``
            (sensor_msgs/CompressedImage, PNG) or ``both``.
        stamp_origin_ns: header stamp of the first converted frame (fixed default,
            2010-06-01T00:00:00Z, so conversions are deterministic).
        stream: naming and QoS of the topics (as the node offers them).
        chunk_crc, zstd_level, chunk_size, background: MCAP writer tuning.
        decode_when_packing: decode each silhouette when its chunk is packed (by the
            writer's thread, or this one when it is behind) rather than as the frame
            is emitted; the same bytes either way. Off by default: the writer thread
            would need the GIL back after every numpy step of a decode while this one
            runs Python, where as emitted, this thread's numpy steps hand the GIL over
            and the writer's long compress calls do not need it (``make bench``
            prints both).
    """

    start_frame: int = START_FRAME.default
    end_frame: int = END_FRAME.default
    compression: str = COMPRESSION.default
    images: str = IMAGES.default
    stamp_origin_ns: int = DEFAULT_ORIGIN_NS
    stream: StreamOptions = StreamOptions()
    chunk_crc: bool = True
    zstd_level: int = 1
    chunk_size: int = 4 << 20
    background: bool = True
    decode_when_packing: bool = False


#: Take options that only choose files: their effect is in the record's ``files``
#: (name, size and sha256 of each file read), so they are not part of ``options``.
_FILE_CHOICES = ('take', 'mesh_file', 'sensor_file', 'projection_dir', 'silhouette_files')


def output_options(take_options: TakeOptions, options: ConvertOptions) -> dict[str, Any]:
    """Every option that shapes a conversion's bytes besides the choice of files, JSON-ready.

    They are recorded as ``options`` in the file's ``mpi08`` metadata, so that
    ``convert --all`` can tell an up-to-date output (same files, same options) from a
    stale one.
    """
    record: dict[str, Any] = {}
    for field in fields(take_options):
        if field.name not in _FILE_CHOICES:
            value = getattr(take_options, field.name)
            record[field.name] = list(value) if isinstance(value, tuple) else value
    record.update(asdict(options.stream))
    record.update(start_frame=options.start_frame, end_frame=options.end_frame,
                  compression=options.compression, stamp_origin_ns=options.stamp_origin_ns,
                  chunk_crc=options.chunk_crc, zstd_level=options.zstd_level,
                  chunk_size=options.chunk_size)
    if options.images != IMAGES.default:  # the default is not written, so files converted
        record['images'] = options.images  # before the option existed stay up to date
    return record


def convert_take(take: Take, out_path: Path | str, options: ConvertOptions = ConvertOptions(),
                 progress: Callable[[int], None] | None = None) -> RecordingSummary:
    """Write frames ``start..end`` of ``take`` to ``out_path`` (atomically).

    The ``mpi08`` metadata record is the stream's description (as ``mpi08/take_info``)
    plus ``options``, :func:`output_options`.

    Static (latched) topics are written once, stamped like the first frame, before it;
    every frame's messages share one stamp, ``origin + (p*N + f) / fps`` (the stamp
    rule, :mod:`mpi08_ros.messages.stamps`); log time = publish time = that stamp.

    Args:
        take: the loaded take to convert; its take options (``take.options``) go into
            ``options`` of the metadata, and the output may not be one of its input files.
        out_path: the MCAP file to write; it is written as ``<out_path>.partial`` beside
            it and renamed when finished.
        options: the frame range, images, stamp origin, topic naming and QoS, and MCAP
            writer tuning (see :class:`ConvertOptions`).
        progress: called with the number of frames done after each frame.

    Raises:
        OptionError: a frame range outside the take or a stamp origin before 1970.
        OutputError: the output is refused or cannot be written (nothing is left).
    """
    if options.stamp_origin_ns <= 0:
        raise OptionError('stamp_origin', 'must be after 1970 (stamps are never 0)')
    images = IMAGES.check(options.images)
    stream = TakeStream(take, options.stream, start_frame=options.start_frame,
                        end_frame=options.end_frame, origin_ns=options.stamp_origin_ns,
                        raw_images=images != 'compressed', compressed_images=images != 'raw')
    topics = recorded_topics(stream.topics, [names.absolute(t.name) for t in stream.topics],
                             options.stream.qos_depth)
    first = stream.stamp_ns(stream.start)
    recorder = TakeRecorder(
        out_path, topics, metadata=as_metadata({**stream.description(),
                                                'options': output_options(take.options, options)}),
        attachments=calibration_attachments(take), attachment_time=first,
        compression=options.compression, chunk_crc=options.chunk_crc,
        zstd_level=options.zstd_level, chunk_size=options.chunk_size,
        background=options.background, protect=take.inputs)
    stamp = first

    def write(topic: int, data: bytes) -> None:
        recorder.write(topic, data, stamp)

    def reserve(topic: int, length: int) -> memoryview:
        return recorder.reserve(topic, length, stamp)

    def defer(topic: int, length: int, fill: Callable[[memoryview], None]) -> None:
        recorder.defer(topic, length, stamp, fill)

    try:
        for topic, data in stream.static_messages():
            recorder.write(topic, data, first)
        for done, index in enumerate(range(stream.start, stream.end + 1), 1):
            stamp = stream.stamp_ns(index)  # what write, reserve and defer record
            # Silhouettes are decoded straight into the MCAP chunk (written once), as they
            # are emitted, or with decode_when_packing when their chunk is packed.
            stream.write_frame(index, 0, write, reserve,
                               defer=defer if options.decode_when_packing else None)
            if progress is not None:
                progress(done)
        return recorder.finish()
    except BaseException:
        recorder.abort()
        raise
