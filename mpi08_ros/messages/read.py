"""What a tracker reads from the stream and what it publishes, as plain arrays.

Pure functions between ROS messages and numpy (no node, no clock):

* ``geometry_msgs/Pose`` of a camera's optical frame in the world (metres) ->
  ``M`` (4, 4) world -> camera, the matrix :mod:`mpi08_ros.geometry` works with.
* ``sensor_msgs/CameraInfo`` -> ``K`` (3, 3) pixels and the image size. Its ``p``
  is ``[K | 0]`` in the camera's own optical frame, so the extrinsics come from
  the pose, never from ``p``.
* ``sensor_msgs/Image`` mono8 -> (H, W) uint8 mask (nonzero = person), no copy.
* ``visualization_msgs/Marker`` points -> (N, 3) metres.
* (N, 3) points -> ``sensor_msgs/PointCloud2`` with fields x, y, z float32 at
  offsets 0, 4, 8 (point_step 12, height 1, little-endian, dense) and back.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header
from visualization_msgs.msg import Marker

from mpi08_ros.errors import Mpi08Error

#: The cloud's point layout: x, y, z float32, little-endian, 12 bytes a point.
POINT_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('z', '<f4')])
POINT_FIELDS = tuple(PointField(name=name, offset=4 * index, datatype=PointField.FLOAT32,
                                count=1) for index, name in enumerate('xyz'))
#: Image encodings read as masks (one byte a pixel).
MASK_ENCODINGS = ('mono8', '8UC1')


class MessageError(Mpi08Error):
    """A received message that cannot be used.

    The cause is a wrong encoding, sizes that disagree or a degenerate pose; the message
    says what is wrong.
    """


def stamp_ns(stamp: Time) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def pose_matrix(pose: Pose) -> np.ndarray:
    """(4, 4) transform a Pose describes: the posed frame's points to its parent's.

    It is ``[R | t]``, metres. The quaternion is normalised.

    Raises:
        MessageError: a non-finite pose or a zero quaternion.
    """
    q = pose.orientation
    xyzw = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
    t = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=np.float64)
    if not (np.all(np.isfinite(xyzw)) and np.all(np.isfinite(t))):
        raise MessageError('the pose is not finite')
    norm = float(np.linalg.norm(xyzw))
    if norm < 1e-6:
        raise MessageError('the pose\'s orientation is a zero quaternion')
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(xyzw / norm).as_matrix()
    T[:3, 3] = t
    return T


def world_to_camera(pose: Pose) -> np.ndarray:
    """(4, 4) world -> camera transform ``M`` from the camera's pose in the world.

    The pose is the optical frame (z forward, x right, y down) in the world frame:
    position ``c`` (metres) and orientation ``R`` (camera -> world). ``M`` is its
    inverse, ``[R^T | -R^T c]``, in metres.

    Raises:
        MessageError: a non-finite pose or a zero quaternion.
    """
    T = pose_matrix(pose)
    R, c = T[:3, :3], T[:3, 3]
    M = np.eye(4)
    M[:3, :3] = R.T
    M[:3, 3] = -R.T @ c
    return M


def intrinsics(info: CameraInfo) -> tuple[np.ndarray, tuple[int, int]]:
    """``K`` (3, 3, pixels) and the image size (width, height) of a CameraInfo.

    Raises:
        MessageError: K is not finite or not of the form [[fx, s, cx], [0, fy, cy],
            [0, 0, 1]] with fx, fy > 0, or the size is zero.
    """
    K = np.asarray(info.k, dtype=np.float64).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or \
            not np.array_equal(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0:
        raise MessageError(f'camera_info k is not a pinhole camera matrix: {K.tolist()}')
    if info.width <= 0 or info.height <= 0:
        raise MessageError(f'camera_info size is {info.width}x{info.height}')
    return K, (int(info.width), int(info.height))


def mask(image: Image) -> np.ndarray:
    """(H, W) uint8 view of a mono8 Image's pixels (nonzero = person); no copy.

    Raises:
        MessageError: another encoding, or data shorter than ``step * height``.
    """
    if image.encoding not in MASK_ENCODINGS:
        raise MessageError(f'silhouette encoding {image.encoding!r} is not one of '
                           f'{", ".join(MASK_ENCODINGS)}')
    height, width, step = int(image.height), int(image.width), int(image.step)
    data = np.frombuffer(image.data, dtype=np.uint8)
    if step < width or data.size < step * height:
        raise MessageError(f'silhouette of {width}x{height} pixels with step {step} holds '
                           f'{data.size} bytes')
    return data[:step * height].reshape(height, step)[:, :width]


def marker_points(marker: Marker) -> np.ndarray:
    """(N, 3) float64 points of a Marker in its header's frame (metres).

    The marker's pose is applied, an all-zero orientation read as identity (as RViz does).
    """
    points = np.array([(p.x, p.y, p.z) for p in marker.points], dtype=np.float64).reshape(-1, 3)
    q = marker.pose.orientation
    if (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0):
        position = marker.pose.position
        return points + np.array([position.x, position.y, position.z])
    T = pose_matrix(marker.pose)
    return points @ T[:3, :3].T + T[:3, 3]


def point_cloud(points: np.ndarray, stamp: Time, frame_id: str) -> PointCloud2:
    """sensor_msgs/PointCloud2 of (N, 3) points (metres, frame ``frame_id``).

    Its fields are x, y, z float32 at offsets 0, 4, 8, point_step 12, height 1, width N,
    little-endian, dense (no NaN).
    """
    data = np.ascontiguousarray(np.asarray(points).reshape(-1, 3), dtype='<f4')
    count = int(data.shape[0])
    return PointCloud2(header=Header(stamp=stamp, frame_id=frame_id), height=1, width=count,
                       fields=list(POINT_FIELDS), is_bigendian=False,
                       point_step=POINT_DTYPE.itemsize, row_step=POINT_DTYPE.itemsize * count,
                       data=data.tobytes(), is_dense=True)


def cloud_points(cloud: PointCloud2) -> np.ndarray:
    """(N, 3) float32 x, y, z of a PointCloud2 with float32 x, y and z fields.

    The fields may have any offsets and point step, in either byte order.

    Raises:
        MessageError: a missing or non-float32 x, y or z field, or too little data.
    """
    fields = {field.name: field for field in cloud.fields}
    order = '>' if cloud.is_bigendian else '<'
    names, formats, offsets = [], [], []
    for name in 'xyz':
        field = fields.get(name)
        if field is None or field.datatype != PointField.FLOAT32 or field.count != 1:
            raise MessageError(f'the cloud has no float32 {name} field')
        names.append(name)
        formats.append(order + 'f4')
        offsets.append(field.offset)
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                      'itemsize': cloud.point_step})
    count = int(cloud.width) * int(cloud.height)
    data = np.frombuffer(cloud.data, dtype=np.uint8)
    if cloud.height > 1 and cloud.row_step != cloud.point_step * cloud.width:
        rows = data[:cloud.row_step * cloud.height].reshape(cloud.height, cloud.row_step)
        data = np.ascontiguousarray(rows[:, :cloud.point_step * cloud.width]).reshape(-1)
    if data.size < count * cloud.point_step:
        raise MessageError(f'the cloud of {count} points of {cloud.point_step} bytes holds '
                           f'{data.size} bytes')
    records = data[:count * cloud.point_step].view(dtype)
    return np.stack([records[name] for name in names], axis=1).astype(np.float32)
