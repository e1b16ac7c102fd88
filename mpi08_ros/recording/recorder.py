"""The one MCAP recorder: a take's topics in a rosbag2-compatible, atomic MCAP file.

Used by offline ``convert`` and by the playback node's ``record`` parameter, so a
recording and a conversion hold the same topics, schemas, QoS metadata and
provenance. The file is written to ``<OUT>.partial`` beside ``OUT`` and renamed
when finished; on failure the temporary file is removed.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from mpi08_ros import __version__
from mpi08_ros.dataset import Take
from mpi08_ros.errors import OutputError
from mpi08_ros.messages.topics import QosSpec, Topic, topic_qos
from mpi08_ros.outputs import (
    check_output,
    open_partial,
    partial_path,
    publish_partial,
    remove_partial,
)
from mpi08_ros.recording import schemas
from mpi08_ros.recording.mcap_writer import McapWriter
from mpi08_ros.recording.rosbag2_metadata import TopicRecord, bag_metadata_yaml, qos_profiles_yaml


@dataclass(frozen=True)
class RecordedTopic:
    """A channel to record: the resolved topic name, its type and QoS."""

    name: str
    type_name: str
    qos: QosSpec


@dataclass(frozen=True)
class RecordingSummary:
    """What a finished recording holds."""

    path: Path
    messages: int
    bytes: int
    start_ns: int
    end_ns: int


def calibration_attachments(take: Take) -> list[tuple[str, bytes]]:
    """MeshModel.dat and each view's proj??.dat, to carry with the recording."""
    paths = [take.files.mesh] + [take.files.projections[view] for view in take.views]
    return [(path.name, path.read_bytes()) for path in paths]


def recorded_topics(topics: list[Topic], names: list[str], depth: int) -> list[RecordedTopic]:
    """Channels for a stream's topics under their resolved names."""
    return [RecordedTopic(name, topic.type_name, topic_qos(topic, depth))
            for topic, name in zip(topics, names)]


class TakeRecorder:
    """Write topics to ``out_path`` atomically.

    Args:
        out_path: the final file name.
        topics: the channels, in the stream's topic order (index = topic index); None for
            a topic that is not recorded (a playback's ``topics`` selection left it out).
        metadata: the ``mpi08`` provenance record.
        attachments: (name, bytes) files to attach.
        attachment_time: log time (ns) of the attachments.
        compression: ``zstd``, ``lz4`` or ``none``.
        chunk_crc, zstd_level, chunk_size, background: see :class:`McapWriter`.
        protect: files the output must never be, or link to (the take's inputs).

    Raises:
        OutputError: the path is refused or cannot be written (nothing is left behind).
    """

    def __init__(self, out_path: Path | str, topics: Sequence[RecordedTopic | None], *,
                 metadata: dict[str, str], attachments: Iterable[tuple[str, bytes]] = (),
                 attachment_time: int = 0, compression: str = 'zstd', chunk_crc: bool = True,
                 zstd_level: int = 1, chunk_size: int = 4 << 20,
                 background: bool = True, protect: Iterable[Path] = ()) -> None:
        self.out_path = Path(out_path)
        self.temp_path = partial_path(self.out_path)
        self.topics = topics
        check_output(self.out_path, protect)
        self._file = open_partial(self.out_path)
        self._closed = False
        try:
            self._writer = McapWriter(self._file, compression=compression, chunk_crc=chunk_crc,
                                      zstd_level=zstd_level, chunk_size=chunk_size,
                                      background=background, name=str(self.out_path))
            import mcap

            self._writer.start('ros2', f'mpi08_ros {__version__}; mcap-python '
                               f'{getattr(mcap, "__version__", "")}'.strip())
            schema_ids: dict[str, int] = {}
            self._channels: list[int | None] = []
            for topic in topics:
                if topic is None:
                    self._channels.append(None)
                    continue
                if topic.type_name not in schema_ids:
                    schema_ids[topic.type_name] = self._writer.add_schema(
                        topic.type_name, 'ros2msg',
                        schemas.message_definition(topic.type_name).encode('utf-8'))
                self._channels.append(self._writer.add_channel(
                    topic.name, 'cdr', schema_ids[topic.type_name], {
                        'offered_qos_profiles': qos_profiles_yaml(topic.qos),
                        'topic_type_hash': schemas.type_hash(topic.type_name)}))
            self._writer.add_metadata('mpi08', metadata)
            for name, data in attachments:
                self._writer.add_attachment(name, 'text/plain', data, attachment_time)
        except BaseException:
            self.abort()
            raise

    def write(self, topic_index: int, data, log_time: int, publish_time: int | None = None) -> None:
        """Record one serialised message of topic ``topic_index`` (not recorded: ignored)."""
        channel = self._channels[topic_index]
        if channel is not None:
            self._writer.add_message(channel, log_time,
                                     log_time if publish_time is None else publish_time, data)

    def reserve(self, topic_index: int, length: int, log_time: int,
                publish_time: int | None = None) -> memoryview:
        """Record a message of ``length`` bytes and return its payload, to be filled in place.

        The caller fills it before the next call on this recorder.
        """
        return self._writer.reserve(self._channel(topic_index), log_time,
                                    log_time if publish_time is None else publish_time, length)

    def defer(self, topic_index: int, length: int, log_time: int, fill,
              publish_time: int | None = None) -> None:
        """Record a message of ``length`` bytes whose payload ``fill(buffer)`` writes later.

        ``fill`` runs when the message's chunk is packed, possibly on the writer's thread
        (see :meth:`McapWriter.defer`).
        """
        self._writer.defer(self._channel(topic_index), log_time,
                           log_time if publish_time is None else publish_time, length, fill)

    def _channel(self, topic_index: int) -> int:
        channel = self._channels[topic_index]
        if channel is None:  # reserve and defer are for topics that are recorded
            raise ValueError(f'topic {topic_index} is not recorded')
        return channel

    @property
    def message_count(self) -> int:
        """Messages recorded so far."""
        return self._writer.message_count

    def finish(self) -> RecordingSummary:
        """Write the rosbag2 metadata and the summary, then move the file into place."""
        try:
            counts = self._writer.channel_message_counts
            start, end = self._writer.time_range
            records = [TopicRecord(t.name, t.type_name, t.qos, schemas.type_hash(t.type_name),
                                   counts.get(channel, 0))
                       for t, channel in zip(self.topics, self._channels)
                       if t is not None and channel is not None]
            self._writer.add_metadata('rosbag2', {'serialized_metadata': bag_metadata_yaml(
                records, start_ns=start, end_ns=end, message_count=self._writer.message_count,
                file_name=self.out_path.name)})
            self._writer.finish()
            try:
                self._file.flush()
                os.fsync(self._file.fileno())
                self._file.close()
                self._closed = True
            except OSError as exc:
                raise OutputError(self.out_path, f'writing {self.out_path} failed: '
                                  f'{exc.strerror or exc}') from exc
            publish_partial(self.out_path)
        except BaseException:
            self.abort()
            raise
        return RecordingSummary(self.out_path, self._writer.message_count,
                                self._writer.bytes_written, start, end)

    def abort(self) -> None:
        """Stop writing and remove the temporary file (nothing is left under OUT)."""
        try:
            writer = getattr(self, '_writer', None)
            if writer is not None:
                writer.close()
        finally:
            if not self._closed:
                self._closed = True
                try:
                    self._file.close()
                except OSError:
                    pass
            remove_partial(self.out_path)
