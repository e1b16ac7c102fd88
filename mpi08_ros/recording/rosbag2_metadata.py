"""The YAML rosbag2 (Jazzy) keeps beside and inside MCAP files.

* ``offered_qos_profiles`` channel metadata: a YAML list of the publishers'
  QoS, so that ``ros2 bag play`` re-offers transient_local for latched topics.
* The ``rosbag2`` metadata record's ``serialized_metadata``: the bag metadata
  (version 9) without the ``rosbag2_bagfile_information`` wrapper.
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml

from mpi08_ros.messages.topics import QosSpec

BAG_METADATA_VERSION = 9
#: libyaml's emitter where PyYAML was built with it: the same text, much faster than the
#: pure-Python one (figure: bench/README.md).
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def _dump(data) -> str:
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False, default_flow_style=False)


def qos_profiles_yaml(qos: QosSpec) -> str:
    """The ``offered_qos_profiles`` channel metadata string (no trailing newline)."""
    return _dump([qos.as_dict()]).rstrip('\n')


@dataclass(frozen=True)
class TopicRecord:
    """A recorded topic, for the bag metadata."""

    name: str
    type_name: str
    qos: QosSpec
    type_hash: str
    message_count: int


def bag_metadata_yaml(topics: list[TopicRecord], *, start_ns: int, end_ns: int,
                      message_count: int, file_name: str, ros_distro: str = 'jazzy',
                      custom_data: dict[str, str] | None = None) -> str:
    """``serialized_metadata`` of the ``rosbag2`` record (bag metadata version 9)."""
    duration = max(end_ns - start_ns, 0)
    metadata = {
        'version': BAG_METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start_ns},
        'message_count': message_count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': topic.name, 'type': topic.type_name,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': [topic.qos.as_dict()],
                                'type_description_hash': topic.type_hash},
             'message_count': topic.message_count}
            for topic in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start_ns},
                   'duration': {'nanoseconds': duration}, 'message_count': message_count}],
        'custom_data': custom_data or None,
        'ros_distro': ros_distro,
    }
    return _dump(metadata)
