"""McapWriter proven directly: 64 KiB chunks (dozens of them), messages larger than a chunk
buffer, payloads filled in place through reserve(), recycled chunk buffers, every
compression, with and without the background thread, several channels interleaved,
attachments and metadata mid-stream.

Each file is checked three ways: (1) byte by byte here -- every record walked, every index
and offset followed to the record it names, every CRC recomputed; (2) by the ``mcap``
library's seeking and streaming readers; (3) by ``rosbags``. The mcap reader never reads
message indexes (it decompresses whole chunks), so (1) is what would catch a wrong message
index; the mutation tests at the end break the writer in small ways and require (1) to fail.
"""

from __future__ import annotations

import io
import struct
import threading
import zlib
from collections import Counter
from dataclasses import dataclass, field

import lz4.frame
import numpy as np
import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from mpi08_ros.messages.topics import qos_for
from mpi08_ros.recording import mcap_writer, schemas
from mpi08_ros.recording.mcap_writer import MAGIC, McapWriter
from mpi08_ros.recording.recorder import RecordedTopic, TakeRecorder
from mpi08_ros.recording.rosbag2_metadata import qos_profiles_yaml

CHUNK = 64 << 10
MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log, publish
BASE_NS = 1_275_350_400_000_000_000
IMAGE, IMU = 'sensor_msgs/msg/Image', 'sensor_msgs/msg/Imu'
READERS = {Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
           Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.MESSAGE_INDEX: MessageIndex,
           Opcode.CHUNK_INDEX: ChunkIndex, Opcode.ATTACHMENT: Attachment,
           Opcode.ATTACHMENT_INDEX: AttachmentIndex, Opcode.STATISTICS: Statistics,
           Opcode.METADATA: Metadata, Opcode.METADATA_INDEX: MetadataIndex,
           Opcode.SUMMARY_OFFSET: SummaryOffset}


# --- what was written ------------------------------------------------------------------


@dataclass(frozen=True)
class Sent:
    channel: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class Expected:
    """Everything handed to the writer, in the order it was handed over."""

    profile: str = 'ros2'
    library: str = ''
    schemas: dict = field(default_factory=dict)      # id -> (name, encoding, data)
    channels: dict = field(default_factory=dict)     # id -> (topic, encoding, schema, meta)
    messages: list = field(default_factory=list)     # [Sent]
    attachments: list = field(default_factory=list)  # [(name, media, data, log, create)]
    metadata: list = field(default_factory=list)     # [(name, dict)]

    def topic(self, channel: int) -> str:
        return self.channels[channel][0]


def payload(i: int, size: int) -> bytes:
    """A distinct payload per message: random bytes, or runs of them (compressible)."""
    rng = np.random.default_rng(10_000 + i)
    if i % 2:
        data = rng.integers(0, 256, size, dtype=np.uint8)
    else:
        data = np.repeat(rng.integers(0, 256, size // 97 + 1, dtype=np.uint8), 97)[:size]
    return data.tobytes()


def sizes(capacity: int, count: int) -> list[int]:
    """Payload sizes: mostly small, some medium, some filling a chunk on their own, one a
    byte too large for a chunk buffer, one exactly as large, and one of 3 MB."""
    rng = np.random.default_rng(7)
    out = []
    for i in range(count):
        if i == 0:
            out.append(0)
        elif i == 120:
            out.append(capacity - MESSAGE_HEAD + 1)  # oversized by one byte: its own buffer
        elif i == 121:
            out.append(capacity - MESSAGE_HEAD)      # exactly a buffer
        elif i == 260:
            out.append(3 << 20)                      # oversized, mid-chunk
        elif i % 50 == 23:
            out.append(CHUNK - MESSAGE_HEAD)         # one message = one chunk size
        elif i % 50 == 7:
            out.append(40_000 + i)
        else:
            out.append(int(rng.integers(1, 6000)))
    return out


def log_time(i: int) -> int:
    """Increasing, except every 13th message is 30 messages early (out of order across
    chunks) and every 29th repeats its predecessor's time."""
    if i % 13 == 12:
        return BASE_NS + (i - 30) * 1_000_000 + 1
    if i % 29 == 28:
        return BASE_NS + (i - 1) * 1_000_000
    return BASE_NS + i * 1_000_000


def write_scenario(stream, *, compression: str, background: bool, chunk_crc: bool = True,
                   count: int = 600, buffers: list | None = None,
                   make_writer=McapWriter, deferred: bool = False) -> Expected:
    """Write the test scenario to ``stream`` through McapWriter; return what it was given."""
    writer = make_writer(stream, compression=compression, chunk_size=CHUNK,
                         background=background, chunk_crc=chunk_crc)
    if buffers is not None:  # record every chunk buffer the writer hands out
        original = writer._new_chunk

        def tracking(needed):
            chunk = original(needed)
            if all(chunk.data is not b for b in buffers):
                buffers.append(chunk.data)
            return chunk
        writer._new_chunk = tracking
    capacity = writer._capacity
    assert capacity > CHUNK  # the oversized sizes below are relative to this
    expected = Expected(library='writer test')
    writer.start('ros2', expected.library)
    for name in (IMAGE, IMU):
        definition = schemas.message_definition(name).encode()
        schema_id = writer.add_schema(name, 'ros2msg', definition)
        expected.schemas[schema_id] = (name, 'ros2msg', definition)
    qos = qos_profiles_yaml(qos_for('frame', 100))
    for topic, schema_id in (('/cam/a', 1), ('/cam/b', 1), ('/imu/a', 2), ('/imu/b', 2),
                             ('/never', 2)):
        meta = {'offered_qos_profiles': qos, 'note': topic * 3}
        channel_id = writer.add_channel(topic, 'cdr', schema_id, meta)
        expected.channels[channel_id] = (topic, 'cdr', schema_id, meta)

    def attach(name, data, log, create=0):
        writer.add_attachment(name, 'application/octet-stream', data, log, create)
        expected.attachments.append((name, 'application/octet-stream', data, log, create))

    def metadata(name, data):
        writer.add_metadata(name, data)
        expected.metadata.append((name, data))

    metadata('first', {'a': '1', 'ü': 'ß' * 100})
    attach('calibration.bin', payload(-1, 5000), BASE_NS, 12345)
    channel_of = [1, 1, 1, 2, 2, 3, 4]  # interleaved, uneven; channel 5 never used
    for i, size in enumerate(sizes(capacity, count)):
        if i == 150:
            attach('mid.bin', payload(-2, 100_000), BASE_NS + 7)
            metadata('mid', {'at': str(i)})
        if i == 300:
            writer.flush_chunk()
            writer.flush_chunk()  # nothing to flush: no empty chunk
        data = payload(i, size)
        message = Sent(channel_of[i % 7], (i * 2_654_435_761) & 0xFFFF_FFFF, log_time(i),
                       log_time(i) + (17 if i % 5 else -5), data)
        if i % 3 == 0 and deferred:  # filled when its chunk is packed, as convert's masks

            def fill(view, data=data):
                view[:] = data
            writer.defer(message.channel, message.log_time, message.publish_time, len(data),
                         fill, message.sequence)
        elif i % 3 == 0:  # filled in place, in two steps
            with writer.reserve(message.channel, message.log_time, message.publish_time,
                                len(data), message.sequence) as view:
                half = len(data) // 2
                view[:half] = data[:half]
                view[half:] = data[half:]
        else:
            data_in = data if i % 3 == 1 else memoryview(bytearray(data))
            writer.add_message(message.channel, message.log_time, message.publish_time,
                               data_in, message.sequence)
        expected.messages.append(message)
    metadata('last', {})
    attach('empty.bin', b'', BASE_NS + 9, 1)
    writer.finish()
    assert writer.message_count == count
    assert writer.bytes_written == stream.tell()
    return expected


# --- the byte-level checker --------------------------------------------------------------


@dataclass
class Record:
    offset: int
    opcode: int
    body: bytes

    @property
    def length(self) -> int:
        return 1 + 8 + len(self.body)

    def parse(self):
        return parse_body(self.opcode, self.body)


def parse_body(opcode: int, body: bytes):
    """A record body parsed by the mcap library's record classes, which must consume all
    of it (no stray or missing bytes)."""
    stream = ReadDataStream(io.BytesIO(body))
    record = (Message.read(stream, len(body)) if opcode == Opcode.MESSAGE
              else READERS[opcode].read(stream))
    assert stream.count == len(body), (Opcode(opcode).name, stream.count, len(body))
    return record


def walk(data: bytes, start: int, end: int) -> list[Record]:
    """Every record in data[start:end]; they must tile the range exactly."""
    records, position = [], start
    while position < end:
        assert position + 9 <= end, f'record header at {position} crosses {end}'
        opcode, length = struct.unpack_from('<BQ', data, position)
        assert position + 9 + length <= end, f'record at {position} crosses {end}'
        records.append(Record(position, opcode, data[position + 9:position + 9 + length]))
        position += 9 + length
    assert position == end
    return records


def decompress(chunk: Chunk) -> bytes:
    """A chunk's records, decompressed independently of the mcap reader."""
    if chunk.compression == 'zstd':
        return zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == 'lz4':
        return lz4.frame.decompress(chunk.data)
    assert chunk.compression == ''
    return chunk.data


@dataclass
class Checked:
    chunks: list        # [(ChunkIndex, [(offset in chunk, Message)])]
    summary_opcodes: list


def check_structure(data: bytes, expected: Expected, *, compression: str,
                    chunk_crc: bool = True, reference: bool = False) -> Checked:
    """Check an MCAP file's bytes against what was written; every index, offset, length
    and CRC is followed or recomputed. ``reference`` relaxes the checks for the layout
    choices of mcap's own Writer (schemas and channels inside chunks, empty summary
    groups, attachments written before the chunk in progress)."""
    assert data[:8] == MAGIC and data[-8:] == MAGIC
    footer_at = len(data) - 8 - (1 + 8 + 20)
    opcode, length, summary_start, summary_offset_start, summary_crc = struct.unpack_from(
        '<BQQQI', data, footer_at)
    assert (opcode, length) == (Opcode.FOOTER, 20)
    # The summary CRC covers the summary, the summary offsets and the footer up to the CRC.
    assert zlib.crc32(data[summary_start:footer_at + 1 + 8 + 8 + 8]) == summary_crc
    records = walk(data, 8, footer_at)
    assert records[0].opcode == Opcode.HEADER
    header = records[0].parse()
    assert (header.profile, header.library) == (expected.profile, expected.library)
    data_end = [k for k, r in enumerate(records) if r.opcode == Opcode.DATA_END]
    assert len(data_end) == 1
    data_records, summary = records[1:data_end[0]], records[data_end[0] + 1:]
    assert summary and summary[0].offset == summary_start
    assert records[data_end[0]].body == bytes(4)  # no data-section CRC

    # Summary offsets: the trailing run of records, each naming exactly one group.
    offsets_from = [k for k, r in enumerate(summary) if r.offset == summary_offset_start]
    assert len(offsets_from) == 1
    groups, summary_offsets = summary[:offsets_from[0]], summary[offsets_from[0]:]
    assert all(r.opcode == Opcode.SUMMARY_OFFSET for r in summary_offsets)
    assert all(r.opcode != Opcode.SUMMARY_OFFSET for r in groups)
    covered = []
    for record in summary_offsets:
        offset = record.parse()
        inside = [r for r in groups if offset.group_start <= r.offset
                  < offset.group_start + offset.group_length]
        if not inside:
            assert reference and offset.group_length == 0
            continue
        assert inside[0].offset == offset.group_start
        assert inside[-1].offset + inside[-1].length == offset.group_start + offset.group_length
        assert {r.opcode for r in inside} == {offset.group_opcode}
        assert inside == [r for r in groups if r.opcode == offset.group_opcode]  # all of them
        covered += inside
    assert sorted(covered, key=lambda r: r.offset) == groups  # every group has its offset
    by_opcode: dict[int, list] = {}
    for record in groups:
        by_opcode.setdefault(record.opcode, []).append(record.parse())

    # Schemas and channels: in the data section before use, and repeated in the summary.
    want_schemas = [Schema(id=k, name=n, encoding=e, data=d)
                    for k, (n, e, d) in expected.schemas.items()]
    want_channels = [Channel(id=k, topic=t, message_encoding=e, schema_id=s, metadata=m)
                     for k, (t, e, s, m) in expected.channels.items()]
    assert by_opcode[Opcode.SCHEMA] == want_schemas
    assert by_opcode[Opcode.CHANNEL] == want_channels
    if not reference:
        assert [r.parse() for r in data_records if r.opcode == Opcode.SCHEMA] == want_schemas
        assert [r.parse() for r in data_records if r.opcode == Opcode.CHANNEL] == want_channels

    # Chunks, each followed by exactly its message indexes; the chunk indexes name them.
    chunk_indexes = by_opcode.get(Opcode.CHUNK_INDEX, [])
    chunk_positions = [k for k, r in enumerate(data_records) if r.opcode == Opcode.CHUNK]
    assert len(chunk_indexes) == len(chunk_positions)
    name = '' if compression == 'none' else compression
    chunks, messages = [], []
    for index, position in zip(chunk_indexes, chunk_positions):
        record = data_records[position]
        assert index.chunk_start_offset == record.offset
        assert index.chunk_length == record.length
        chunk = record.parse()
        assert chunk.compression == index.compression == name
        assert index.compressed_size == len(chunk.data)
        assert index.uncompressed_size == chunk.uncompressed_size
        raw = decompress(chunk)
        assert len(raw) == chunk.uncompressed_size
        assert chunk.uncompressed_crc == (zlib.crc32(raw) if chunk_crc else 0)
        inner = walk(raw, 0, len(raw))
        allowed = {Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL} if reference else {
            Opcode.MESSAGE}
        assert {r.opcode for r in inner} <= allowed
        in_chunk = [(r.offset, r.parse()) for r in inner if r.opcode == Opcode.MESSAGE]
        assert in_chunk, 'an empty chunk'
        times = [m.log_time for _, m in in_chunk]
        assert (index.message_start_time, index.message_end_time) == (min(times), max(times))
        assert (chunk.message_start_time, chunk.message_end_time) == (min(times), max(times))
        # The message indexes: the run of records right after the chunk.
        run = []
        for following in data_records[position + 1:]:
            if following.opcode != Opcode.MESSAGE_INDEX:
                break
            run.append(following)
        assert run and run[0].offset == index.chunk_start_offset + index.chunk_length
        assert sum(r.length for r in run) == index.message_index_length
        by_offset = {r.offset: r for r in run}
        assert sorted(index.message_index_offsets.values()) == sorted(by_offset)
        channels = {m.channel_id for _, m in in_chunk}
        assert set(index.message_index_offsets) == channels  # one per channel in the chunk
        at = dict(in_chunk)
        for channel_id, offset in index.message_index_offsets.items():
            message_index = by_offset[offset].parse()
            assert message_index.channel_id == channel_id
            for entry_time, entry_offset in message_index.records:
                message = at.get(entry_offset)  # a Message record starts there
                assert message is not None, f'no message at chunk offset {entry_offset}'
                assert (message.channel_id, message.log_time) == (channel_id, entry_time)
            # ... and every message of the channel is indexed, once, in chunk order.
            assert message_index.records == [(m.log_time, o) for o, m in in_chunk
                                             if m.channel_id == channel_id]
        chunks.append((index, in_chunk))
        messages += [m for _, m in in_chunk]
    assert [Sent(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
            for m in messages] == expected.messages
    if not reference:  # every message index belongs to the chunk before it
        follows = {Opcode.CHUNK, Opcode.MESSAGE_INDEX}
        for before, record in zip(data_records, data_records[1:]):
            if record.opcode == Opcode.MESSAGE_INDEX:
                assert before.opcode in follows

    # Statistics.
    (statistics,) = by_opcode[Opcode.STATISTICS]
    times = [m.log_time for m in expected.messages]
    assert statistics == Statistics(
        message_count=len(expected.messages), schema_count=len(expected.schemas),
        channel_count=len(expected.channels), attachment_count=len(expected.attachments),
        metadata_count=len(expected.metadata), chunk_count=len(chunk_positions),
        message_start_time=min(times), message_end_time=max(times),
        channel_message_counts=dict(Counter(m.channel for m in expected.messages)))

    # Attachments and metadata: the records, their CRCs and their indexes.
    attachments = [r for r in data_records if r.opcode == Opcode.ATTACHMENT]
    assert [(a.name, a.media_type, a.data, a.log_time, a.create_time)
            for a in (r.parse() for r in attachments)] == expected.attachments
    for record in attachments:
        assert struct.unpack('<I', record.body[-4:])[0] == zlib.crc32(record.body[:-4])
    assert [(i.offset, i.length) for i in by_opcode.get(Opcode.ATTACHMENT_INDEX, [])] == [
        (r.offset, r.length) for r in attachments]
    for index, record in zip(by_opcode.get(Opcode.ATTACHMENT_INDEX, []), attachments):
        attachment = record.parse()
        assert (index.name, index.media_type, index.log_time, index.create_time,
                index.data_size) == (attachment.name, attachment.media_type,
                                     attachment.log_time, attachment.create_time,
                                     len(attachment.data))
    metadata = [r for r in data_records if r.opcode == Opcode.METADATA]
    assert [(m.name, m.metadata) for m in (r.parse() for r in metadata)] == expected.metadata
    assert [(i.offset, i.length, i.name) for i in by_opcode.get(Opcode.METADATA_INDEX, [])] \
        == [(r.offset, r.length, r.parse().name) for r in metadata]
    return Checked(chunks, [r.opcode for r in groups])


# --- the independent readers ---------------------------------------------------------------


def as_tuples(expected: Expected, messages) -> list:
    return [(expected.topic(m.channel), m.channel, m.sequence, m.log_time, m.publish_time,
             m.data) for m in messages]


def read_tuples(items) -> list:
    return [(c.topic, m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
            for _, c, m in items]


def check_with_mcap(path, expected: Expected) -> None:
    """mcap's seeking reader (through the summary and chunk indexes) and its streaming
    reader (every record, chunk CRCs validated)."""
    file_order = as_tuples(expected, expected.messages)
    # Log-time order: ties in file order (what the reader's heap does).
    time_order = [t for _, t in sorted(enumerate(file_order), key=lambda e: (e[1][3], e[0]))]
    with open(path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert read_tuples(reader.iter_messages(log_time_order=False)) == file_order
        assert read_tuples(reader.iter_messages(log_time_order=True)) == time_order
        assert read_tuples(reader.iter_messages(reverse=True)) == time_order[::-1]
        # A time window and a topic filter: chunks are selected by their indexes.
        start, end = BASE_NS + 100_000_000, BASE_NS + 250_000_000
        assert read_tuples(reader.iter_messages(starting_at=start, ending_before=end)) == [
            t for t in time_order if start <= t[3] < end]
        assert read_tuples(reader.iter_messages(topics=['/imu/b'])) == [
            t for t in time_order if t[0] == '/imu/b']
        header = reader.get_header()
        assert (header.profile, header.library) == (expected.profile, expected.library)
        summary = reader.get_summary()
        assert {k: (s.name, s.encoding, s.data) for k, s in summary.schemas.items()} == \
            expected.schemas
        assert {k: (c.topic, c.message_encoding, c.schema_id, c.metadata)
                for k, c in summary.channels.items()} == expected.channels
        statistics = summary.statistics
        times = [m.log_time for m in expected.messages]
        assert statistics.message_count == len(expected.messages)
        assert statistics.channel_message_counts == Counter(m.channel for m in
                                                            expected.messages)
        assert (statistics.message_start_time, statistics.message_end_time) == (min(times),
                                                                              max(times))
        assert statistics.chunk_count == len(summary.chunk_indexes)
        assert all(index.message_index_offsets for index in summary.chunk_indexes)
        assert [(a.name, a.media_type, a.data, a.log_time, a.create_time)
                for a in reader.iter_attachments()] == expected.attachments
        assert [(m.name, m.metadata) for m in reader.iter_metadata()] == expected.metadata
    with open(path, 'rb') as stream:
        records = list(StreamReader(stream, validate_crcs=True).records)
    assert [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
            for m in records if isinstance(m, Message)] == [t[1:] for t in file_order]
    assert isinstance(records[0], Header) and isinstance(records[-1], Footer)


def check_with_rosbags(path, expected: Expected) -> None:
    """rosbags: its own parser; it counts each channel's messages per chunk from the
    message index offsets and skips chunks without the requested channels."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    time_order = sorted(expected.messages, key=lambda m: m.log_time)  # rosbags: stable too
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        by_id = {c.id: c for c in reader.connections}
        assert {k: (c.topic, c.msgtype) for k, c in by_id.items()} == {
            k: (t, expected.schemas[s][0]) for k, (t, _, s, _) in expected.channels.items()}
        counts = Counter(m.channel for m in expected.messages)
        assert {k: c.msgcount for k, c in by_id.items()} == {k: counts.get(k, 0)
                                                           for k in by_id}
        assert [(c.id, t, raw) for c, t, raw in reader.messages()] == [
            (m.channel, m.log_time, m.data) for m in time_order]
        for channel_id, connection in by_id.items():
            assert [(t, raw) for _, t, raw in reader.messages(connections=[connection])] == [
                (m.log_time, m.data) for m in time_order if m.channel == channel_id]
        assert reader.message_count == len(expected.messages)


# --- the tests ---------------------------------------------------------------------------------


@pytest.mark.parametrize('background', [True, False], ids=['background', 'caller-thread'])
@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_many_chunks_oversized_and_in_place_messages(tmp_path, compression, background):
    path = tmp_path / 'many.mcap'
    buffers: list = []
    with open(path, 'wb') as stream:
        expected = write_scenario(stream, compression=compression, background=background,
                                  buffers=buffers)
    checked = check_structure(path.read_bytes(), expected, compression=compression)
    chunks = checked.chunks
    assert len(chunks) >= 40
    # Chunks close at the chunk size: only the last message may cross it.
    for index, in_chunk in chunks:
        last_offset, last = in_chunk[-1]
        assert last_offset < CHUNK
        assert index.uncompressed_size == last_offset + MESSAGE_HEAD + len(last.data)
    # The messages too large for a chunk buffer are alone in their chunk.
    capacity = CHUNK + (2 << 20)
    for _, in_chunk in chunks:
        if any(MESSAGE_HEAD + len(m.data) > CHUNK for _, m in in_chunk):
            assert len(in_chunk) == 1, [len(m.data) for _, m in in_chunk]
    big = [in_chunk[0][1] for _, in_chunk in chunks
           if MESSAGE_HEAD + len(in_chunk[0][1].data) > capacity]
    assert [len(m.data) for m in big] == [capacity - MESSAGE_HEAD + 1, 3 << 20]
    # Buffers were recycled (the next test bounds their number).
    regular = [b for b in buffers if len(b) == capacity]
    assert len(regular) < len(chunks) // 4
    check_with_mcap(path, expected)
    check_with_rosbags(path, expected)


@pytest.mark.parametrize('background', [True, False], ids=['background', 'caller-thread'])
def test_chunk_buffers_are_recycled(tmp_path, background):
    """At most one buffer being filled, one being handed over, one being written and the
    queue's 4 (background); one being filled and one being written (caller's thread); an
    oversized message's own buffer is extra and dropped after use -- and the regular
    buffer it displaced is kept for the next chunk, not dropped."""
    buffers: list = []
    with open(tmp_path / 'recycle.mcap', 'wb') as stream:
        write_scenario(stream, compression='none', background=background, buffers=buffers)
    capacity = CHUNK + (2 << 20)
    assert sorted(len(b) for b in buffers if len(b) != capacity) == [
        capacity + 1, MESSAGE_HEAD + (3 << 20)]
    regular = [b for b in buffers if len(b) == capacity]
    assert len(regular) <= (7 if background else 2)


@pytest.mark.parametrize('helping', ['never', 'always', 'when behind'])
@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_deferred_payloads_are_the_same_bytes(tmp_path, monkeypatch, compression, helping):
    """Payloads filled when their chunk is packed -- by the writer thread, by the caller
    (helping), or either -- give the same file as payloads filled in place."""
    path = tmp_path / 'in_place.mcap'
    with open(path, 'wb') as stream:
        write_scenario(stream, compression=compression, background=True, count=300)
    monkeypatch.setattr(mcap_writer, '_HELP_AFTER',
                        {'never': 1 << 30, 'always': -1, 'when behind': 1}[helping])
    deferred = tmp_path / 'deferred.mcap'
    with open(deferred, 'wb') as stream:
        expected = write_scenario(stream, compression=compression, background=True, count=300,
                                  deferred=True)
    assert deferred.read_bytes() == path.read_bytes()
    check_structure(deferred.read_bytes(), expected, compression=compression)


@pytest.mark.parametrize('background', [True, False], ids=['background', 'caller-thread'])
def test_a_chunk_index_larger_than_its_memory_budget_moves_to_a_temporary_file(
        tmp_path, monkeypatch, background):
    """A long recording's chunk index leaves memory (here after ~4 chunks) and the summary
    still indexes every chunk."""
    monkeypatch.setattr(mcap_writer, 'INDEX_MEMORY_BYTES', 1024)
    path = tmp_path / 'spilled.mcap'
    with open(path, 'wb') as stream:
        expected = write_scenario(stream, compression='zstd', background=background)
    assert len(check_structure(path.read_bytes(), expected, compression='zstd').chunks) >= 40
    check_with_mcap(path, expected)


def test_without_chunk_crc(tmp_path):
    path = tmp_path / 'nocrc.mcap'
    with open(path, 'wb') as stream:
        expected = write_scenario(stream, compression='zstd', background=True,
                                  chunk_crc=False, count=120)
    check_structure(path.read_bytes(), expected, compression='zstd', chunk_crc=False)
    check_with_mcap(path, expected)


def test_summary_groups_in_order(tmp_path):
    path = tmp_path / 'order.mcap'
    with open(path, 'wb') as stream:
        expected = write_scenario(stream, compression='lz4', background=True, count=60)
    opcodes = check_structure(path.read_bytes(), expected, compression='lz4').summary_opcodes
    runs = [op for k, op in enumerate(opcodes) if k == 0 or opcodes[k - 1] != op]
    assert runs == [Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX,
                    Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX]


def test_an_empty_file_is_valid(tmp_path):
    path = tmp_path / 'empty.mcap'
    with open(path, 'wb') as stream:
        writer = McapWriter(stream, chunk_size=CHUNK)
        writer.start('ros2', 'x')
        writer.finish()
    data = path.read_bytes()
    records = walk(data, 8, len(data) - 8)
    assert [r.opcode for r in records] == [Opcode.HEADER, Opcode.DATA_END, Opcode.STATISTICS,
                                           Opcode.SUMMARY_OFFSET, Opcode.FOOTER]
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        assert list(reader.iter_messages()) == []
        assert reader.get_summary().statistics.message_count == 0


class _Reserved:
    """reserve() over a writer without it: a scratch buffer, added when released."""

    def __init__(self, commit, length: int) -> None:
        self._commit, self._buffer = commit, bytearray(length)

    def __enter__(self) -> memoryview:
        return memoryview(self._buffer)

    def __exit__(self, *exc) -> None:
        self._commit(bytes(self._buffer))


class LibraryWriter:
    """McapWriter's interface over mcap.writer.Writer (for the checker's control test)."""

    def __init__(self, stream, *, compression: str, chunk_size: int, **_) -> None:
        from mcap.writer import CompressionType, Writer

        self._stream = stream
        self._writer = Writer(stream, chunk_size=chunk_size,
                              compression=CompressionType[compression.upper()])
        self._capacity = chunk_size + (2 << 20)
        self.message_count = 0

    def start(self, profile, library):
        self._writer.start(profile, library)

    def add_schema(self, name, encoding, data):
        return self._writer.register_schema(name, encoding, data)

    def add_channel(self, topic, encoding, schema_id, metadata):
        return self._writer.register_channel(topic, encoding, schema_id, metadata)

    def add_metadata(self, name, data):
        self._writer.add_metadata(name, data)

    def add_attachment(self, name, media_type, data, log_time, create_time=0):
        self._writer.add_attachment(create_time, log_time, name, media_type, data)

    def add_message(self, channel, log, publish, data, sequence=0):
        self._writer.add_message(channel, log, bytes(data), publish, sequence)
        self.message_count += 1

    def reserve(self, channel, log, publish, length, sequence=0):
        return _Reserved(lambda data: self.add_message(channel, log, publish, data, sequence),
                         length)

    def flush_chunk(self):
        self._writer.flush()

    def finish(self):
        self._writer.finish()

    @property
    def bytes_written(self):
        return self._stream.tell()


def test_the_checker_accepts_mcap_s_own_writer(tmp_path):
    """The byte-level checker is not fitted to our writer: mcap.writer.Writer's file of
    the same scenario passes it too (with its layout choices allowed)."""
    path = tmp_path / 'library.mcap'
    with open(path, 'wb') as stream:
        expected = write_scenario(stream, compression='zstd', background=False, count=200,
                                  make_writer=LibraryWriter)
    checked = check_structure(path.read_bytes(), expected, compression='zstd', reference=True)
    assert len(checked.chunks) >= 10
    check_with_mcap(path, expected)
    check_with_rosbags(path, expected)


@pytest.mark.parametrize('compression', ['zstd', 'none'])
def test_take_recorder_through_rosbags(tmp_path, compression):
    """TakeRecorder (rosbag2 metadata, real ROS messages) with 64 KiB chunks: rosbags
    deserialises every message, including images larger than a chunk buffer."""
    from builtin_interfaces.msg import Time
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from mpi08_ros.messages import build, cdr

    topics = [RecordedTopic('/cam/a', IMAGE, qos_for('frame', 100)),
              RecordedTopic('/cam/b', IMAGE, qos_for('frame', 100)),
              RecordedTopic('/imu', IMU, qos_for('frame', 100)),
              RecordedTopic('/mesh', IMAGE, qos_for('latched', 1))]
    out = tmp_path / 'rec.mcap'
    recorder = TakeRecorder(out, topics, metadata={'take': 'test'},
                            attachments=[('proj00.dat', b'1 2 3\n')], attachment_time=BASE_NS,
                            compression=compression, chunk_size=CHUNK)
    rng = np.random.default_rng(3)
    shapes = [(120, 160), (300, 400), (1500, 1500), (1, 1), (0, 0), (256, 256)]
    sent = []  # (topic index, stamp, bytes, mask or quaternion)
    recorder.write(3, cdr.serialize(build.silhouette_message(
        np.full((2, 3), 255, np.uint8), Time(sec=1), 'm')), BASE_NS)
    for k in range(90):
        stamp = BASE_NS + k * 25_000_000
        time = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        data = cdr.serialize(build.imu_message(tuple(q), time, 'imu_x'))
        recorder.write(2, data, stamp)
        sent.append((2, stamp, data, q))
        for topic in (0, 1):
            height, width = shapes[(k + topic) % len(shapes)]
            mask = rng.integers(0, 2, (height, width), dtype=np.uint8) * 255
            data = cdr.serialize(build.silhouette_message(mask, time, f'cam{topic}'))
            if topic == 0:  # in place, like convert
                with recorder.reserve(topic, len(data), stamp) as view:
                    view[:] = data
            else:
                recorder.write(topic, data, stamp)
            sent.append((topic, stamp, data, mask))
    summary = recorder.finish()
    assert summary.messages == len(sent) + 1
    with open(out, 'rb') as stream:
        chunk_indexes = make_reader(stream).get_summary().chunk_indexes
    assert len(chunk_indexes) > 50
    assert max(c.uncompressed_size for c in chunk_indexes) > CHUNK + (2 << 20)  # oversized
    names = [t.name for t in topics]
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = {c.topic: c for c in reader.connections}
        got = [(c.topic, t, raw) for c, t, raw in reader.messages()
               if c.topic != '/mesh']
        assert got == [(names[topic], stamp, data) for topic, stamp, data, _ in sent]
        for (_, _, raw), (topic, _, _, value) in zip(got, sent):
            msg = reader.deserialize(raw, topics[topic].type_name)
            if topic == 2:
                assert (msg.orientation.w, msg.orientation.x, msg.orientation.y,
                        msg.orientation.z) == tuple(value)
            else:
                assert (msg.height, msg.width) == value.shape
                np.testing.assert_array_equal(np.asarray(msg.data).reshape(value.shape),
                                              value)
        assert connections['/cam/a'].msgcount == 90 and connections['/mesh'].msgcount == 1
        only_b = [t for _, t, _ in reader.messages(connections=[connections['/cam/b']])]
        assert only_b == [stamp for topic, stamp, _, _ in sent if topic == 1]
        qos = connections['/mesh'].ext.offered_qos_profiles[0]
        assert qos.durability.name == 'TRANSIENT_LOCAL'


# --- the checker fails on broken writers ------------------------------------------------------


def _nth(n: int, change):
    """Apply ``change`` to the n-th call's value only (1-based)."""
    calls = iter(range(1, 1 << 30))
    return lambda value: change(value) if next(calls) == n else value


def _patch_record(monkeypatch, name: str, n: int, **changes):
    """Make the n-th ``name`` record McapWriter builds carry changed fields."""
    cls = getattr(mcap_writer, name)
    apply = _nth(n, lambda fields: {**fields, **{k: f(fields) for k, f in changes.items()}})
    monkeypatch.setattr(mcap_writer, name, lambda **fields: cls(**apply(fields)))


def _shift_message_index(monkeypatch, offset: int = 0, time: int = 0):
    original = mcap_writer._message_index
    apply = _nth(9, lambda records: records[:-1] + [(records[-1][0] + time,
                                                     records[-1][1] + offset)])
    monkeypatch.setattr(mcap_writer, '_message_index',
                        lambda channel, records: original(channel, apply(list(records))))


def _leave_last_byte(monkeypatch):
    """add_message leaves the payload's last byte as the (recycled) buffer held it."""
    def add_message(self, channel_id, log_time, publish_time, data, sequence=0):
        with self.reserve(channel_id, log_time, publish_time, len(data), sequence) as view:
            view[:-1] = data[:-1]
    monkeypatch.setattr(McapWriter, 'add_message', add_message)


def _crc(monkeypatch):
    original = mcap_writer.crc32
    apply = _nth(5, lambda value: value ^ 1)
    monkeypatch.setattr(mcap_writer, 'crc32',
                        lambda data, value=0: apply(original(data, value)))


MUTATIONS = {
    'message index offset +1': lambda m: _shift_message_index(m, offset=1),
    'message index offset -1': lambda m: _shift_message_index(m, offset=-1),
    'message index time +1': lambda m: _shift_message_index(m, time=1),
    'stale byte in a recycled buffer': _leave_last_byte,
    'chunk CRC': _crc,
    'chunk length -1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, chunk_length=lambda f: f['chunk_length'] - 1),
    'chunk start offset +1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, chunk_start_offset=lambda f: f['chunk_start_offset'] + 1),
    'chunk start time +1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, message_start_time=lambda f: f['message_start_time'] + 1),
    'chunk end time -1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, message_end_time=lambda f: f['message_end_time'] - 1),
    'message index length +1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, message_index_length=lambda f: f['message_index_length'] + 1),
    'message index offsets: one +1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, message_index_offsets=lambda f: {
            k: v + (k == min(f['message_index_offsets']))
            for k, v in f['message_index_offsets'].items()}),
    'message index offsets: one missing': lambda m: _patch_record(
        m, 'ChunkIndex', 6, message_index_offsets=lambda f: dict(
            list(f['message_index_offsets'].items())[1:])),
    'compressed size -1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, compressed_size=lambda f: f['compressed_size'] - 1),
    'uncompressed size +1': lambda m: _patch_record(
        m, 'ChunkIndex', 6, uncompressed_size=lambda f: f['uncompressed_size'] + 1),
    'statistics: a channel count': lambda m: _patch_record(
        m, 'Statistics', 1, channel_message_counts=lambda f: {
            **f['channel_message_counts'], 1: f['channel_message_counts'][1] + 1}),
    'statistics: end time': lambda m: _patch_record(
        m, 'Statistics', 1, message_end_time=lambda f: f['message_end_time'] - 1),
    'statistics: chunk count': lambda m: _patch_record(
        m, 'Statistics', 1, chunk_count=lambda f: f['chunk_count'] + 1),
    'summary offset start +1': lambda m: _patch_record(
        m, 'SummaryOffset', 4, group_start=lambda f: f['group_start'] + 1),
    'summary offset length -1': lambda m: _patch_record(
        m, 'SummaryOffset', 2, group_length=lambda f: f['group_length'] - 1),
    'summary CRC': lambda m: _patch_record(
        m, 'Footer', 1, summary_crc=lambda f: f['summary_crc'] ^ 1),
    'attachment index offset +1': lambda m: _patch_record(
        m, 'AttachmentIndex', 2, offset=lambda f: f['offset'] + 1),
    'attachment index data size': lambda m: _patch_record(
        m, 'AttachmentIndex', 1, data_size=lambda f: f['data_size'] - 1),
    'metadata index length -1': lambda m: _patch_record(
        m, 'MetadataIndex', 2, length=lambda f: f['length'] - 1),
}


@pytest.mark.parametrize('mutation', list(MUTATIONS))
def test_the_checker_catches_a_broken_writer(tmp_path, monkeypatch, mutation):
    MUTATIONS[mutation](monkeypatch)
    path = tmp_path / 'broken.mcap'
    with open(path, 'wb') as stream:
        expected = write_scenario(stream, compression='zstd', background=False, count=200)
    with pytest.raises(AssertionError):
        check_structure(path.read_bytes(), expected, compression='zstd')


def test_close_stops_the_writer_thread_even_when_a_chunk_lock_was_left_held():
    # Ctrl-C's KeyboardInterrupt can land in the caller right after it took a chunk's
    # lock to help pack it (Python checks for signals after every call): the lock stays
    # held for good. Closing (the abort path) must still stop the writer thread at once,
    # not wait for that lock forever.
    writer = McapWriter(io.BytesIO(), chunk_size=64 << 10, background=True)
    writer.start('ros2', 'writer test')
    schema_id = writer.add_schema(IMU, 'ros2msg', schemas.message_definition(IMU).encode())
    channel_id = writer.add_channel('/imu', 'cdr', schema_id, {})
    release = threading.Event()
    writer._queue.put(release.wait)  # keep the writer thread busy while the chunk is queued
    for k in range(50):
        writer.add_message(channel_id, BASE_NS + k, BASE_NS + k, payload(k, 1000))
    stuck = writer._chunk
    assert stuck.lock.acquire(blocking=False)  # what the interrupted caller leaves behind
    writer.flush_chunk()
    release.set()
    writer.close()  # returns (it would hang here without the fix)
    assert writer._thread is None
