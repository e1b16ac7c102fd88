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

import json
import struct
from collections.abc import Callable, Container
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from mpi08_ros.dataset import Take, frame_range
from mpi08_ros.messages import build, cdr, names, png
from mpi08_ros.messages.description import describe_take
from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS, frame_stamp_ns, time_msg
from mpi08_ros.messages.topics import CLOCK, LATCHED, PER_FRAME, Topic
from mpi08_ros.options import StreamOptions

try:  # tf2_msgs exists on a real ROS install, not from PyPI
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None
#: /tf and /tf_static are encoded without tf2_msgs (see cdr.SequenceTemplate), so they
#: are recorded everywhere and published where the class exists.
TF_TYPE = 'tf2_msgs/msg/TFMessage'

#: geometry_msgs/Quaternion on the wire: x, y, z, w as float64.
_QUATERNION = struct.Struct('<dddd')
#: Bytes from the start of geometry_msgs/Transform to its rotation (after translation).
_ROTATION_IN_TRANSFORM = 24

#: write(topic index, bytes) and reserve(topic index, length) -> buffer to fill.
Write = Callable[[int, bytes], None]
Reserve = Callable[[int, int], memoryview]
#: defer(topic index, length, fill): a message whose bytes fill(buffer) writes later,
#: possibly on another thread.
Defer = Callable[[int, int, Callable[[memoryview], None]], None]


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
    image_topic: int | None  # the raw mask (sensor_msgs/Image); None when not streamed
    image: cdr.BlobTemplate
    height: int
    width: int
    png_topic: int | None = None  # the mask as PNG (sensor_msgs/CompressedImage)
    png_template: cdr.TailTemplate | None = None
    encoder: png.Mono8Png | None = None


class TakeStream:
    """The serialised messages of one take, stamped by the one stamp rule.

    Args:
        take: the opened take (its views and sensors are all streamed).
        options: naming and QoS of the topics.
        start_frame, end_frame: the inclusive range played or converted (-1 = last).
        origin_ns: the stamp origin: frame f of pass p is stamped
            ``origin_ns + (p*N + f) / fps`` (see :mod:`.stamps`).
        publish_clock: include a ``/clock`` topic (one message before each frame).
        resolve: relative topic name -> the name subscribers see (for take_info).
        raw_images: include each view's ``silhouette`` topic (sensor_msgs/Image, mono8).
        compressed_images: include each view's ``silhouette/compressed`` topic
            (sensor_msgs/CompressedImage, PNG, as image_transport's ``compressed``
            transport carries it).

    Raises:
        OptionError: a frame range outside the take.
    """

    def __init__(self, take: Take, options: StreamOptions | None = None, *,
                 start_frame: int = 0, end_frame: int = -1,
                 origin_ns: int = DEFAULT_ORIGIN_NS, publish_clock: bool = False,
                 resolve: Callable[[str], str] = names.absolute, raw_images: bool = True,
                 compressed_images: bool = False) -> None:
        self.take = take
        self.raw_images = raw_images
        self.compressed_images = compressed_images
        self.options = options or StreamOptions()
        self.frames = names.FrameIds.of(self.options)
        self.start, self.end = frame_range(take.num_frames, start_frame, end_frame)
        self.origin_ns = origin_ns
        self._resolve = resolve
        self._description: dict[str, Any] | None = None
        self.topics: list[Topic] = []
        self._index: dict[str, int] = {}
        self._scratch: dict[int, bytearray] = {}
        self._masks: dict[int, np.ndarray] = {}  # per view, for a PNG without its raw image
        # (N, S, 4) x, y, z, w in the ROS world, for the whole take at once.
        self._quaternions = np.ascontiguousarray(build.xyzw(take.world.quaternions_wxyz(
            take.sensors.quaternions[:take.num_frames])))

        placeholder = Time(sec=1, nanosec=0)
        self._clock = self._add(names.CLOCK_TOPIC, Clock, CLOCK) if publish_clock else None
        self._imus = [
            _ImuTopic(self._add(names.imu_topic(sensor), Imu, PER_FRAME), cdr.MessageTemplate(
                build.imu_message((1.0, 0.0, 0.0, 0.0), placeholder,
                                     self.frames.imu(sensor)), ['orientation']))
            for sensor in take.sensors.names]
        self._tf = self._add_tf(names.TF_TOPIC, PER_FRAME) if self.options.imu_tf else None
        self._imu_tf = self._imu_transforms(placeholder) if self.options.imu_tf else None
        self._views = [self._view_topics(view, placeholder) for view in take.views]
        self._poses = [self._add(names.pose_topic(view), PoseStamped, LATCHED)
                       for view in take.views]
        self._mesh = self._add(names.MESH_TOPIC, Marker, LATCHED)
        self._skeleton = self._add(names.SKELETON_TOPIC, MarkerArray, LATCHED)
        self._cameras = self._add(names.CAMERAS_TOPIC, MarkerArray, LATCHED)
        self._take_info = self._add(names.TAKE_INFO_TOPIC, String, LATCHED)
        self._tf_static = self._add_tf(names.TF_STATIC_TOPIC, LATCHED)

    def _view_topics(self, view: int, placeholder: Time) -> _ViewTopics:
        width, height = self.take.image_size(view)
        frame_id = self.frames.camera(view)
        info = cdr.MessageTemplate(build.camera_info_message(
            self.take.cameras[view], width, height, placeholder, frame_id))
        empty = build.silhouette_message(np.zeros((0, 0), np.uint8), placeholder, frame_id)
        empty.height, empty.width, empty.step = height, width, width
        info_topic = self._add(names.camera_info_topic(view), CameraInfo, PER_FRAME)
        image_topic = (self._add(names.silhouette_topic(view), Image, PER_FRAME)
                       if self.raw_images else None)
        png_topic = png_template = encoder = None
        if self.compressed_images:
            png_topic = self._add(names.compressed_silhouette_topic(view), CompressedImage,
                                  PER_FRAME)
            png_template = cdr.TailTemplate(build.compressed_silhouette_message(
                b'', placeholder, frame_id), 'data')
            encoder = png.Mono8Png(width, height)
        return _ViewTopics(view=view, info_topic=info_topic, info=info, image_topic=image_topic,
                           image=cdr.BlobTemplate(empty, 'data', height * width), height=height,
                           width=width, png_topic=png_topic, png_template=png_template,
                           encoder=encoder)

    def _imu_transforms(self, placeholder: Time) -> cdr.SequenceTemplate:
        """Transforms world -> each IMU frame, at its joint's rest-pose position (metres)."""
        positions = self.take.world.points(self.take.sensor_positions())
        transforms = [build.transform_message(position, (1.0, 0.0, 0.0, 0.0), placeholder,
                                                 self.frames.world, self.frames.imu(sensor))
                      for position, sensor in zip(positions, self.take.sensors.names)]
        return cdr.SequenceTemplate(transforms, 'transform')

    def _add(self, name: str, msg_class: type, role: str) -> int:
        return self._append(Topic.of(name, msg_class, role))

    def _add_tf(self, name: str, role: str) -> int:
        return self._append(Topic(name, TF_TYPE, role, TFMessage))

    def _append(self, topic: Topic) -> int:
        self._index[topic.name] = len(self.topics)
        self.topics.append(topic)
        return self._index[topic.name]

    def topic_index(self, name: str) -> int:
        """Index into :attr:`topics` of a topic name."""
        return self._index[name]

    @property
    def clock_topic(self) -> int | None:
        """Index of ``/clock``, or None when not streamed."""
        return self._clock

    @property
    def frames_per_pass(self) -> int:
        """N: frames in the played range."""
        return self.end - self.start + 1

    def stamp_ns(self, index: int, loop_pass: int = 0) -> int:
        """The header stamp of frame ``index`` (absolute) in loop pass ``loop_pass``."""
        return frame_stamp_ns(self.origin_ns, index, self.take.fps, loop_pass,
                              self.frames_per_pass)

    def description(self) -> dict[str, Any]:
        """The take_info content (and the MCAP ``mpi08`` record's), computed once.

        Computing it hashes every source file, so later calls return the first result.
        """
        if self._description is None:
            self._description = describe_take(
                self.take, self.frames, first_frame=self.start, last_frame=self.end,
                origin_ns=self.origin_ns, imu_tf=self.options.imu_tf, resolve=self._resolve)
        return self._description

    def static_messages(self) -> list[tuple[int, bytes]]:
        """(topic index, CDR bytes) of the latched topics, stamped like the first frame."""
        take, stamp_ns = self.take, self.stamp_ns(self.start)
        stamp, world_frame = time_msg(stamp_ns), self.frames.world
        out = []
        for topic, view in zip(self._poses, take.views):
            out.append((topic, cdr.serialize(build.camera_pose_message(
                take.cameras[view], take.world, stamp, world_frame))))
        out.append((self._mesh, cdr.serialize(build.mesh_marker(
            take.mesh, take.world, stamp, world_frame))))
        out.append((self._skeleton, cdr.serialize(build.skeleton_markers(
            take.mesh, take.world, stamp, world_frame))))
        sizes = {view: take.image_size(view) for view in take.views}
        out.append((self._cameras, cdr.serialize(build.camera_markers(
            take.cameras, sizes, take.world, stamp, world_frame))))
        out.append((self._take_info, cdr.serialize(build.take_info_message(
            json.dumps(self.description())))))
        transforms = [build.camera_transform_message(
            take.cameras[view], take.world, stamp, world_frame, self.frames.camera(view))
            for view in take.views]
        out.append((self._tf_static, cdr.SequenceTemplate(transforms).to_bytes()))
        return out

    def clock_message(self, stamp_ns: int) -> bytes:
        """CDR bytes of a rosgraph_msgs/Clock at ``stamp_ns``."""
        return cdr.serialize(Clock(clock=time_msg(stamp_ns)))

    def frame_messages(self, index: int, loop_pass: int = 0) -> list[tuple[int, bytes]]:
        """(topic index, CDR bytes) of every per-frame message of frame ``index``, in order.

        The order is the IMUs in sensor order, /tf, then camera_info and silhouette per view.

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

        self.write_frame(index, loop_pass, lambda topic, data: out.append((topic, data)),
                         reserve)
        return [(topic, data if isinstance(data, bytes) else bytes(data)) for topic, data in out]

    def write_frame(self, index: int, loop_pass: int, write: Write, reserve: Reserve, *,
                    defer: Defer | None = None, topics: Container[int] | None = None) -> None:
        """Emit frame ``index`` of pass ``loop_pass`` in order.

        Small messages go through ``write(topic, bytes)``, each silhouette into the buffer
        ``reserve(topic, length)`` returns (e.g. space in an MCAP chunk), so 1 MB masks are
        written once. With ``defer``, each silhouette is handed on as ``defer(topic,
        length, fill)`` instead: ``fill(buffer)`` decodes it into ``buffer`` when called, on
        any thread (it reads only the immutable take and templates), so a writer can
        decode it where it compresses it. With ``topics`` (topic indices), only those
        messages are made: a topic nobody reads costs nothing, its mask is not decoded.
        """
        if topics is not None and not topics:
            return  # nobody reads this frame: nothing to make
        stamp_ns = self.stamp_ns(index, loop_pass)
        quaternions = self._quaternions[index].tolist()
        for imu, quaternion in zip(self._imus, quaternions):
            if topics is not None and imu.topic not in topics:
                continue
            imu.template.set_stamp(stamp_ns)
            imu.template.set('orientation', _QUATERNION, *quaternion)
            write(imu.topic, imu.template.to_bytes())
        if self._imu_tf is not None and self._tf is not None and (
                topics is None or self._tf in topics):
            self._imu_tf.set_stamp(stamp_ns)
            for k, quaternion in enumerate(quaternions):
                self._imu_tf.set(k, _QUATERNION, *quaternion, skip=_ROTATION_IN_TRANSFORM)
            write(self._tf, self._imu_tf.to_bytes())
        for view in self._views:
            if topics is None or view.info_topic in topics:
                view.info.set_stamp(stamp_ns)
                write(view.info_topic, view.info.to_bytes())
            raw = view.image_topic is not None and (topics is None or view.image_topic in topics)
            compressed = view.png_topic is not None and (topics is None or
                                                         view.png_topic in topics)
            if raw and defer is not None and not compressed:
                assert view.image_topic is not None
                defer(view.image_topic, view.image.size, self._image_fill(view, index, stamp_ns))
            elif raw:
                assert view.image_topic is not None
                with reserve(view.image_topic, view.image.size) as buffer:
                    pixels = view.image.fill(buffer, stamp_ns)
                    mask = pixels.reshape(view.height, view.width)
                    self.take.mask(view.view, index, out=mask)
                    if compressed:
                        self._write_png(write, view, mask, stamp_ns)
                    del pixels, mask  # release the buffer before the memoryview is released
            elif compressed:  # the PNG alone: decode into a scratch mask
                self._write_png(write, view, self.take.mask(view.view, index, out=self._mask(
                    view)), stamp_ns)

    def _mask(self, view: _ViewTopics) -> np.ndarray:
        buffer = self._masks.get(view.view)
        if buffer is None:
            buffer = self._masks[view.view] = np.empty((view.height, view.width), np.uint8)
        return buffer

    def _write_png(self, write: Write, view: _ViewTopics, mask: np.ndarray,
                   stamp_ns: int) -> None:
        assert view.png_topic is not None and view.png_template is not None
        assert view.encoder is not None
        write(view.png_topic, view.png_template.to_bytes(stamp_ns, view.encoder.encode(mask)))

    def _image_fill(self, view: _ViewTopics, index: int,
                    stamp_ns: int) -> Callable[[memoryview], None]:
        return lambda buffer: self._fill_image(buffer, view, index, stamp_ns)

    def _fill_image(self, buffer: memoryview, view: _ViewTopics, index: int,
                    stamp_ns: int) -> None:
        """The Image message of one view and frame, its mask decoded in place."""
        pixels = view.image.fill(buffer, stamp_ns)
        self.take.mask(view.view, index, out=pixels.reshape(view.height, view.width))
        del pixels  # release the buffer before the memoryview is released
