"""A take as an ordered stream of serialised messages: what is published and recorded.

:class:`TakeStream` decides the topics of a take and produces, for the static
topics once and for each frame, the CDR bytes of every message. Everything that
does not depend on the frame (camera infos, headers, markers, poses) is built
once per take; per frame only stamps and quaternions are patched into
templates and masks are decoded straight into the Image message's buffer.
The playback node publishes these bytes and the recorder writes the same bytes,
so what is recorded equals what went on the wire.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Imu
from visualization_msgs.msg import Marker, MarkerArray

from ..dataset import Take
from . import cdr, messages, names
from .stamps import time_msg

try:  # tf2_msgs exists on a real ROS install, not from PyPI
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

#: QoS roles: per-frame data, latched (transient_local, published once), clock.
FRAME, LATCHED, CLOCK = 'frame', 'latched', 'clock'


@dataclass(frozen=True)
class Topic:
    """One topic of the stream.

    Attributes:
        name: relative topic name (``mpi08/...``) or absolute (``/clock``).
        msg_class: the generated message class.
        role: ``frame``, ``latched`` or ``clock`` (decides the QoS).
    """

    name: str
    msg_class: type
    role: str

    @property
    def type_name(self) -> str:
        """``pkg/msg/Type``."""
        module = self.msg_class.__module__.split('.')[0]
        return f'{module}/msg/{self.msg_class.__name__}'


_IMU_ORIENTATION = struct.Struct('<dddd')


def _wire_length(length: int) -> int:
    """Serialised payloads travel padded to a multiple of 4 bytes (see mapping.cdr)."""
    return length + (-length % 4)
_COUNT = struct.Struct('<I')


def tf_available() -> bool:
    """True where tf2_msgs can be imported (a real ROS install)."""
    return TFMessage is not None


class TakeStream:
    """The serialised messages of one take.

    Args:
        take: the opened take (its views and sensors are all streamed).
        world_frame: frame id of world-referenced messages.
        publish_clock: include a ``/clock`` topic (one message before each frame).
        include_tf: write ``/tf_static`` (only possible where tf2_msgs exists).
    """

    def __init__(self, take: Take, *, world_frame: str = names.DEFAULT_WORLD_FRAME,
                 publish_clock: bool = False, include_tf: bool = True) -> None:
        self.take = take
        self.world_frame = world_frame
        self.topics: list[Topic] = []
        self._index: dict[str, int] = {}
        self._scratch: dict[int, bytearray] = {}
        # Quaternions in the ROS world, for the whole take at once: (N, S, 4) w-first.
        self._quaternions = np.ascontiguousarray(take.world.quaternions_wxyz(
            take.sensors.quaternions[:take.num_frames]))

        placeholder = Time(sec=1, nanosec=0)
        self._clock = self._add(names.CLOCK_TOPIC, Clock, CLOCK) if publish_clock else None
        self._imus = []
        for sensor in take.sensors.names:
            topic = self._add(names.imu_topic(sensor), Imu, FRAME)
            template, offsets = cdr.serialize_marked(
                messages.imu_message((1.0, 0.0, 0.0, 0.0), placeholder, names.imu_frame_id(sensor)),
                ['orientation'])
            self._imus.append((topic, bytearray(template), offsets['orientation']))
        self._views = []
        for view in take.views:
            width, height = take.image_size(view)
            info_topic = self._add(names.camera_info_topic(view), CameraInfo, FRAME)
            image_topic = self._add(names.silhouette_topic(view), Image, FRAME)
            frame_id = names.camera_frame_id(view)
            info = cdr.serialize(messages.camera_info_message(
                take.cameras[view], width, height, placeholder, frame_id))
            empty = messages.silhouette_message(np.zeros((0, 0), np.uint8), placeholder, frame_id)
            empty.height, empty.width, empty.step = height, width, width
            image, offsets = cdr.serialize_marked(empty, ['data'])
            prefix = image[:offsets['data']] + _COUNT.pack(width * height)
            self._views.append((view, info_topic, bytearray(info), image_topic, prefix,
                                height, width))
        self._poses = [self._add(names.pose_topic(view), PoseStamped, LATCHED)
                       for view in take.views]
        self._mesh = self._add(names.MESH_TOPIC, Marker, LATCHED)
        self._skeleton = self._add(names.SKELETON_TOPIC, MarkerArray, LATCHED)
        self._tf = (self._add(names.TF_STATIC_TOPIC, TFMessage, LATCHED)
                    if include_tf and TFMessage is not None else None)

    def _add(self, name: str, msg_class: type, role: str) -> int:
        self._index[name] = len(self.topics)
        self.topics.append(Topic(name, msg_class, role))
        return self._index[name]

    def topic_index(self, name: str) -> int:
        """Index into :attr:`topics` of a topic name."""
        return self._index[name]

    @property
    def clock_topic(self) -> int | None:
        """Index of ``/clock``, or None when not streamed."""
        return self._clock

    @property
    def first_frame_topic(self) -> int:
        """The topic whose subscribers ``wait_for_subscribers`` counts: the first
        silhouette topic, or the first IMU topic when there are no views."""
        if self._views:
            return self._views[0][3]
        return self._imus[0][0]

    def static_messages(self, stamp_ns: int) -> list[tuple[int, bytes]]:
        """(topic index, CDR bytes) of the latched topics, stamped ``stamp_ns``."""
        take, stamp = self.take, time_msg(stamp_ns)
        out = []
        for topic, view in zip(self._poses, take.views):
            out.append((topic, cdr.serialize(messages.camera_pose_message(
                take.cameras[view], take.world, stamp, self.world_frame))))
        out.append((self._mesh, cdr.serialize(messages.mesh_marker(
            take.mesh, take.world, stamp, self.world_frame))))
        out.append((self._skeleton, cdr.serialize(messages.skeleton_markers(
            take.mesh, take.world, stamp, self.world_frame))))
        if self._tf is not None:
            transforms = [messages.camera_transform_message(
                take.cameras[view], take.world, stamp, self.world_frame,
                names.camera_frame_id(view)) for view in take.views]
            out.append((self._tf, cdr.serialize(TFMessage(transforms=transforms))))
        return out

    def clock_message(self, stamp_ns: int) -> bytes:
        """CDR bytes of a rosgraph_msgs/Clock at ``stamp_ns``."""
        return cdr.serialize(Clock(clock=time_msg(stamp_ns)))

    def frame_messages(self, index: int, stamp_ns: int) -> list[tuple[int, bytes]]:
        """(topic index, CDR bytes) of every per-frame message of frame ``index``:
        the IMUs in sensor order, then camera_info and silhouette per view.

        Not thread-safe: images are decoded into one reused buffer per topic
        before being copied out (a fresh 1 MB buffer per image costs page faults).
        """
        out: list = []

        def reserve(topic: int, length: int) -> memoryview:
            buffer = self._scratch.get(topic)
            if buffer is None or len(buffer) != length:
                buffer = self._scratch[topic] = bytearray(length)
            out.append((topic, buffer))
            return memoryview(buffer)

        self.write_frame(index, stamp_ns, lambda topic, data: out.append((topic, data)), reserve)
        return [(topic, data if isinstance(data, bytes) else bytes(data)) for topic, data in out]

    def write_frame(self, index: int, stamp_ns: int,
                    write: Callable[[int, bytes], None],
                    reserve: Callable[[int, int], memoryview]) -> None:
        """Emit frame ``index`` in order: small messages through ``write(topic,
        bytes)``, each silhouette into the buffer ``reserve(topic, length)``
        returns (e.g. space in an MCAP chunk), so 1 MB masks are written once."""
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        quaternions = self._quaternions[index]
        for (topic, template, offset), (w, x, y, z) in zip(self._imus, quaternions.tolist()):
            cdr.STAMP.pack_into(template, cdr.STAMP_OFFSET, sec, nanosec)
            _IMU_ORIENTATION.pack_into(template, offset, x, y, z, w)  # (w,x,y,z) -> ROS x,y,z,w
            write(topic, bytes(template))
        for view, info_topic, info, image_topic, prefix, height, width in self._views:
            cdr.STAMP.pack_into(info, cdr.STAMP_OFFSET, sec, nanosec)
            write(info_topic, bytes(info))
            pixels = height * width
            with reserve(image_topic, _wire_length(len(prefix) + pixels)) as buffer:
                buffer[:len(prefix)] = prefix
                cdr.STAMP.pack_into(buffer, cdr.STAMP_OFFSET, sec, nanosec)
                buffer[len(prefix) + pixels:] = bytes(len(buffer) - len(prefix) - pixels)
                mask = np.frombuffer(buffer, dtype=np.uint8, count=pixels,
                                     offset=len(prefix)).reshape(height, width)
                self.take.mask(view, index, out=mask)
                del mask  # release the buffer before the memoryview is released
