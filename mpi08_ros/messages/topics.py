"""The topics of a take's stream, their roles, and the one role-to-QoS table.

Every topic has a role that decides how it is offered: the node publishes with
this QoS and the recorder writes the same QoS into the MCAP file, so that
``ros2 bag play`` re-offers it (transient_local for the latched topics).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

#: Per-frame data (reliable, keep last ``qos_depth``; images at most :data:`IMAGE_DEPTH`).
PER_FRAME = 'frame'
#: Published once, kept for late subscribers (reliable, transient_local, depth 1).
LATCHED = 'latched'
#: ``/clock`` (best effort, depth 1, as rosbag2 publishes it).
CLOCK = 'clock'
ROLES = (PER_FRAME, LATCHED, CLOCK)

#: Per-frame messages of these types are large (a 1004 x 1004 mask is 1 MB) ...
IMAGE_TYPES = frozenset({'sensor_msgs/msg/Image'})
#: ... so their topics keep at most this many: a publisher's history holds up to depth x
#: message size per topic for a subscriber that has not acknowledged them yet.
IMAGE_DEPTH = 10

#: RMW_DURATION_INFINITE as rosbag2 writes it.
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}


@dataclass(frozen=True)
class QosSpec:
    """The QoS a topic is offered with (the subset rosbag2 records).

    Attributes:
        reliability: ``reliable`` or ``best_effort``.
        durability: ``volatile`` or ``transient_local``.
        depth: history depth (keep last).
        history: ``keep_last``.
    """

    reliability: str
    durability: str
    depth: int
    history: str = 'keep_last'

    def as_dict(self) -> dict:
        """One entry of rosbag2's ``offered_qos_profiles``, in rosbag2's key order."""
        return {
            'history': self.history, 'depth': self.depth, 'reliability': self.reliability,
            'durability': self.durability, 'deadline': dict(_INFINITE),
            'lifespan': dict(_INFINITE), 'liveliness': 'automatic',
            'liveliness_lease_duration': dict(_INFINITE),
            'avoid_ros_namespace_conventions': False,
        }


def qos_for(role: str, depth: int, type_name: str = '') -> QosSpec:
    """The QoS a topic of ``role`` and type ``type_name`` is published with.

    ros2 bag play re-offers the same QoS. ``depth`` is the per-frame topics' history
    depth (``qos_depth``), capped at :data:`IMAGE_DEPTH` for images.
    """
    if role == PER_FRAME:
        return QosSpec('reliable', 'volatile',
                       min(depth, IMAGE_DEPTH) if type_name in IMAGE_TYPES else depth)
    if role == LATCHED:
        return QosSpec('reliable', 'transient_local', 1)
    if role == CLOCK:
        return QosSpec('best_effort', 'volatile', 1)
    raise ValueError(f'unknown topic role {role!r}')


@dataclass(frozen=True)
class Topic:
    """One topic of the stream.

    Attributes:
        name: relative topic name (``mpi08/...``) or absolute (``/clock``).
        type_name: ``pkg/msg/Type``.
        role: one of :data:`ROLES` (decides the QoS).
        msg_class: the generated message class, or None where the type's package
            is not installed (then the topic is recorded but cannot be published).
    """

    name: str
    type_name: str
    role: str
    msg_class: type | None = None

    @classmethod
    def of(cls, name: str, msg_class: type, role: str) -> Topic:
        """A topic of an installed message class."""
        package = msg_class.__module__.split('.')[0]
        return cls(name, f'{package}/msg/{msg_class.__name__}', role, msg_class)


def topic_qos(topic: Topic, depth: int) -> QosSpec:
    """The QoS ``topic`` is published and recorded with (see :func:`qos_for`)."""
    return qos_for(topic.role, depth, topic.type_name)


@dataclass(frozen=True)
class CatalogueEntry:
    """One kind of topic of the stream, as the docs list it.

    Attributes:
        name: the topic name with placeholders (``mpi08/cam<NN>/silhouette``): relative
            names resolve in the node's namespace, absolute ones (``/tf``) do not.
        type_name: ``pkg/msg/Type``.
        role: one of :data:`ROLES` (decides the QoS).
        what: what a message holds, in one sentence.
    """

    name: str
    type_name: str
    role: str
    what: str

    @property
    def pattern(self) -> str:
        """A regular expression a concrete topic name of this entry matches in full."""
        text = re.escape(self.name)
        for placeholder, expression in (('<NN>', r'\d\d'), ('<sensor>', r'[A-Za-z][\w]*')):
            text = text.replace(re.escape(placeholder), expression)
        return text

    @property
    def qos_text(self) -> str:
        """The QoS in words."""
        if self.role == PER_FRAME:
            depth = (f'min(`qos_depth`, {IMAGE_DEPTH})' if self.type_name in IMAGE_TYPES
                     else '`qos_depth`')
            return f'reliable, volatile, keep last {depth}'
        if self.role == LATCHED:
            return 'reliable, transient_local, keep last 1'
        return 'best effort, keep last 1'


#: Every topic the stream can have, in the order the docs list them; test_docs checks that
#: each topic of a real stream is one of these, with this type and role.
CATALOGUE: tuple[CatalogueEntry, ...] = (
    CatalogueEntry('mpi08/imu/<sensor>', 'sensor_msgs/msg/Imu', PER_FRAME,
                   'the sensor\'s orientation, unit norm, in the world frame; '
                   '`*_covariance[0] = -1` for the fields it does not have'),
    CatalogueEntry('/tf', 'tf2_msgs/msg/TFMessage', PER_FRAME,
                   'per frame: world -> each `<prefix>imu_<sensor>` (rotation = that '
                   'frame\'s Imu orientation, translation = the sensor\'s joint in the rest '
                   'pose); with `imu_tf`, live where tf2_msgs imports'),
    CatalogueEntry('mpi08/cam<NN>/camera_info', 'sensor_msgs/msg/CameraInfo', PER_FRAME,
                   'k = K, p = [K|0] (the optical frame\'s own), plumb_bob with 5 zeros, '
                   'every frame'),
    CatalogueEntry('mpi08/cam<NN>/silhouette', 'sensor_msgs/msg/Image', PER_FRAME,
                   'the mask, mono8, 255 = person, in the camera\'s optical frame'),
    CatalogueEntry('mpi08/cam<NN>/silhouette/compressed', 'sensor_msgs/msg/CompressedImage',
                   PER_FRAME, 'the same mask as PNG, format `mono8; png compressed ` (as '
                   'image_transport\'s compressed transport), the same header; made only '
                   'while read or recorded; with `compressed`'),
    CatalogueEntry('mpi08/cam<NN>/pose', 'geometry_msgs/msg/PoseStamped', LATCHED,
                   'the optical frame in the world frame, metres'),
    CatalogueEntry('mpi08/mesh', 'visualization_msgs/msg/Marker', LATCHED,
                   'the rest-pose mesh, TRIANGLE_LIST (3 points per face, file order)'),
    CatalogueEntry('mpi08/skeleton', 'visualization_msgs/msg/MarkerArray', LATCHED,
                   'LINE_LIST of bones, SPHERE_LIST of joints'),
    CatalogueEntry('mpi08/cameras', 'visualization_msgs/msg/MarkerArray', LATCHED,
                   'per camera a LINE_LIST frustum (0.5 m deep) and a `cam<NN>` label'),
    CatalogueEntry('mpi08/take_info', 'std_msgs/msg/String', LATCHED,
                   'JSON describing the take and the stream (the stamp origin among it)'),
    CatalogueEntry('/tf_static', 'tf2_msgs/msg/TFMessage', LATCHED,
                   'world -> each `<prefix>cam<NN>_optical`'),
    CatalogueEntry('/clock', 'rosgraph_msgs/msg/Clock', CLOCK,
                   'dataset time, just before each frame and 10 Hz while paused; with '
                   '`publish_clock`'),
)


def select_topics(names: Sequence[Sequence[str]], include: Sequence[str],
                  exclude: Sequence[str]) -> list[bool]:
    """Which topics a ``topics`` / ``exclude_topics`` selection keeps (one bool per topic).

    The selection works as ``ros2 bag play --topics / --exclude-topics`` do, with glob
    patterns (``fnmatch``: ``*`` also matches ``/``).

    Args:
        names: per topic, the names it may be matched by (its relative name, and as the
            node resolves it: ``mpi08/imu/left_shin`` and ``/mpi08/imu/left_shin``).
        include: patterns; a topic is kept if one matches (empty: every topic).
        exclude: patterns; a kept topic is dropped if one matches.

    Raises:
        OptionError: a pattern that matches no topic (names the option and the pattern).
    """
    from fnmatch import fnmatchcase

    from mpi08_ros.options import EXCLUDE_TOPICS, TOPICS

    def matches(pattern: str, aliases: Sequence[str]) -> bool:
        return any(fnmatchcase(alias, pattern) for alias in aliases)

    for option, patterns in ((TOPICS, include), (EXCLUDE_TOPICS, exclude)):
        for pattern in patterns:
            if not any(matches(pattern, aliases) for aliases in names):
                raise option.error(f'{pattern!r} matches no topic of this stream (its topics: '
                                   f'{", ".join(aliases[0] for aliases in names)})')
    return [(not include or any(matches(p, aliases) for p in include)) and
            not any(matches(p, aliases) for p in exclude) for aliases in names]
