"""Pure functions from dataset objects to ROS 2 messages; the stamp is passed in.

Conventions, loud where they change:

* IMU quaternions are stored (w, x, y, z); ROS wants (x, y, z, w).
* CameraInfo ``p`` is ``[K | 0]``: P in the camera's own optical frame, as ROS
  defines it for a monocular camera; the extrinsics go to the pose / tf.
* Geometry is in metres in the world frame chosen by :class:`WorldConvention`.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, TransformStamped, Vector3
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu
from std_msgs.msg import ColorRGBA, Header, String
from visualization_msgs.msg import Marker, MarkerArray

from mpi08_ros.dataset import Camera, Mesh, WorldConvention
from mpi08_ros.dataset.world import matrix_to_quaternion_wxyz
from mpi08_ros.messages.png import MONO8_PNG_FORMAT

MESH_COLOR = (0.85, 0.65, 0.5, 1.0)
CAMERA_COLOR = (0.2, 0.8, 0.3, 1.0)
#: Depth of the drawn camera frustums and height of their labels, metres.
FRUSTUM_DEPTH_M = 0.5
LABEL_HEIGHT_M = 0.12
FRUSTUM_WIDTH_M = 0.01
BONE_COLOR = (0.1, 0.4, 0.9, 1.0)
JOINT_COLOR = (0.95, 0.2, 0.2, 1.0)
#: Line width of skeleton bones and diameter of joint spheres, metres.
BONE_WIDTH_M = 0.015
JOINT_DIAMETER_M = 0.04


def _header(stamp: Time, frame_id: str) -> Header:
    return Header(stamp=stamp, frame_id=frame_id)


def xyzw(q_wxyz: np.ndarray | tuple | list) -> np.ndarray:
    """(..., 4) quaternions stored (w, x, y, z), as MPI08 does, in ROS order (x, y, z, w)."""
    return np.asarray(q_wxyz, dtype=np.float64)[..., [1, 2, 3, 0]]


def ros_quaternion(q_wxyz) -> Quaternion:
    """geometry_msgs/Quaternion from a (w, x, y, z) array."""
    x, y, z, w = xyzw(q_wxyz).tolist()
    return Quaternion(x=x, y=y, z=z, w=w)


def imu_message(q_wxyz, stamp: Time, frame_id: str) -> Imu:
    """sensor_msgs/Imu carrying an orientation only.

    Angular velocity and linear acceleration are not provided: element 0 of
    their covariances is -1 (sensor_msgs/Imu convention). The orientation
    covariance is all zeros ("unknown").
    """
    msg = Imu(header=_header(stamp, frame_id), orientation=ros_quaternion(q_wxyz))
    msg.angular_velocity_covariance[0] = -1.0
    msg.linear_acceleration_covariance[0] = -1.0
    return msg


def camera_info_message(camera: Camera, width: int, height: int, stamp: Time,
                        frame_id: str) -> CameraInfo:
    """sensor_msgs/CameraInfo: k = K, p = [K | 0], r = I, d = 5 zeros (plumb_bob)."""
    msg = CameraInfo(header=_header(stamp, frame_id), width=int(width), height=int(height),
                     distortion_model='plumb_bob')
    msg.d = [0.0] * 5
    msg.k = camera.K.reshape(-1).tolist()
    msg.r = np.eye(3).reshape(-1).tolist()
    msg.p = np.hstack([camera.K, np.zeros((3, 1))]).reshape(-1).tolist()
    return msg


def silhouette_message(mask: np.ndarray, stamp: Time, frame_id: str) -> Image:
    """sensor_msgs/Image mono8 from an (H, W) uint8 mask (255 = person)."""
    mask = np.ascontiguousarray(mask, dtype=np.uint8)
    height, width = mask.shape
    return Image(header=_header(stamp, frame_id), height=height, width=width,
                 encoding='mono8', is_bigendian=0, step=width, data=mask.tobytes())


def compressed_silhouette_message(png_file: bytes, stamp: Time,
                                  frame_id: str) -> CompressedImage:
    """sensor_msgs/CompressedImage of a mask as PNG (``png_file``: the encoded file's bytes).

    The message is the one image_transport's compressed transport would publish: its
    ``format`` is :data:`~mpi08_ros.messages.png.MONO8_PNG_FORMAT`.
    """
    return CompressedImage(header=_header(stamp, frame_id), format=MONO8_PNG_FORMAT,
                           data=png_file)


def camera_pose(camera: Camera, world: WorldConvention) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,) metres, orientation (w, x, y, z)) of the optical frame in the world."""
    position = world.points(camera.centre)
    rotation = world.orientation_matrix(camera.rotation_camera_to_world)
    return position, matrix_to_quaternion_wxyz(rotation)


def _pose(position, q_wxyz) -> Pose:
    x, y, z = (float(c) for c in position)
    return Pose(position=Point(x=x, y=y, z=z), orientation=ros_quaternion(q_wxyz))


def camera_pose_message(camera: Camera, world: WorldConvention, stamp: Time,
                        world_frame: str) -> PoseStamped:
    """geometry_msgs/PoseStamped: the camera's optical frame in the world, metres."""
    return PoseStamped(header=_header(stamp, world_frame), pose=_pose(*camera_pose(camera, world)))


def transform_message(position, q_wxyz, stamp: Time, parent: str,
                      child: str) -> TransformStamped:
    """geometry_msgs/TransformStamped from frame ``parent`` to frame ``child``.

    It holds the child's origin (``position``, metres) and orientation (``q_wxyz``:
    w, x, y, z) in the parent frame.
    """
    msg = TransformStamped(header=_header(stamp, parent), child_frame_id=child)
    x, y, z = (float(c) for c in position)
    msg.transform.translation = Vector3(x=x, y=y, z=z)
    msg.transform.rotation = ros_quaternion(q_wxyz)
    return msg


def camera_transform_message(camera: Camera, world: WorldConvention, stamp: Time,
                             world_frame: str, camera_frame: str) -> TransformStamped:
    """geometry_msgs/TransformStamped world -> the camera's optical frame (/tf_static)."""
    return transform_message(*camera_pose(camera, world), stamp, world_frame, camera_frame)


def frustum_corners(camera: Camera, width: int, height: int, world: WorldConvention,
                    depth_m: float = FRUSTUM_DEPTH_M) -> np.ndarray:
    """The image's corners at ``depth_m`` along the optical axis, as (4, 3) world points (metres).

    The corners are the outer edges of the corner pixels, clockwise from top-left.
    """
    pixels = np.array([[-0.5, -0.5, 1.0], [width - 0.5, -0.5, 1.0],
                       [width - 0.5, height - 0.5, 1.0], [-0.5, height - 0.5, 1.0]])
    rays = np.linalg.solve(camera.K, pixels.T).T  # optical frame, z = 1
    in_world = (rays * depth_m) @ world.orientation_matrix(camera.rotation_camera_to_world).T
    return world.points(camera.centre) + in_world


def camera_markers(cameras: dict[int, Camera], sizes: dict[int, tuple[int, int]],
                   world: WorldConvention, stamp: Time, world_frame: str) -> MarkerArray:
    """visualization_msgs/MarkerArray of the camera rig in the world frame (no TF needed).

    Per camera, a LINE_LIST frustum (ns ``mpi08_cameras/frustum``, id = view; apex at the
    camera centre, 0.5 m deep) and a TEXT_VIEW_FACING label ``cam<NN>`` at the centre
    (ns ``mpi08_cameras/label``).
    """
    markers = []
    for view, camera in sorted(cameras.items()):
        apex = world.points(camera.centre)
        corners = frustum_corners(camera, *sizes[view], world)
        lines = []
        for k in range(4):
            lines += [apex, corners[k], corners[k], corners[(k + 1) % 4]]
        frustum = Marker(header=_header(stamp, world_frame), ns='mpi08_cameras/frustum',
                         id=view, type=Marker.LINE_LIST, action=Marker.ADD,
                         color=_color(CAMERA_COLOR))
        frustum.pose.orientation.w = 1.0
        frustum.scale = Vector3(x=FRUSTUM_WIDTH_M, y=0.0, z=0.0)
        frustum.points = _points(np.array(lines))
        label = Marker(header=_header(stamp, world_frame), ns='mpi08_cameras/label', id=view,
                       type=Marker.TEXT_VIEW_FACING, action=Marker.ADD,
                       color=_color(CAMERA_COLOR), text=f'cam{view:02d}')
        x, y, z = (float(c) for c in apex)
        label.pose.position = Point(x=x, y=y, z=z)
        label.pose.orientation.w = 1.0
        label.scale = Vector3(x=0.0, y=0.0, z=LABEL_HEIGHT_M)
        markers += [frustum, label]
    return MarkerArray(markers=markers)


def take_info_message(description: str) -> String:
    """std_msgs/String carrying the take's description (JSON)."""
    return String(data=description)


def _color(rgba) -> ColorRGBA:
    r, g, b, a = rgba
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _points(array: np.ndarray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(array, dtype=np.float64).tolist()]


def mesh_marker(mesh: Mesh, world: WorldConvention, stamp: Time, world_frame: str) -> Marker:
    """visualization_msgs/Marker TRIANGLE_LIST: three points per face, file order, metres."""
    corners = world.points(mesh.vertices)[mesh.faces.reshape(-1)]
    msg = Marker(header=_header(stamp, world_frame), ns='mpi08_mesh', id=0,
                 type=Marker.TRIANGLE_LIST, action=Marker.ADD, color=_color(MESH_COLOR))
    msg.pose.orientation.w = 1.0
    msg.scale = Vector3(x=1.0, y=1.0, z=1.0)
    msg.points = _points(corners)
    return msg


def skeleton_markers(mesh: Mesh, world: WorldConvention, stamp: Time,
                     world_frame: str) -> MarkerArray:
    """visualization_msgs/MarkerArray of the skeleton in the world frame (metres).

    A LINE_LIST of parent-child bones (id 0) and a SPHERE_LIST of joints (id 1). Bones to
    the unlisted root are not drawn: the root's position is not in the file.
    """
    joints = world.points(mesh.joint_positions)
    bones = Marker(header=_header(stamp, world_frame), ns='mpi08_skeleton', id=0,
                   type=Marker.LINE_LIST, action=Marker.ADD, color=_color(BONE_COLOR))
    bones.pose.orientation.w = 1.0
    bones.scale = Vector3(x=BONE_WIDTH_M, y=0.0, z=0.0)
    pairs = mesh.bones()
    bones.points = _points(joints[[k for pair in pairs for k in pair]] if pairs
                           else np.zeros((0, 3)))
    spheres = Marker(header=_header(stamp, world_frame), ns='mpi08_skeleton', id=1,
                     type=Marker.SPHERE_LIST, action=Marker.ADD, color=_color(JOINT_COLOR))
    spheres.pose.orientation.w = 1.0
    spheres.scale = Vector3(x=JOINT_DIAMETER_M, y=JOINT_DIAMETER_M, z=JOINT_DIAMETER_M)
    spheres.points = _points(joints)
    return MarkerArray(markers=[bones, spheres])
