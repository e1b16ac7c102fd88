"""The topics of a take's stream, their roles, and the one role-to-QoS table.

Every topic has a role that decides how it is offered: the node publishes with
this QoS and the recorder writes the same QoS into the MCAP file, so that
``ros2 bag play`` re-offers it (transient_local for the latched topics).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Per-frame data (reliable, keep last ``qos_depth``; images at most :data:`IMAGE_DEPTH`).
FRAME = 'frame'
#: Published once, kept for late subscribers (reliable, transient_local, depth 1).
LATCHED = 'latched'
#: ``/clock`` (best effort, depth 1, as rosbag2 publishes it).
CLOCK = 'clock'
ROLES = (FRAME, LATCHED, CLOCK)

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
    """The QoS a topic of ``role`` and type ``type_name`` is published with (and
    re-offered by ros2 bag play); ``depth`` is the per-frame topics' history depth
    (``qos_depth``), capped at :data:`IMAGE_DEPTH` for images."""
    if role == FRAME:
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
