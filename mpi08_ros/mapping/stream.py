"""A take as an ordered stream of serialised messages: what is published and recorded.

:class:`TakeStream` decides the topics of a take and produces, for the static
topics once and for each frame, the CDR bytes of every message. Everything that
does not depend on the frame (camera infos, headers, markers, poses) is built
once per take; per frame only stamps and quaternions are patched into
:class:`~.cdr.MessageTemplate` s and masks are decoded straight into the Image
message's buffer (:class:`~.cdr.BlobTemplate`). The playback node publishes these
bytes and the recorder writes the same bytes, so what is recorded equals what
went on the wire.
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
from ..options import StreamOptions
from . import cdr, messages, names
from .stamps import time_msg
from .topics import CLOCK, FRAME, LATCHED, Topic

try:  # tf2_msgs exists on a real ROS install, not from PyPI
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

#: geometry_msgs/Quaternion on the wire: x, y, z, w as float64.
_QUATERNION = struct.Struct('<dddd')

#: write(topic index, bytes) and reserve(topic index, length) -> buffer to fill.
Write = Callable[[int, bytes], None]
Reserve = Callable[[int, int], memoryview]


def tf_available() -> bool:
    """True where tf2_msgs can be imported (a real ROS install)."""
    return TFMessage is not None


@dataclass(frozen=True)
class _ImuTopic:
    topic: int
    template: cdr.MessageTemplate


@dataclass(frozen=True)
class _ViewTopics:
    view: int
    info_topic: int
    info: cdr.MessageTemplate
    image_topic: int
    image: cdr.BlobTemplate
    height: int
    width: int


class TakeStream:
    """The serialised messages of one take.

    Args:
        take: the opened take (its views and sensors are all streamed).
        options: naming and QoS of the topics.
        publish_clock: include a ``/clock`` topic (one message before each frame).
        include_tf: write ``/tf_static`` (only possible where tf2_msgs exists).
    """

    def __init__(self, take: Take, options: StreamOptions | None = None, *,
                 publish_clock: bool = False, include_tf: bool = True) -> None:
        self.take = take
        self.options = options or StreamOptions()
        self.topics: list[Topic] = []
        self._index: dict[str, int] = {}
        self._scratch: dict[int, bytearray] = {}
        # (N, S, 4) x, y, z, w in the ROS world, for the whole take at once.
        self._quaternions = np.ascontiguousarray(messages.xyzw(take.world.quaternions_wxyz(
            take.sensors.quaternions[:take.num_frames])))

        placeholder = Time(sec=1, nanosec=0)
        self._clock = self._add(names.CLOCK_TOPIC, Clock, CLOCK) if publish_clock else None
        self._imus = [
            _ImuTopic(self._add(names.imu_topic(sensor), Imu, FRAME), cdr.MessageTemplate(
                messages.imu_message((1.0, 0.0, 0.0, 0.0), placeholder,
                                     names.imu_frame_id(sensor)), ['orientation']))
            for sensor in take.sensors.names]
        self._views = [self._view_topics(view, placeholder) for view in take.views]
        self._poses = [self._add(names.pose_topic(view), PoseStamped, LATCHED)
                       for view in take.views]
        self._mesh = self._add(names.MESH_TOPIC, Marker, LATCHED)
        self._skeleton = self._add(names.SKELETON_TOPIC, MarkerArray, LATCHED)
        self._tf = (self._add(names.TF_STATIC_TOPIC, TFMessage, LATCHED)
                    if include_tf and TFMessage is not None else None)

    def _view_topics(self, view: int, placeholder: Time) -> _ViewTopics:
        width, height = self.take.image_size(view)
        frame_id = names.camera_frame_id(view)
        info = cdr.MessageTemplate(messages.camera_info_message(
            self.take.cameras[view], width, height, placeholder, frame_id))
        empty = messages.silhouette_message(np.zeros((0, 0), np.uint8), placeholder, frame_id)
        empty.height, empty.width, empty.step = height, width, width
        return _ViewTopics(
            view=view, info_topic=self._add(names.camera_info_topic(view), CameraInfo, FRAME),
            info=info, image_topic=self._add(names.silhouette_topic(view), Image, FRAME),
            image=cdr.BlobTemplate(empty, 'data', height * width), height=height, width=width)

    def _add(self, name: str, msg_class: type, role: str) -> int:
        self._index[name] = len(self.topics)
        self.topics.append(Topic.of(name, msg_class, role))
        return self._index[name]

    def topic_index(self, name: str) -> int:
        """Index into :attr:`topics` of a topic name."""
        return self._index[name]

    @property
    def clock_topic(self) -> int | None:
        """Index of ``/clock``, or None when not streamed."""
        return self._clock

    def static_messages(self, stamp_ns: int) -> list[tuple[int, bytes]]:
        """(topic index, CDR bytes) of the latched topics, stamped ``stamp_ns``."""
        take, stamp, world_frame = self.take, time_msg(stamp_ns), self.options.world_frame
        out = []
        for topic, view in zip(self._poses, take.views):
            out.append((topic, cdr.serialize(messages.camera_pose_message(
                take.cameras[view], take.world, stamp, world_frame))))
        out.append((self._mesh, cdr.serialize(messages.mesh_marker(
            take.mesh, take.world, stamp, world_frame))))
        out.append((self._skeleton, cdr.serialize(messages.skeleton_markers(
            take.mesh, take.world, stamp, world_frame))))
        if self._tf is not None:
            transforms = [messages.camera_transform_message(
                take.cameras[view], take.world, stamp, world_frame,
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
        out: list[tuple[int, bytes | bytearray]] = []

        def reserve(topic: int, length: int) -> memoryview:
            buffer = self._scratch.get(topic)
            if buffer is None or len(buffer) != length:
                buffer = self._scratch[topic] = bytearray(length)
            out.append((topic, buffer))
            return memoryview(buffer)

        self.write_frame(index, stamp_ns, lambda topic, data: out.append((topic, data)), reserve)
        return [(topic, data if isinstance(data, bytes) else bytes(data)) for topic, data in out]

    def write_frame(self, index: int, stamp_ns: int, write: Write, reserve: Reserve) -> None:
        """Emit frame ``index`` in order: small messages through ``write(topic,
        bytes)``, each silhouette into the buffer ``reserve(topic, length)``
        returns (e.g. space in an MCAP chunk), so 1 MB masks are written once."""
        for imu, quaternion in zip(self._imus, self._quaternions[index].tolist()):
            imu.template.set_stamp(stamp_ns)
            imu.template.set('orientation', _QUATERNION, *quaternion)
            write(imu.topic, imu.template.to_bytes())
        for view in self._views:
            view.info.set_stamp(stamp_ns)
            write(view.info_topic, view.info.to_bytes())
            with reserve(view.image_topic, view.image.size) as buffer:
                pixels = view.image.fill(buffer, stamp_ns)
                self.take.mask(view.view, index, out=pixels.reshape(view.height, view.width))
                del pixels  # release the buffer before the memoryview is released
