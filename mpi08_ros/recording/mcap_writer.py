"""A chunked, indexed MCAP writer with compression off the caller's thread.

Records are encoded with the ``mcap`` library's record classes, except the two
on the hot path -- Message records and the Chunk record's header -- which are
packed here straight into a preallocated, recycled chunk buffer; a caller can
even reserve a message's payload in the chunk and fill it in place
(:meth:`McapWriter.reserve`), so an image is written once -- or leave it to be
filled when its chunk is packed (:meth:`McapWriter.defer`). Finished chunks go
to a background thread that packs them -- runs the deferred fills, finishes
their CRC-32 (with ISA-L's crc32 where installed: much faster than zlib's, figures
in bench/README.md; extended message by message while the bytes are in cache, by
the caller as it completes messages in place), compresses them (numpy, zstd and
lz4 release the GIL) -- and writes them in order, followed by their message indexes.
When that thread falls behind, the caller packs the chunk it has just finished
itself, so the two threads share the packing however costly it is. The
summary section (schemas, channels, statistics, chunk/attachment/metadata
indexes, summary offsets) and footer are written by :meth:`McapWriter.finish`.
"""

from __future__ import annotations

import queue
import struct
import tempfile
import threading
import zlib
from collections import defaultdict
from collections.abc import Callable
from typing import IO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

try:  # ISA-L: the same CRC-32 as zlib, SIMD-accelerated
    from isal.isal_zlib import crc32
except ImportError:  # pragma: no cover - isal is in requirements.txt
    from zlib import crc32

from mpi08_ros.errors import OutputError
from mpi08_ros.options import COMPRESSION
from mpi08_ros.outputs import describe_write_error

MAGIC = b'\x89MCAP0\r\n'
#: Jobs waiting for the writer thread beyond which the caller packs its own chunks.
_HELP_AFTER = 1
_MESSAGE = struct.Struct('<BQHIQQ')  # opcode, record length, channel, sequence, log, publish
_MESSAGE_FIXED = 2 + 4 + 8 + 8


#: fill(payload): writes a deferred message's payload into the memoryview it is given.
Fill = Callable[[memoryview], None]


class _Chunk:
    """A chunk being filled.

    It holds a fixed-capacity buffer, its message index, the payloads still to fill, and
    once packed its compressed bytes and CRC.
    """

    __slots__ = ('data', 'size', 'start', 'end', 'count', 'indexes', 'fills', 'lock',
                 'packed', 'crc', 'checked')

    def __init__(self, data: bytearray) -> None:
        self.data = data
        self.size = 0
        self.crc = 0  # CRC-32 of data[:checked], extended as messages complete
        self.checked = 0
        self.start = 0
        self.end = 0
        self.count = 0
        self.indexes: dict[int, list[tuple[int, int]]] = defaultdict(list)
        self.fills: list[tuple[int, int, Fill]] = []  # (payload offset, length, fill)
        self.lock = threading.Lock()  # held by whichever thread packs the chunk
        self.packed: tuple[bytes | memoryview, int] | None = None


def zstd_parameters(level: int):
    """The zstd parameters for a level.

    For the fast levels (<= 1), a 128 KB window and a 1024-entry hash table, which
    compress MPI08 masks (long zero runs, rows of 1004 bytes) to about the same size as
    level 1's defaults, faster (``bench/writer_ablation.py`` measures it: bench/README.md).
    """
    import zstandard

    if level > 1:
        return zstandard.ZstdCompressionParameters.from_level(level)
    return zstandard.ZstdCompressionParameters.from_level(level, window_log=17, hash_log=10)


def _compressor(compression: str, zstd_level: int):
    """A compress(buffer) -> bytes function, safe to call from several threads."""
    compression = COMPRESSION.check(compression)
    if compression == 'zstd':
        import zstandard

        local = threading.local()  # a ZstdCompressor must not be shared between threads

        def compress_zstd(data) -> bytes:
            context = getattr(local, 'context', None)
            if context is None:
                context = local.context = zstandard.ZstdCompressor(
                    compression_params=zstd_parameters(zstd_level))
            return context.compress(data)
        return compress_zstd
    if compression == 'lz4':
        import lz4.frame

        return lz4.frame.compress
    return None  # 'none'


_INDEX_HEAD = struct.Struct('<BQHI')  # opcode, record length, channel, entries length

#: Serialised chunk indexes kept in memory before they move to a temporary file.
INDEX_MEMORY_BYTES = 256 << 10


class _PackedRecords:
    """Records kept serialised in a temporary file (in memory up to 256 KB).

    The chunk index of a recording grows with its length (one record per chunk, several
    times larger as a ChunkIndex object than serialised: bench/README.md) and is needed
    only for the summary, so an hour of looped playback does not hold it in memory.
    """

    __slots__ = ('file', 'count')

    def __init__(self) -> None:
        self.file = tempfile.SpooledTemporaryFile(max_size=INDEX_MEMORY_BYTES)
        self.count = 0

    def append(self, record) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self.file.write(builder.end())
        self.count += 1

    def read(self) -> bytes:
        """Every record, in order."""
        self.file.seek(0)
        data = self.file.read()
        self.file.seek(0, 2)
        return data

    def __len__(self) -> int:
        return self.count


def _message_index(channel_id: int, records: list[tuple[int, int]]) -> bytes:
    """A MessageIndex record (what mcap.records.MessageIndex writes), packed at once.

    It is packed with ``struct``, which is faster than numpy for the few entries a channel
    has in a chunk.
    """
    count = 2 * len(records)
    return _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * count, channel_id, 8 * count) + \
        struct.pack(f'<{count}Q', *[value for record in records for value in record])


class McapWriter:
    """Write an MCAP file to an open binary stream.

    Args:
        stream: a writable, seekable-or-not binary stream (offsets are counted here).
        compression: ``zstd`` (default), ``lz4`` or ``none``.
        chunk_size: uncompressed bytes after which a chunk is closed.
        zstd_level: zstd compression level.
        chunk_crc: compute each chunk's uncompressed CRC32 (0 = not computed is
            allowed by the format and skips a pass over every byte).
        background: compress and write on a background thread.
        name: what to call the file in error messages.
    """

    def __init__(self, stream: IO[bytes], *, compression: str = 'zstd',
                 chunk_size: int = 4 << 20, zstd_level: int = 1, chunk_crc: bool = True,
                 background: bool = True, name: str = 'the MCAP file') -> None:
        self._stream = stream
        self._name = name
        self._compression = compression
        self._compress = _compressor(compression, zstd_level)
        self._chunk_size = chunk_size
        self._chunk_crc = chunk_crc
        self._offset = 0
        # Chunk buffers are recycled once written: no reallocation and no fresh
        # (page-faulting) memory per chunk.
        self._capacity = chunk_size + (2 << 20)
        self._free_buffers: queue.SimpleQueue = queue.SimpleQueue()
        self._chunk = self._new_chunk(0)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes = _PackedRecords()
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start = 0
        self._end = 0
        self._error: BaseException | None = None
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        self._finished = False
        # Set by close(): the writer thread stops at once, even while a chunk's lock is
        # held by a caller that an exception (Ctrl-C's KeyboardInterrupt) left mid-pack.
        self._closing = False
        if background:
            # One thread packs and writes in order; the caller helps it pack when it
            # falls behind (flush_chunk). Measured: a second packing thread of its own
            # only adds contention on 2 cores.
            self._queue = queue.Queue(maxsize=4)  # bounds memory to a few chunks
            self._thread = threading.Thread(target=self._work, name='mcap-writer', daemon=True)
            self._thread.start()

    # --- the background side ------------------------------------------------------

    def _work(self) -> None:
        assert self._queue is not None
        while True:
            job = self._queue.get()
            try:
                if job is None:
                    return
                if self._error is None and not self._closing:
                    job()
            except BaseException as exc:  # kept and raised on the caller's thread
                self._error = exc
            finally:
                self._queue.task_done()

    def _submit(self, job) -> None:
        self._raise_pending()
        if self._queue is None:
            try:
                job()
            except OSError as exc:
                raise self._failure(exc) from exc
        else:
            self._queue.put(job)

    def _raise_pending(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            if isinstance(error, OSError):
                raise self._failure(error) from error
            raise error

    def _failure(self, error: OSError) -> OutputError:
        return OutputError(self._name, f'writing {self._name} failed: '
                           f'{describe_write_error(error)}')

    def _write(self, data) -> int:
        offset = self._offset
        self._stream.write(data)
        self._offset += len(data)
        return offset

    def _write_record(self, record) -> tuple[int, int]:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        return self._write(data), len(data)

    def _new_chunk(self, needed: int) -> _Chunk:
        if needed > self._capacity:
            return _Chunk(bytearray(needed))  # one oversized message: its own buffer
        try:
            return _Chunk(self._free_buffers.get_nowait())
        except queue.Empty:
            return _Chunk(bytearray(self._capacity))

    def _pack_chunk(self, chunk: _Chunk) -> tuple[bytes | memoryview, int]:
        """(compressed records, CRC of the uncompressed records) of a chunk.

        Its deferred payloads are filled first, each checksummed right after it is written.
        """
        crc, checked = chunk.crc, chunk.checked
        with memoryview(chunk.data) as view:
            for offset, length, fill in chunk.fills:
                with view[offset:offset + length] as payload:
                    fill(payload)
                if self._chunk_crc:
                    crc = crc32(view[checked:offset + length], crc)
                    checked = offset + length
            chunk.fills = []
            if self._chunk_crc and checked < chunk.size:
                crc = crc32(view[checked:chunk.size], crc)
        data = memoryview(chunk.data)[:chunk.size]
        if self._compress is None:
            return data, crc
        with data:
            return self._compress(data), crc

    def _check(self, chunk: _Chunk) -> None:
        """Extend the chunk's CRC over the messages completed since the last check.

        They cover every byte before ``chunk.size``, unless a deferred payload is still to
        be filled. It runs on the caller's thread, while an image just filled in place is
        in this core's cache, cheaper than a pass over the whole chunk when it is packed.
        """
        if self._chunk_crc and not chunk.fills and chunk.checked < chunk.size:
            with memoryview(chunk.data) as view:
                chunk.crc = crc32(view[chunk.checked:chunk.size], chunk.crc)
            chunk.checked = chunk.size

    def _pack(self, chunk: _Chunk, wait: bool = True) -> None:
        """Pack ``chunk`` unless another thread has (or, without ``wait``, is doing it).

        The writer thread waits in short steps: a KeyboardInterrupt raised in the caller
        right after its ``acquire`` (Python checks for signals after each call) leaves the
        lock held for good, and ``close`` must still be able to stop this thread.
        """
        if wait:
            while not chunk.lock.acquire(timeout=0.05):
                if self._closing:
                    return
        elif not chunk.lock.acquire(blocking=False):
            return
        try:
            if chunk.packed is None:
                chunk.packed = self._pack_chunk(chunk)
        finally:
            chunk.lock.release()

    def _write_chunk(self, chunk: _Chunk) -> None:
        self._pack(chunk)
        if self._closing:
            return
        assert chunk.packed is not None
        compressed, crc = chunk.packed
        chunk.packed = None
        self._write_packed_chunk(chunk, compressed, crc)
        del compressed
        if len(chunk.data) == self._capacity:
            self._free_buffers.put(chunk.data)

    def _write_packed_chunk(self, chunk: _Chunk, compressed, crc: int) -> None:
        compression = '' if self._compression == 'none' else self._compression
        name = compression.encode()
        body_length = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(compressed)
        head = struct.pack(f'<BQQQQII{len(name)}sQ', Opcode.CHUNK, body_length, chunk.start,
                           chunk.end, chunk.size, crc, len(name), name, len(compressed))
        start = self._write(head)
        self._write(compressed)
        chunk_length = self._offset - start
        index_start = position = self._offset
        offsets = {}
        indexes = []
        for channel_id, records in chunk.indexes.items():
            index = _message_index(channel_id, records)
            offsets[channel_id] = position
            position += len(index)
            indexes.append(index)
        self._write(b''.join(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.start, message_end_time=chunk.end,
            chunk_start_offset=start, chunk_length=chunk_length,
            message_index_offsets=offsets, message_index_length=self._offset - index_start,
            compression=compression, compressed_size=len(compressed),
            uncompressed_size=chunk.size))

    # --- the caller's side ---------------------------------------------------------

    def start(self, profile: str = 'ros2', library: str = 'mpi08_ros') -> None:
        """Write the magic and the Header record."""
        self._submit(lambda: (self._write(MAGIC), self._write_record(Header(profile, library))))

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema (written at once, outside chunks); returns its id."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._submit(lambda: self._write_record(schema))
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str]) -> int:
        """Register a channel (written at once, outside chunks); returns its id."""
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, metadata=dict(metadata),
                          schema_id=schema_id)
        self._channels.append(channel)
        self._submit(lambda: self._write_record(channel))
        return channel.id

    def reserve(self, channel_id: int, log_time: int, publish_time: int, length: int,
                sequence: int = 0) -> memoryview:
        """Add a message of ``length`` bytes and return its payload.

        The payload is to be filled in place before the next call on this writer.
        """
        position = self._allocate(channel_id, log_time, publish_time, length, sequence)
        return memoryview(self._chunk.data)[position:position + length]

    def defer(self, channel_id: int, log_time: int, publish_time: int, length: int,
              fill: Fill, sequence: int = 0) -> None:
        """Add a message of ``length`` bytes whose payload ``fill(payload)`` writes later.

        ``fill`` runs when the chunk is packed, on whichever thread packs it (so ``fill``
        must be thread-safe and must not call this writer).
        """
        position = self._allocate(channel_id, log_time, publish_time, length, sequence)
        self._chunk.fills.append((position, length, fill))

    def _allocate(self, channel_id: int, log_time: int, publish_time: int, length: int,
                  sequence: int) -> int:
        """Append a message's record to the current chunk (a new one when it is full).

        It returns the payload's offset in the chunk buffer.
        """
        needed = _MESSAGE.size + length
        chunk = self._chunk
        self._check(chunk)  # the previous message is complete (reserve's contract)
        if chunk.count and (chunk.size >= self._chunk_size or
                            chunk.size + needed > len(chunk.data)):
            self.flush_chunk()
            chunk = self._chunk
        if chunk.count == 0:
            if needed > len(chunk.data):
                # An oversized message gets its own buffer; keep the one it displaces.
                self._free_buffers.put(chunk.data)
                chunk = self._chunk = self._new_chunk(needed)
            chunk.start = chunk.end = log_time
        else:
            if log_time < chunk.start:
                chunk.start = log_time
            elif log_time > chunk.end:
                chunk.end = log_time
        position = chunk.size
        chunk.indexes[channel_id].append((log_time, position))
        _MESSAGE.pack_into(chunk.data, position, Opcode.MESSAGE, _MESSAGE_FIXED + length,
                           channel_id, sequence, log_time, publish_time)
        chunk.size = position + needed
        chunk.count += 1
        if self._message_count == 0:
            self._start = self._end = log_time
        elif log_time < self._start:
            self._start = log_time
        elif log_time > self._end:
            self._end = log_time
        self._message_count += 1
        self._counts[channel_id] += 1
        return position + _MESSAGE.size

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data,
                    sequence: int = 0) -> None:
        """Append a message to the current chunk."""
        if not isinstance(data, (bytes, bytearray)):
            data = memoryview(data).cast('B')  # its length in bytes, whatever its format
        length = len(data)
        position = self._allocate(channel_id, log_time, publish_time, length, sequence)
        self._chunk.data[position:position + length] = data  # same length: a copy, no resize

    def flush_chunk(self) -> None:
        """Close the current chunk and hand it to the writer thread."""
        chunk = self._chunk
        if chunk.count == 0:
            return
        self._check(chunk)
        self._chunk = self._new_chunk(0)
        self._submit(lambda: self._write_chunk(chunk))
        if self._queue is not None and self._queue.qsize() > _HELP_AFTER:
            # The writer thread is behind: pack this chunk here, while it works on the
            # older ones (it writes this one, in order, when it gets to it).
            self._pack(chunk, wait=False)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record (data section, indexed)."""
        self.flush_chunk()
        record = Metadata(name=name, metadata=dict(data))

        def job() -> None:
            offset, length = self._write_record(record)
            self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))
        self._submit(job)

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int,
                       create_time: int = 0) -> None:
        """An Attachment record (data section, indexed)."""
        self.flush_chunk()
        record = Attachment(create_time=create_time, log_time=log_time, name=name,
                            media_type=media_type, data=bytes(data))

        def job() -> None:
            offset, length = self._write_record(record)
            self._attachment_indexes.append(AttachmentIndex(
                offset=offset, length=length, log_time=log_time, create_time=create_time,
                data_size=len(record.data), name=name, media_type=media_type))
        self._submit(job)

    def wait(self) -> None:
        """Block until everything submitted is written (raises a pending error)."""
        if self._queue is not None:
            self._queue.join()
        self._raise_pending()

    @property
    def message_count(self) -> int:
        """Messages added so far."""
        return self._message_count

    @property
    def channel_message_counts(self) -> dict[int, int]:
        """Messages per channel id so far."""
        return dict(self._counts)

    @property
    def time_range(self) -> tuple[int, int]:
        """(first, last) log time so far (0, 0 before any message)."""
        return self._start, self._end

    @property
    def bytes_written(self) -> int:
        """Bytes written to the stream so far."""
        return self._offset

    def finish(self) -> None:
        """Write the last chunk, the summary section and the footer; stop the thread."""
        if self._finished:
            return
        self.flush_chunk()
        self.wait()
        self._finished = True
        self._stop_thread()
        try:
            self._write_summary()
        except OSError as exc:
            raise self._failure(exc) from exc
        finally:
            self._chunk_indexes.file.close()

    def close(self) -> None:
        """Stop the background thread without writing a summary.

        This is for after a failure or an interruption: what is still queued is dropped,
        not written.
        """
        self._finished = True
        self._closing = True
        self._stop_thread()
        self._chunk_indexes.file.close()

    def _stop_thread(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            assert self._queue is not None
            self._queue.put(None)
            self._thread.join()
        self._thread = None

    def _write_summary(self) -> None:
        self._write_record(DataEnd(0))
        summary_start = self._offset
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode, records) -> None:
            begin = builder.count
            if isinstance(records, _PackedRecords):
                builder.write(records.read())
            else:
                for record in records:
                    record.write(builder)
            if records:
                offsets.append(SummaryOffset(group_opcode=opcode,
                                             group_start=summary_start + begin,
                                             group_length=builder.count - begin))

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [Statistics(
            message_count=self._message_count, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._start, message_end_time=self._end,
            channel_message_counts=dict(sorted(self._counts.items())))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                     summary_offset_start), crc)
        self._write(summary)
        self._write_record(Footer(summary_start=summary_start,
                                  summary_offset_start=summary_offset_start, summary_crc=crc))
        self._write(MAGIC)
        self._stream.flush()
