"""A tracker's recording, read for scoring.

Its ``/tf``, pose, cloud and mesh topics and the stream's ``mpi08/take_info``, from an MCAP
file (e.g. ``ros2 bag record -s mcap /tf /mpi08/take_info /tracker/cloud``).

Messages are decoded with the definitions the file carries (``mcap_ros2``), so reading
``/tf`` needs no ``tf2_msgs``. Stamps are integer nanoseconds; orientations x, y, z, w;
positions metres, in the frames the messages name.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mpi08_ros.errors import InputError
from mpi08_ros.messages import names

TF_TOPICS = (names.TF_TOPIC, names.TF_STATIC_TOPIC)
#: The largest chunk read, decompressed (bytes): rosbag2 and the mcap CLI write chunks of a
#: few MB.
MAX_CHUNK_BYTES = 1 << 30
#: What the stream's take_info must say for its stamps to be read.
TAKE_INFO_KEYS = ('take', 'stamp_origin_ns', 'first_frame', 'last_frame')


@dataclass(frozen=True)
class Orientation:
    """One orientation a tracker gave: ``parent`` -> ``child`` at ``stamp_ns``."""

    stamp_ns: int
    parent: str
    child: str
    xyzw: tuple[float, float, float, float]


@dataclass
class TrackerRecording:
    """What a tracker's recording holds for scoring.

    Attributes:
        path: the file.
        take_info: the stream's ``mpi08/take_info`` (parsed JSON), or None.
        transforms: every transform of ``/tf`` and ``/tf_static``.
        poses: topic -> the orientations of its ``geometry_msgs/PoseStamped`` messages
            (``child`` is the topic).
        clouds: (stamp_ns, (P, 3) float32 points, frame_id) of the cloud topic.
        meshes: (stamp_ns, (V, 3) float64 vertices, frame_id) of the mesh topic's
            TRIANGLE_LIST markers (3 vertices a triangle).
        topics: every topic of the file.
    """

    path: Path
    take_info: dict[str, Any] | None = None
    transforms: list[Orientation] = field(default_factory=list)
    poses: dict[str, list[Orientation]] = field(default_factory=dict)
    clouds: list[tuple[int, np.ndarray, str]] = field(default_factory=list)
    meshes: list[tuple[int, np.ndarray, str]] = field(default_factory=list)
    topics: tuple[str, ...] = ()


def _absolute(topic: str) -> str:
    return topic if topic.startswith('/') else names.absolute(topic)


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _take_info_topic(topics: set[str]) -> str | None:
    """The stream's take_info topic: ``/mpi08/take_info``, or one under a namespace."""
    plain = names.absolute(names.TAKE_INFO_TOPIC)
    if plain in topics:
        return plain
    spaced = sorted(t for t in topics if t.endswith(plain))
    return spaced[0] if len(spaced) == 1 else None


def _parse_take_info(path: Path, data: str) -> dict[str, Any]:
    try:
        info = json.loads(data)
    except ValueError:
        info = None
    if not isinstance(info, dict) or any(key not in info for key in TAKE_INFO_KEYS) or not all(
            isinstance(info[key], int) for key in TAKE_INFO_KEYS[1:]):
        raise InputError(path, f'its mpi08/take_info is not the stream\'s description (a JSON '
                               f'object with {", ".join(TAKE_INFO_KEYS)})')
    return info


def _xyzw(q: Any) -> tuple[float, float, float, float]:
    return float(q.x), float(q.y), float(q.z), float(q.w)


def read_tracker_recording(path: Path | str, *, pose_topics: Sequence[str] = (),
                           cloud_topic: str = '', mesh_topic: str = '') -> TrackerRecording:
    """Read what scoring needs from an MCAP file.

    Args:
        path: the MCAP file.
        pose_topics: topics of ``geometry_msgs/PoseStamped`` to read ('' entries ignored).
        cloud_topic: a ``sensor_msgs/PointCloud2`` topic ('' = none).
        mesh_topic: a ``visualization_msgs/Marker`` topic ('' = none).

    Raises:
        InputError: not a readable MCAP file, a topic asked for that it does not hold or
            of another type, a chunk larger than :data:`MAX_CHUNK_BYTES`, or a take_info
            that is not the stream's description.
    """
    from mcap.reader import SeekingReader
    from mcap_ros2.decoder import DecoderFactory

    from mpi08_ros.messages.read import cloud_points, marker_points

    path = Path(path)
    recording = TrackerRecording(path)
    wanted_poses = {_absolute(t): t for t in pose_topics if t}
    cloud = _absolute(cloud_topic) if cloud_topic else None
    mesh = _absolute(mesh_topic) if mesh_topic else None
    try:
        with open(path, 'rb') as stream:
            size = path.stat().st_size
            # No record can be longer than the file; a chunk is decompressed whole, so its
            # declared size is bounded too (an untrusted file never sizes our allocations).
            reader = SeekingReader(stream, decoder_factories=[DecoderFactory()],
                                   record_size_limit=max(size, 1))
            summary = reader.get_summary()
            if summary is None:
                raise InputError(path, 'not a finished MCAP file (no summary section)')
            for chunk in summary.chunk_indexes:
                if chunk.uncompressed_size > MAX_CHUNK_BYTES:
                    raise InputError(path, f'has a chunk of {chunk.uncompressed_size} bytes '
                                           f'decompressed, more than the {MAX_CHUNK_BYTES} '
                                           f'read here')
            schemas = {channel.topic: summary.schemas[channel.schema_id].name
                       if channel.schema_id in summary.schemas else ''
                       for channel in summary.channels.values()}
            topics = set(schemas)
            recording.topics = tuple(sorted(topics))
            for topic in [*wanted_poses, cloud, mesh]:
                if topic is not None and topic not in topics:
                    raise InputError(path, f'has no topic {topic} (its topics: '
                                           f'{", ".join(sorted(topics))})')
            take_info = _take_info_topic(topics)
            wanted = [t for t in (*TF_TOPICS, take_info, *wanted_poses, cloud, mesh)
                      if t is not None and t in topics]
            expected: dict[str | None, str] = {**dict.fromkeys(TF_TOPICS, 'tf2_msgs/msg/TFMessage'),
                        take_info: 'std_msgs/msg/String',
                        **dict.fromkeys(wanted_poses, 'geometry_msgs/msg/PoseStamped'),
                        cloud: 'sensor_msgs/msg/PointCloud2',
                        mesh: 'visualization_msgs/msg/Marker'}
            for topic in wanted:
                if schemas[topic] != expected[topic]:
                    raise InputError(path, f'topic {topic} is {schemas[topic] or "untyped"}, '
                                           f'not {expected[topic]}')
            for _, channel, _, msg in reader.iter_decoded_messages(topics=wanted):
                topic = channel.topic
                if topic in TF_TOPICS:
                    recording.transforms += [
                        Orientation(_stamp(t.header), t.header.frame_id, t.child_frame_id,
                                    _xyzw(t.transform.rotation)) for t in msg.transforms]
                elif topic == take_info:
                    recording.take_info = _parse_take_info(path, msg.data)
                elif topic in wanted_poses:
                    recording.poses.setdefault(topic, []).append(Orientation(
                        _stamp(msg.header), msg.header.frame_id, topic,
                        _xyzw(msg.pose.orientation)))
                elif topic == cloud:
                    recording.clouds.append((_stamp(msg.header), cloud_points(msg),
                                             msg.header.frame_id))
                elif topic == mesh:
                    recording.meshes.append((_stamp(msg.header), marker_points(msg),
                                             msg.header.frame_id))
    except InputError:
        raise
    except Exception as exc:  # what a corrupt file makes the decoders raise
        # The mcap and CDR decoders raise many types for a damaged file (McapError,
        # zstandard's and lz4's errors, struct.error, RuntimeError, ValueError, ...); the
        # block holds nothing but decoding, so each is the file's fault.
        raise InputError(path, f'cannot be read as an MCAP recording: '
                               f'{type(exc).__name__}: {exc}') from None
    return recording
