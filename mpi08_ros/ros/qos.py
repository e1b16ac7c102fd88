"""The one translation of a topic's :class:`~mpi08_ros.messages.topics.QosSpec` to rclpy."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mpi08_ros.messages.topics import QosSpec, Topic, qos_for, topic_qos


def to_rclpy(spec: QosSpec) -> QoSProfile:
    """The rclpy QoSProfile of a spec (keep last ``depth``)."""
    return QoSProfile(
        depth=spec.depth, history=HistoryPolicy.KEEP_LAST,
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == 'reliable'
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))


def qos_profile(role: str, depth: int) -> QoSProfile:
    """The rclpy QoS a topic of ``role`` is published with (see ``qos_for``)."""
    return to_rclpy(qos_for(role, depth))


def topic_profile(topic: Topic, depth: int) -> QoSProfile:
    """The rclpy QoS ``topic`` is published with (see ``topic_qos``)."""
    return to_rclpy(topic_qos(topic, depth))
