"""Decoded frames in recycled buffers, published without a copy.

A frame of 8 MPI08 views holds 8 MB of masks. Decoding each mask into a fresh
1 MB buffer and copying it into ``bytes`` for rclpy (as
:meth:`TakeStream.frame_messages` does) costs an allocation, a copy and ~250 page
faults per image: more CPU than decoding it. Here each image is decoded straight
into a buffer of a :class:`DecodedFrame` that is reused once the frame has been published
(and recorded), and :class:`~mpi08_ros.ros.publishers.SerializedPublisher` hands that
buffer to rclpy as it is.
The pool has a fixed number of frames, so the memory of frames in flight (decoded
ahead, being published, waiting for the recorder) is bounded in bytes.
"""

from __future__ import annotations

import threading

from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.nodes.playback.scheduler import PlayItem

#: (topic index, serialised message): bytes, or a frame's recycled bytearray.
Message = tuple[int, 'bytes | bytearray']


class DecodedFrame:
    """One decoded frame: its messages in publish order and the buffers behind them.

    Attributes:
        item: which frame of the play order it is.
        messages: (topic index, CDR bytes) in publish order; images are bytearrays
            owned by the frame, valid until it is released.
        log_time: when publishing began (ns, the node's clock): the recording's log time.
        topics: the topic indices it holds messages of (a frame decoded for its readers
            holds only the topics that had one).
    """

    __slots__ = ('item', 'messages', 'log_time', 'topics', '_buffers', '_users')

    def __init__(self) -> None:
        self.item = PlayItem(0, 0, 0)
        self.messages: list[Message] = []
        self.log_time = 0
        self.topics: set[int] = set()
        self._buffers: dict[int, bytearray] = {}
        self._users = 0


class FramePool:
    """At most ``capacity`` decoded frames; a frame is reused once every user released it.

    Args:
        stream: the take's stream (its :meth:`~TakeStream.write_frame` fills a frame).
        capacity: frames that may exist at once (decoded ahead + publishing + recording).
    """

    def __init__(self, stream: TakeStream, capacity: int) -> None:
        if capacity < 1:
            raise ValueError('capacity must be >= 1')
        self.stream = stream
        self.capacity = capacity
        self._free: list[DecodedFrame] = []
        self._created = 0
        self._available = threading.Condition()

    @property
    def in_use(self) -> int:
        """Frames acquired and not yet released by all their users."""
        with self._available:
            return self._created - len(self._free)

    def decode(self, item: PlayItem, users: int = 1, stop: threading.Event | None = None,
               topics: set[int] | None = None) -> DecodedFrame | None:
        """Frame ``item`` decoded into a free frame, held by ``users`` users until they release it.

        Each user calls :meth:`release`. Waits while all ``capacity`` frames are in use.
        None if ``stop`` was set while waiting. With ``topics``, only those topics'
        messages are made (the others cost nothing; :meth:`complete` adds one later).

        Raises:
            DatasetError: the frame cannot be decoded.
        """
        frame = self._acquire(stop)
        if frame is None:
            return None
        try:
            frame.item = item
            frame.messages = []
            frame.topics = set()
            self._fill(frame, topics)
        except BaseException:
            self.discard(frame)
            raise
        frame._users = users
        return frame

    def complete(self, frame: DecodedFrame, topics: set[int]) -> None:
        """Add the messages of ``topics`` that ``frame`` lacks, after the ones it has.

        For a reader that came after the frame was decoded.

        Raises:
            DatasetError: the frame cannot be decoded.
        """
        missing = topics - frame.topics
        if missing:
            self._fill(frame, missing, clock=False)

    def release(self, frame: DecodedFrame) -> None:
        """One user is done with ``frame`` (published it, or recorded it)."""
        with self._available:
            frame._users -= 1
            if frame._users == 0:
                frame.messages = []
                self._free.append(frame)  # LIFO: the most recently used buffers are warm
                self._available.notify()

    def discard(self, frame: DecodedFrame) -> None:
        """Give back a frame that none of its users will see (never published)."""
        with self._available:
            frame._users = 1
        self.release(frame)

    def _acquire(self, stop: threading.Event | None) -> DecodedFrame | None:
        with self._available:
            while not self._free and self._created >= self.capacity:
                if stop is not None and stop.is_set():
                    return None
                self._available.wait(0.1)
            if self._free:
                return self._free.pop()
            self._created += 1
        return DecodedFrame()

    def _fill(self, frame: DecodedFrame, topics: set[int] | None, clock: bool = True) -> None:
        item = frame.item
        messages = frame.messages
        buffers = frame._buffers
        stream = self.stream
        if clock and stream.clock_topic is not None and (
                topics is None or stream.clock_topic in topics):
            messages.append((stream.clock_topic, stream.clock_message(
                stream.stamp_ns(item.index, item.loop_pass))))
            frame.topics.add(stream.clock_topic)

        def write(topic: int, data: bytes) -> None:
            messages.append((topic, data))
            frame.topics.add(topic)

        def reserve(topic: int, length: int) -> memoryview:
            buffer = buffers.get(topic)
            if buffer is None or len(buffer) != length:
                buffer = buffers[topic] = bytearray(length)
            messages.append((topic, buffer))
            frame.topics.add(topic)
            return memoryview(buffer)

        stream.write_frame(item.index, item.loop_pass, write, reserve, topics=topics)
