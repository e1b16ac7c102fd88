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
        InputError: not a readable MCAP file, or a topic asked for that it does not hold.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from mpi08_ros.messages.read import MessageError, cloud_points, marker_points

    path = Path(path)
    recording = TrackerRecording(path)
    wanted_poses = {_absolute(t): t for t in pose_topics if t}
    cloud = _absolute(cloud_topic) if cloud_topic else None
    mesh = _absolute(mesh_topic) if mesh_topic else None
    try:
        with open(path, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is None:
                raise InputError(path, 'not a finished MCAP file (no summary section)')
            topics = {channel.topic for channel in summary.channels.values()}
            recording.topics = tuple(sorted(topics))
            for topic in [*wanted_poses, cloud, mesh]:
                if topic is not None and topic not in topics:
                    raise InputError(path, f'has no topic {topic} (its topics: '
                                           f'{", ".join(sorted(topics))})')
            wanted = [t for t in (*TF_TOPICS, names.absolute(names.TAKE_INFO_TOPIC),
                                  *wanted_poses, cloud, mesh) if t is not None and t in topics]
            for _, channel, _, msg in reader.iter_decoded_messages(topics=wanted):
                topic = channel.topic
                if topic in TF_TOPICS:
                    recording.transforms += [
                        Orientation(_stamp(t.header), t.header.frame_id, t.child_frame_id,
                                    _xyzw(t.transform.rotation)) for t in msg.transforms]
                elif topic == names.absolute(names.TAKE_INFO_TOPIC):
                    recording.take_info = json.loads(msg.data)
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
    except (McapError, OSError, ValueError, KeyError, MessageError) as exc:
        raise InputError(path, f'cannot be read as an MCAP recording: {exc}') from None
    return recording
