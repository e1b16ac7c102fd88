"""The take, described for ``mpi08/take_info``, the MCAP metadata and ``mpi08 info``.

One function serves ``mpi08/take_info`` (JSON) and the MCAP ``mpi08`` metadata record
(the same keys, values as strings); others give the facts ``mpi08 info`` prints
(:func:`take_summary`, :func:`geometry_summary`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from typing import Any

from mpi08_ros import __version__
from mpi08_ros.dataset import SourceFile, Take
from mpi08_ros.geometry import ConsistencyReport
from mpi08_ros.messages import names
from mpi08_ros.messages.stamps import STAMP_RULE


def describe_take(take: Take, frames: names.FrameIds, *, first_frame: int, last_frame: int,
                  origin_ns: int, imu_tf: bool,
                  resolve: Callable[[str], str] = names.absolute) -> dict[str, Any]:
    """What a subscriber or a reader of the file needs to interpret the stream.

    Args:
        take: the take.
        frames: the stream's frame ids.
        first_frame: the first frame of the played (converted) inclusive range.
        last_frame: the last frame of the played (converted) inclusive range.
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


def take_summary(take: Take, frames: names.FrameIds) -> dict[str, Any]:
    """The take's facts as a JSON-ready dict (``mpi08 info --json``).

    ``frames`` are the stream's frame ids. Lengths are in metres where a key says ``_m``.
    """
    width, height = take.image_size()
    files = take.files
    return {
        'take': take.take_id,
        'actor': files.actor, 'sequence': files.sequence, 'take_number': files.take,
        'frames': take.num_frames,
        'fps': take.fps,
        'duration_s': take.num_frames / take.fps,
        'views': list(take.views),
        'image_size': [width, height],
        'orientations': take.orientation_variant,
        'sensors': [{'name': name, 'label': label, 'joint_id': int(joint),
                     'topic': names.absolute(names.imu_topic(name)), 'frame_id': frames.imu(name)}
                    for name, joint, label in zip(take.sensors.names, take.sensors.joint_ids,
                                                  take.sensors.body_parts)],
        'mesh': {'vertices': take.mesh.num_vertices, 'faces': take.mesh.num_faces,
                 'joints': take.mesh.num_joints,
                 'skinning_weights': take.mesh.num_skinning_weights,
                 'face_index_base': take.mesh.face_index_base,
                 'height_m': take.mesh.height() * take.length_unit.scale},
        'length_unit': {'unit': take.length_unit.unit, 'reason': take.length_unit.reason},
        'up_axis': take.world.up_axis,
        'world_frame': frames.world,
        'calibration': {f'{view:02d}': {
            'p_relative_error': take.cameras[view].p_error,
            'rotation_orthonormality_error': take.cameras[view].orthonormality_error,
            'rotation_correction': take.cameras[view].rotation_correction,
            'centre_m': take.world.points(take.cameras[view].centre).tolist(),
            'frame_id': frames.camera(view)} for view in take.views},
        'rle': {f'{view:02d}': {'layout': take.silhouettes[view].layout,
                                'order': take.silhouettes[view].order}
                for view in take.views},
        'rle_order': _rle_order(take),
        'files': {
            'root': str(files.root),
            'mesh': str(files.mesh),
            'sensors': {variant: str(path) for variant, path in sorted(files.sensors.items())},
            'projections': {f'{view:02d}': str(path) for view, path in files.projections.items()},
            'silhouettes': {f'{view:02d}': str(path) for view, path in files.silhouettes.items()},
            'skipped_views': {f'{view:02d}': why for view, why in files.skipped_views.items()},
        },
        'warnings': [str(warning) for warning in take.warnings],
    }


def _rle_order(take: Take) -> dict[str, Any]:
    """How the RLE pixel order was chosen (``auto``: both orders' hull IoU)."""
    decision = take.rle_order_decision
    order = take.silhouettes[take.views[0]].order
    if decision is None:
        return {'order': order, 'chosen_by': 'option'}
    return {'order': order, 'chosen_by': 'auto', 'decided': decision.order is not None,
            'iou': decision.iou, 'coverage': decision.coverage, 'frames': decision.frames,
            'reason': decision.reason}


def geometry_summary(report: ConsistencyReport) -> dict[str, Any]:
    """The consistency report (:class:`~mpi08_ros.geometry.ConsistencyReport`) as ``info`` shows it.

    It holds the verdict, frames, voxel size, IoU and mesh projection per view, and warnings.
    """
    return {
        'verdict': report.verdict, 'frames': report.frames,
        'voxel_size_m': report.voxel_size_m, 'iou_mean': report.iou_mean,
        'other_order_iou_mean': report.other_order_iou_mean,
        'views': {f'{v.view:02d}': {'iou': v.iou_mean, 'iou_per_frame': v.iou_per_frame,
                                    'coverage': v.coverage_mean,
                                    'mesh_in_front': v.mesh_in_front,
                                    'mesh_in_image': v.mesh_in_image}
                  for v in report.views},
        'warnings': report.warnings, 'seconds': round(report.seconds, 3),
    }
