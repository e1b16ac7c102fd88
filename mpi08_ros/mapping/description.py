"""The take, described for subscribers and files: one function for ``mpi08/take_info``
(JSON) and the MCAP ``mpi08`` metadata record (the same keys, values as strings)."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from typing import Any

from .. import __version__
from ..dataset import SourceFile, Take
from . import names
from .stamps import STAMP_RULE


def describe_take(take: Take, frames: names.FrameIds, *, first_frame: int, last_frame: int,
                  origin_ns: int, imu_tf: bool,
                  resolve: Callable[[str], str] = names.absolute) -> dict[str, Any]:
    """What a subscriber or a reader of the file needs to interpret the stream.

    Args:
        take: the take.
        frames: the stream's frame ids.
        first_frame, last_frame: the played (converted) inclusive range.
        origin_ns: the stamp origin of the stamp rule.
        imu_tf: whether ``/tf`` carries the IMU frames.
        resolve: relative topic name -> the name subscribers see.
    """
    files = file_entries(take.source_files())
    return {
        'take': take.take_id, 'actor': take.files.actor, 'sequence': take.files.sequence,
        'take_number': take.files.take, 'fps': take.fps,
        'frames': last_frame - first_frame + 1, 'take_frames': take.num_frames,
        'first_frame': first_frame, 'last_frame': last_frame,
        'stamp_origin_ns': origin_ns, 'stamp_rule': STAMP_RULE,
        'up_axis': take.world.up_axis, 'length_unit': take.length_unit.unit,
        'length_unit_reason': take.length_unit.reason,
        'orientations': take.orientation_variant,
        'frame_prefix': frames.prefix, 'world_frame': frames.world, 'imu_tf': imu_tf,
        'views': [{'view': view, 'frame_id': frames.camera(view),
                   'camera_info_topic': resolve(names.camera_info_topic(view)),
                   'silhouette_topic': resolve(names.silhouette_topic(view)),
                   'pose_topic': resolve(names.pose_topic(view)),
                   'rle_layout': take.silhouettes[view].layout,
                   'rle_order': take.silhouettes[view].order} for view in take.views],
        'sensors': [{'name': name, 'label': label, 'joint_id': int(joint),
                     'topic': resolve(names.imu_topic(name)), 'frame_id': frames.imu(name)}
                    for name, label, joint in zip(take.sensors.names, take.sensors.body_parts,
                                                  take.sensors.joint_ids)],
        'files': files,
        'writer': f'mpi08_ros {__version__}',
    }


def file_entries(files: Iterable[SourceFile]) -> list[dict[str, Any]]:
    """The ``files`` entry of a description: role, file name, size and sha256 of each."""
    return [{'role': f.role, 'name': f.path.name, 'size': f.size, 'sha256': f.sha256}
            for f in files]


def as_metadata(description: dict[str, Any]) -> dict[str, str]:
    """The description as an MCAP metadata record: strings as they are, the rest JSON."""
    return {key: value if isinstance(value, str) else json.dumps(value)
            for key, value in description.items()}
