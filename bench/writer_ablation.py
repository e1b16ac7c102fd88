"""Writer ablation: our McapWriter against mcap.writer.Writer, same CDR bytes, one run.

    PYTHONPATH=. .venv/bin/python bench/writer_ablation.py [--runs 5] [--frames 400]

Four parts; the first three interleaved (the variants take turns, in a rotated order,
``--runs`` times) and reported as median (min-max):

1. Replay: ``--window`` frames of the 8-view 1004x1004 benchmark take are serialised once
   by TakeStream and replayed with shifted log times to ``--frames`` frames, through
   (a) McapWriter as convert configures it (4 MiB chunks, zstd level 1 with
   ``zstd_parameters``, CRC, background thread), (a2) the same on the caller's thread,
   (b) mcap.writer.Writer on a writer thread fed through a queue, (b2) the same with
   mcap's zstd call swapped for ours, (b3) and its zlib CRC for ISA-L's, (c)
   mcap.writer.Writer on the caller's thread. Output goes to a byte-counting sink.
2. Pipeline: TakeStream decoding every frame (as convert does) into (d) McapWriter.reserve
   (masks decoded into the chunk), (d2) a scratch buffer then McapWriter.add_message,
   (e) the library on a writer thread, and (0) a null writer: the decode-only baseline.
3. Whole ``convert`` processes (the real CLI, a real file) with our writer, the library
   on a thread, and a null writer, swapped in for McapWriter in the recorder.
4. The per-chunk passes (zstd variants, CRC-32 variants, a BytesIO copy) on real frames.

Before timing, every writer's output of a short run is read back with mcap's reader and
must hold the same messages (topics, log times, bytes).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import hashlib
import io
import os
import queue
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # before bench/ itself, whose bench.py would shadow the package

FPS = 40.0
CHUNK_SIZE = 4 << 20


# --- writers with McapWriter's interface -------------------------------------------------------


class _Scratch:
    """reserve() for writers that need ready bytes: a reused buffer per channel, handed
    to ``commit`` at the next call on the writer (reserve's contract)."""

    def __init__(self) -> None:
        self._buffers: dict[int, bytearray] = {}
        self._pending = None

    def reserve(self, channel_id, log_time, publish_time, length, sequence=0):
        self.commit()
        buffer = self._buffers.get(channel_id)
        if buffer is None or len(buffer) != length:
            buffer = self._buffers[channel_id] = bytearray(length)
        self._pending = (channel_id, log_time, publish_time, buffer, sequence)
        return memoryview(buffer)

    def commit(self) -> None:
        if self._pending is not None:
            pending, self._pending = self._pending, None
            self._add_ready(*pending)

    def _add_ready(self, channel_id, log_time, publish_time, data, sequence) -> None:
        raise NotImplementedError


class ScratchThenWrite(_Scratch):
    """McapWriter, but images are decoded into a scratch buffer and then copied in by
    add_message (what convert would do without reserve)."""

    def __init__(self, stream, **options) -> None:
        super().__init__()
        from mpi08_ros.recording.mcap_writer import McapWriter

        self._inner = McapWriter(stream, **options)

    def _add_ready(self, channel_id, log_time, publish_time, data, sequence) -> None:
        self._inner.add_message(channel_id, log_time, publish_time, data, sequence)

    def add_message(self, *args, **kwargs) -> None:
        self.commit()
        self._inner.add_message(*args, **kwargs)

    def finish(self) -> None:
        self.commit()
        self._inner.finish()

    def __getattr__(self, name):
        return getattr(self._inner, name)


class LibraryMcapWriter(_Scratch):
    """McapWriter's interface on ``mcap.writer.Writer``. With ``background`` the caller
    only queues calls; a writer thread makes them (add_message, chunk compression, CRC and
    the write), as McapWriter's thread compresses and writes."""

    def __init__(self, stream, *, compression: str = 'zstd', chunk_size: int = CHUNK_SIZE,
                 zstd_level: int = 1, chunk_crc: bool = True, background: bool = True,
                 name: str = '', queue_size: int = 32) -> None:
        super().__init__()
        from mcap.writer import CompressionType, Writer

        del zstd_level, name  # the library has no zstd level: zstandard.compress(), level 3
        self._stream = stream
        self._writer = Writer(stream, chunk_size=chunk_size,
                              compression=CompressionType[compression.upper()],
                              enable_crcs=chunk_crc)
        self._schemas = self._channels = 0
        self.message_count = 0
        self._counts: dict[int, int] = {}
        self._range = (0, 0)
        self._written: int | None = None
        self._error: BaseException | None = None
        self._queue: queue.Queue | None = None
        self._thread = None
        if background:
            self._queue = queue.Queue(maxsize=queue_size)
            self._thread = threading.Thread(target=self._work, name='mcap-library', daemon=True)
            self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._queue.get()
            if job is None:
                return
            if self._error is None:
                try:
                    job[0](*job[1:])
                except BaseException as exc:  # raised on the caller's thread
                    self._error = exc

    def _call(self, *job) -> None:
        if self._error is not None:
            raise self._error
        if self._queue is None:
            job[0](*job[1:])
        else:
            self._queue.put(job)

    def start(self, profile: str = 'ros2', library: str = 'mcap-python') -> None:
        self._call(self._writer.start, profile, library)

    def add_schema(self, name, encoding, data) -> int:
        self.commit()
        self._schemas += 1
        self._call(self._writer.register_schema, name, encoding, data)
        return self._schemas

    def add_channel(self, topic, message_encoding, schema_id, metadata) -> int:
        self.commit()
        self._channels += 1
        self._call(self._writer.register_channel, topic, message_encoding, schema_id,
                   dict(metadata))
        return self._channels

    def add_message(self, channel_id, log_time, publish_time, data, sequence=0) -> None:
        self.commit()
        self._add_ready(channel_id, log_time, publish_time, data, sequence)

    def _add_ready(self, channel_id, log_time, publish_time, data, sequence) -> None:
        if not isinstance(data, bytes):
            data = bytes(data)  # the caller may reuse its buffer
        start, end = self._range
        self._range = ((log_time, log_time) if not self.message_count else
                       (min(start, log_time), max(end, log_time)))
        self.message_count += 1
        self._counts[channel_id] = self._counts.get(channel_id, 0) + 1
        self._call(self._writer.add_message, channel_id, log_time, data, publish_time,
                   sequence)

    def add_metadata(self, name, data) -> None:
        self.commit()
        self._call(self._writer.add_metadata, name, dict(data))

    def add_attachment(self, name, media_type, data, log_time, create_time=0) -> None:
        self.commit()
        self._call(self._writer.add_attachment, create_time, log_time, name, media_type,
                   bytes(data))

    @property
    def channel_message_counts(self) -> dict[int, int]:
        return dict(self._counts)

    @property
    def time_range(self) -> tuple[int, int]:
        return self._range

    @property
    def bytes_written(self) -> int:
        return self._stream.tell() if self._written is None else self._written

    def finish(self) -> None:
        self.commit()
        self._call(self._writer.finish)
        self.close()
        if self._error is not None:
            raise self._error
        self._written = self._stream.tell()  # the recorder closes the file before asking

    def close(self) -> None:
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None


class NullMcapWriter(_Scratch):
    """Writes nothing: what convert costs without a writer (images still decoded)."""

    def __init__(self, stream, **_) -> None:
        super().__init__()
        self.message_count = 0
        self._counts: dict[int, int] = {}
        self._ids = 0

    def start(self, *_) -> None:
        pass

    def add_schema(self, *_) -> int:
        self._ids += 1
        return self._ids

    add_channel = add_schema

    def add_message(self, channel_id, *_args, **_kwargs) -> None:
        self.commit()
        self._add_ready(channel_id)

    def _add_ready(self, channel_id, *_) -> None:
        self.message_count += 1
        self._counts[channel_id] = self._counts.get(channel_id, 0) + 1

    def add_metadata(self, *_) -> None:
        pass

    def add_attachment(self, *_args, **_kwargs) -> None:
        pass

    channel_message_counts = property(lambda self: dict(self._counts))
    time_range = property(lambda self: (0, 0))
    bytes_written = property(lambda self: 0)

    def finish(self) -> None:
        self.commit()

    def close(self) -> None:
        pass


@contextlib.contextmanager
def library_patched(crc: bool = False):
    """mcap.writer calls ``zstandard.compress(data)`` (level 3; no way to pass a level or
    parameters) and ``zlib.crc32``: swap in our level-1 compressor (and with ``crc``,
    ISA-L's CRC-32) for the duration, to see what is left of the difference."""
    import types

    import mcap.writer
    import zstandard

    from mpi08_ros.recording.mcap_writer import crc32, zstd_parameters

    compressor = zstandard.ZstdCompressor(compression_params=zstd_parameters(1))
    original = mcap.writer.zstandard, mcap.writer.zlib
    mcap.writer.zstandard = types.SimpleNamespace(compress=compressor.compress)
    if crc:
        mcap.writer.zlib = types.SimpleNamespace(crc32=crc32)
    try:
        yield
    finally:
        mcap.writer.zstandard, mcap.writer.zlib = original


class CountingSink:
    """A write-only stream that counts bytes (the library needs tell()). Not a RawIOBase,
    which mcap.writer.Writer would wrap in a BufferedWriter that it never flushes."""

    def __init__(self) -> None:
        self.count = 0

    def flush(self) -> None:
        pass

    def write(self, data) -> int:
        n = len(data) if not isinstance(data, memoryview) else data.nbytes
        self.count += n
        return n

    def tell(self) -> int:
        return self.count


def _ours(stream, **extra):
    from mpi08_ros.recording.mcap_writer import McapWriter

    return McapWriter(stream, **{**CONVERT_OPTIONS, **extra})


CONVERT_OPTIONS = dict(compression='zstd', chunk_size=CHUNK_SIZE, zstd_level=1, chunk_crc=True,
                       background=True)

#: name -> (make_writer(stream), context manager factory)
REPLAY = {
    '(a) ours: McapWriter.add_message, bg thread': (_ours, contextlib.nullcontext),
    "(a2) ours on the caller's thread": (lambda s: _ours(s, background=False),
                                        contextlib.nullcontext),
    '(b) mcap Writer on a writer thread': (
        lambda s: LibraryMcapWriter(s, **CONVERT_OPTIONS), contextlib.nullcontext),
    '(b2) = (b) + our zstd call (patched in)': (
        lambda s: LibraryMcapWriter(s, **CONVERT_OPTIONS), library_patched),
    '(b3) = (b) + our zstd and ISA-L CRC': (
        lambda s: LibraryMcapWriter(s, **CONVERT_OPTIONS),
        lambda: library_patched(crc=True)),
    "(c) mcap Writer on the caller's thread": (
        lambda s: LibraryMcapWriter(s, **{**CONVERT_OPTIONS, 'background': False}),
        contextlib.nullcontext),
}
PIPELINE = {
    '(d) decode + ours, reserve() (= convert)': (_ours, contextlib.nullcontext),
    '(d2) decode + ours, scratch + add_message': (
        lambda s: ScratchThenWrite(s, **CONVERT_OPTIONS), contextlib.nullcontext),
    '(e) decode + mcap Writer on a writer thread': (
        lambda s: LibraryMcapWriter(s, **CONVERT_OPTIONS), contextlib.nullcontext),
    '(0) decode + null writer': (NullMcapWriter, contextlib.nullcontext),
}


# --- the workloads ------------------------------------------------------------------------------


def register(writer, topics) -> list[int]:
    """Schemas and channels as TakeRecorder registers them; channel id per topic index."""
    from mpi08_ros.messages import names
    from mpi08_ros.messages.topics import qos_for
    from mpi08_ros.recording import schemas
    from mpi08_ros.recording.rosbag2_metadata import qos_profiles_yaml

    writer.start('ros2', 'writer ablation')
    schema_ids: dict[str, int] = {}
    channels = []
    for topic in topics:
        if topic.type_name not in schema_ids:
            schema_ids[topic.type_name] = writer.add_schema(
                topic.type_name, 'ros2msg', schemas.message_definition(topic.type_name).encode())
        channels.append(writer.add_channel(names.absolute(topic.name), 'cdr',
                                           schema_ids[topic.type_name], {
                                               'offered_qos_profiles':
                                                   qos_profiles_yaml(qos_for(topic.role, 100)),
                                               'topic_type_hash':
                                                   schemas.type_hash(topic.type_name)}))
    return channels


class Workload:
    def __init__(self, take, frames: int, window: int) -> None:
        from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS
        from mpi08_ros.messages.take_stream import TakeStream

        self.take, self.frames = take, frames
        self.origin = DEFAULT_ORIGIN_NS
        self.stream = TakeStream(take)
        self.static = self.stream.static_messages()
        self.window = [self.stream.frame_messages(i) for i in range(window)]
        self.frame_bytes = [sum(len(d) for _, d in frame) for frame in self.window]

    def stamp(self, k: int) -> int:
        return self.origin + round(k * 1e9 / FPS)

    def payload_bytes(self, frames: int) -> int:
        return sum(self.frame_bytes[k % len(self.window)] for k in range(frames))

    def replay(self, writer, frames: int) -> None:
        """The pre-serialised window, replayed with shifted log times."""
        channels = register(writer, self.stream.topics)
        for topic, data in self.static:
            writer.add_message(channels[topic], self.origin, self.origin, data)
        window = self.window
        for k in range(frames):
            stamp = self.stamp(k)
            for topic, data in window[k % len(window)]:
                writer.add_message(channels[topic], stamp, stamp, data)
        writer.finish()

    def pipeline(self, writer, frames: int) -> None:
        """Decode every frame as convert does (write_frame) into the writer."""
        channels = register(writer, self.stream.topics)
        for topic, data in self.static:
            writer.add_message(channels[topic], self.origin, self.origin, data)
        for k in range(frames):
            stamp = self.stamp(k)
            self.stream.write_frame(
                k % self.take.num_frames, 0,
                lambda topic, data, s=stamp: writer.add_message(channels[topic], s, s, data),
                lambda topic, length, s=stamp: writer.reserve(channels[topic], s, s, length))
        writer.finish()


def digest(data: bytes) -> tuple[int, str]:
    """(messages, sha256 over topic, log time and bytes in file order) of an MCAP file."""
    from mcap.reader import make_reader

    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    h, n = hashlib.sha256(), 0
    for _, channel, message in reader.iter_messages(log_time_order=False):
        h.update(channel.topic.encode())
        h.update(message.log_time.to_bytes(8, 'little'))
        h.update(message.data)
        n += 1
    return n, h.hexdigest()[:16]


def check_same_output(workload: Workload, frames: int) -> list[str]:
    lines = []
    for part, variants, run in (('replay', REPLAY, workload.replay),
                                ('pipeline', PIPELINE, workload.pipeline)):
        seen = set()
        for name, (make, context) in variants.items():
            if 'null' in name:
                continue
            sink = io.BytesIO()
            with context():
                run(make(sink), frames)
            seen.add(digest(sink.getvalue()))
        assert len(seen) == 1, (part, seen)
        (count, sha), = seen
        lines.append(f'{part}: every writer wrote the same {count} messages '
                     f'({frames} frames; sha256 {sha}), CRCs valid')
    return lines


def time_variants(variants: dict, run, frames: int, runs: int) -> dict:
    """{name: [(wall s, cpu s, output bytes)]}, interleaved in a rotated order."""
    names = list(variants)
    results: dict[str, list] = {name: [] for name in names}
    for r in range(runs):
        for name in names[r % len(names):] + names[:r % len(names)]:
            make, context = variants[name]
            gc.collect()
            sink = CountingSink()
            with context():
                wall, cpu = time.perf_counter(), time.process_time()
                run(make(sink), frames)
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            results[name].append((wall, cpu, sink.count))
    return results


# --- whole convert processes ------------------------------------------------------------------


def convert_driver(kind: str, argv: list[str]) -> None:
    """Run the convert CLI with McapWriter replaced (``library``, ``null``) or not."""
    if kind != 'ours':
        from mpi08_ros.recording import recorder

        recorder.McapWriter = {'library': LibraryMcapWriter, 'null': NullMcapWriter}[kind]
    from mpi08_ros.cli.convert import main

    main(argv)


def time_converts(take_dir: Path, runs: int, out_dir: Path) -> dict:
    kinds = ['ours', 'library', 'null']
    results: dict[str, list] = {k: [] for k in kinds}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for r in range(runs):
        for kind in kinds[r % 3:] + kinds[:r % 3]:
            out = out_dir / f'{kind}.mcap'
            began = time.perf_counter()
            process = subprocess.Popen(
                [sys.executable, __file__, '--convert-with', kind, '--', str(take_dir), '-o',
                 str(out), '--quiet'], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            _, status, usage = os.wait4(process.pid, 0)
            wall = time.perf_counter() - began
            err = process.stderr.read().decode()
            assert os.waitstatus_to_exitcode(status) == 0, err
            results[kind].append((wall, usage.ru_utime + usage.ru_stime, out.stat().st_size))
    return results


# --- where the time goes, per chunk ------------------------------------------------------------


def chunk_costs(workload: Workload, reps: int) -> list[str]:
    """ms per 4 MiB of real frames (the first 4 MiB of 16 frames spread over the take) for the
    per-chunk passes each writer makes, interleaved, median (min-max) of ``reps``."""
    import zlib

    import zstandard

    from mpi08_ros.recording.mcap_writer import crc32, zstd_parameters

    step = max(1, workload.take.num_frames // 16)
    chunks = [b''.join(d for _, d in workload.stream.frame_messages(index))
              [:CHUNK_SIZE] for index in range(0, workload.take.num_frames, step)][:16]
    ours = zstandard.ZstdCompressor(compression_params=zstd_parameters(1))
    level1 = zstandard.ZstdCompressor(level=1)

    def via_bytesio(data):
        builder = io.BytesIO()
        builder.write(data)
        return builder.getvalue()
    passes = {
        'zstd, ours (level 1, window 2^17, hash 2^10)': ours.compress,
        'zstd, level 1 defaults': level1.compress,
        'zstd, mcap.writer (zstandard.compress: level 3)': zstandard.compress,
        'CRC-32, ISA-L (ours)': crc32,
        'CRC-32, zlib (mcap.writer)': zlib.crc32,
        'one copy into and out of a BytesIO (mcap records)': via_bytesio,
    }
    times: dict[str, list[float]] = {name: [] for name in passes}
    for _ in range(reps):
        for name, run in passes.items():
            began = time.perf_counter()
            for chunk in chunks:
                run(chunk)
            times[name].append((time.perf_counter() - began) / len(chunks))
    sizes = {name: sum(len(run(c)) for c in chunks) for name, run in passes.items()
             if name.startswith('zstd')}
    lines = []
    for name, values in times.items():
        extra = f', {sizes[name]:,d} bytes for {len(chunks)} chunks' if name in sizes else ''
        lines.append(f'{name:48s} {spread(values, 1e3)} ms{extra}')
    return lines


# --- report ------------------------------------------------------------------------------------


def spread(values: list[float], scale: float) -> str:
    values = [v * scale for v in values]
    return f'{statistics.median(values):6.2f} ({min(values):.2f}-{max(values):.2f})'


def table(results: dict, frames: int, payload: int) -> list[str]:
    lines = [f'{"variant":46s} {"wall ms/frame":>20s} {"CPU ms/frame":>20s} {"MB/s":>7s} '
             f'{"x real":>7s} {"output bytes":>13s}']
    for name, rows in results.items():
        walls, cpus = [r[0] for r in rows], [r[1] for r in rows]
        wall = statistics.median(walls)
        lines.append(f'{name:46s} {spread(walls, 1e3 / frames):>20s} '
                     f'{spread(cpus, 1e3 / frames):>20s} {payload / wall / 1e6:7.0f} '
                     f'{frames / FPS / wall:6.1f}x {rows[0][2]:13,d}')
    return lines


def ratio_line(results: dict, slower: str, faster: str, what: str) -> str:
    a = statistics.median(r[0] for r in results[slower])
    b = statistics.median(r[0] for r in results[faster])
    ca = statistics.median(r[1] for r in results[slower])
    cb = statistics.median(r[1] for r in results[faster])
    return (f'{what}: {a / b:.2f}x wall ({(a - b) * 1e3:+.0f} ms), {ca / cb:.2f}x CPU '
            f'({(ca - cb) * 1e3:+.0f} ms)')


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--runs', type=int, default=5)
    p.add_argument('--frames', type=int, default=400)
    p.add_argument('--window', type=int, default=40)
    p.add_argument('--check-frames', type=int, default=60)
    p.add_argument('--skip-convert', action='store_true')
    args = p.parse_args()

    import mcap
    import zstandard

    from bench.take import bench_take
    from mpi08_ros import open_take

    take_dir = bench_take(args.frames)
    take = open_take(take_dir)
    print(f'machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; '
          f'mcap {mcap.__version__}, zstandard {zstandard.__version__}')
    print(f'take: {take_dir.name}, {len(take.views)} views {take.image_size()}, '
          f'{args.frames} frames; window of {args.window} frames serialised in memory')
    workload = Workload(take, args.frames, args.window)
    payload = workload.payload_bytes(args.frames)
    print(f'CDR payload: {payload / args.frames / 1e6:.2f} MB per frame, '
          f'{sum(len(f) for f in workload.window) // args.window} messages per frame')
    for line in check_same_output(workload, args.check_frames):
        print(line)
    print(f'\n1. replay, writer only ({args.frames} frames, median (min-max) of {args.runs}):')
    replay = time_variants(REPLAY, workload.replay, args.frames, args.runs)
    for line in table(replay, args.frames, payload):
        print('  ' + line)
    names = list(REPLAY)
    print('  ' + ratio_line(replay, names[2], names[0], 'library thread (b) / ours (a)'))
    print('  ' + ratio_line(replay, names[3], names[0], 'library thread, our zstd (b2) / ours'))
    print('  ' + ratio_line(replay, names[4], names[0], 'library, our zstd and CRC (b3) / ours'))
    print('  ' + ratio_line(replay, names[5], names[1], "library inline (c) / ours inline (a2)"))

    print(f'\n2. pipeline: decode + writer ({args.frames} frames, median (min-max) of '
          f'{args.runs}):')
    pipeline = time_variants(PIPELINE, workload.pipeline, args.frames, args.runs)
    for line in table(pipeline, args.frames, payload):
        print('  ' + line)
    names = list(PIPELINE)
    print('  ' + ratio_line(pipeline, names[1], names[0], 'scratch + add_message (d2) / '
                            'reserve (d)'))
    print('  ' + ratio_line(pipeline, names[2], names[0], 'library thread (e) / ours (d)'))
    print('  ' + ratio_line(pipeline, names[0], names[3], 'ours (d) / null writer (0)'))

    if not args.skip_convert:
        whole_convert(take_dir, args.frames, args.runs)
    print('\n4. where the time goes: per 4 MiB chunk of real frames (median (min-max) of 15):')
    for line in chunk_costs(workload, 15):
        print('  ' + line)


def whole_convert(take_dir: Path, frames: int, runs: int) -> None:
    print(f'\n3. whole convert process, {take_dir.name} -> real file (median (min-max) of '
          f'{runs}, seconds):')
    with tempfile.TemporaryDirectory(prefix='writer_ablation_') as tmp:
        converts = time_converts(take_dir, runs, Path(tmp))
    print(f'  {"writer":10s} {"wall s":>20s} {"CPU s":>20s} {"x real":>7s} {"file bytes":>13s}')
    for kind, rows in converts.items():
        walls, cpus = [r[0] for r in rows], [r[1] for r in rows]
        print(f'  {kind:10s} {spread(walls, 1):>20s} {spread(cpus, 1):>20s} '
              f'{frames / FPS / statistics.median(walls):6.1f}x {rows[0][2]:13,d}')
    print('  ' + ratio_line(converts, 'library', 'ours', 'convert, library thread / ours'))
    ours = statistics.median(r[0] for r in converts['ours'])
    null = statistics.median(r[0] for r in converts['null'])
    ours_cpu = statistics.median(r[1] for r in converts['ours'])
    null_cpu = statistics.median(r[1] for r in converts['null'])
    library = statistics.median(r[0] for r in converts['library'])
    library_cpu = statistics.median(r[1] for r in converts['library'])
    print(f'  our writer\'s share of convert: {(ours - null) / ours:.0%} of the wall time '
          f'({(ours - null) * 1e3:.0f} ms), {(ours_cpu - null_cpu) / ours_cpu:.0%} of the CPU '
          f'time ({(ours_cpu - null_cpu) * 1e3:.0f} ms)')
    print(f'  the library\'s share: {(library - null) / library:.0%} of the wall time '
          f'({(library - null) * 1e3:.0f} ms), {(library_cpu - null_cpu) / library_cpu:.0%} '
          f'of the CPU time ({(library_cpu - null_cpu) * 1e3:.0f} ms): the writer costs '
          f'{(library - null) / (ours - null):.1f}x wall, '
          f'{(library_cpu - null_cpu) / (ours_cpu - null_cpu):.1f}x CPU')


if __name__ == '__main__':
    if len(sys.argv) > 2 and sys.argv[1] == '--convert-with':
        kind = sys.argv[2]
        rest = sys.argv[3:]
        convert_driver(kind, rest[1:] if rest[:1] == ['--'] else rest)
    else:
        main()
