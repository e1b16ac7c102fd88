"""Message mapping rules: each ROS field from the dataset, exactly."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from mpi08_ros import open_take
from mpi08_ros.mapping import messages, names, stamps
from mpi08_ros.mapping.stream import TakeStream

STAMP = stamps.time_msg(stamps.DEFAULT_ORIGIN_NS + 25_000_000)


@pytest.fixture(scope='module')
def take(small_dir):
    return open_take(small_dir)


def test_imu_reorders_w_first_to_ros_xyzw():
    msg = messages.imu_message(np.array([0.1, 0.2, 0.3, 0.4]), STAMP, 'imu_neck')
    assert (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w) == (
        0.2, 0.3, 0.4, 0.1)
    assert msg.header.frame_id == 'imu_neck' and msg.header.stamp == STAMP
    assert msg.angular_velocity_covariance[0] == -1 and msg.linear_acceleration_covariance[0] == -1
    assert not np.any(msg.orientation_covariance)


def test_camera_info_from_k(take):
    camera = take.cameras[1]
    msg = messages.camera_info_message(camera, 160, 120, STAMP, 'cam01')
    assert (msg.width, msg.height, msg.distortion_model) == (160, 120, 'plumb_bob')
    np.testing.assert_array_equal(np.reshape(msg.k, (3, 3)), camera.K)
    np.testing.assert_array_equal(np.reshape(msg.p, (3, 4)),
                                  np.hstack([camera.K, np.zeros((3, 1))]))
    np.testing.assert_array_equal(np.reshape(msg.r, (3, 3)), np.eye(3))
    assert list(msg.d) == [0.0] * 5
    assert msg.header.frame_id == 'cam01'


def test_silhouette_image_is_mono8_row_major(take):
    mask = take.mask(0, 7)
    msg = messages.silhouette_message(mask, STAMP, 'cam00')
    assert (msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian) == (
        'mono8', 120, 160, 160, 0)
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), np.uint8).reshape(120, 160), mask)


@pytest.mark.parametrize('up_axis', ['y', 'z'])
def test_camera_pose_is_the_optical_frame_in_the_world_in_metres(small_dir, up_axis):
    take = open_take(small_dir, up_axis=up_axis)
    camera = take.cameras[2]
    msg = messages.camera_pose_message(camera, take.world, STAMP, 'mpi08_world')
    A, b = camera.M[:3, :3], camera.M[:3, 3]
    centre_m = take.world.rotation @ (-np.linalg.solve(A, b) * 0.001)
    p = msg.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], centre_m, atol=1e-9)
    from scipy.spatial.transform import Rotation

    q = msg.pose.orientation
    R = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    np.testing.assert_allclose(R, take.world.rotation @ A.T, atol=1e-9)
    # A world point seen by the camera: projecting with P agrees with the pose + K.
    point = np.array([100.0, 900.0, -50.0])  # mm, dataset world
    pixel = camera.P @ np.append(point, 1.0)
    in_camera = R.T @ (take.world.points(point) - centre_m)
    np.testing.assert_allclose((camera.K @ in_camera)[:2] / in_camera[2], pixel[:2] / pixel[2],
                               atol=1e-6)
    assert msg.header.frame_id == 'mpi08_world'


def test_mesh_marker_has_three_points_per_face_in_file_order_in_metres(take):
    msg = messages.mesh_marker(take.mesh, take.world, STAMP, 'mpi08_world')
    assert msg.type == msg.TRIANGLE_LIST and len(msg.points) == 3 * take.mesh.num_faces
    face = take.mesh.faces[5]
    for k in range(3):
        p = msg.points[15 + k]
        np.testing.assert_allclose([p.x, p.y, p.z], take.mesh.vertices[face[k]] * 0.001)


def test_skeleton_bones_and_joints(take):
    array = messages.skeleton_markers(take.mesh, take.world, STAMP, 'mpi08_world')
    bones, joints = array.markers
    assert bones.type == bones.LINE_LIST and joints.type == joints.SPHERE_LIST
    assert len(joints.points) == take.mesh.num_joints
    assert len(bones.points) == 2 * len(take.mesh.bones())  # bones to the unlisted root skipped
    parent, child = take.mesh.bones()[0]
    np.testing.assert_allclose([bones.points[1].x, bones.points[1].y, bones.points[1].z],
                               take.mesh.joint_positions[child] * 0.001)


def test_stamps_are_exact_integer_nanoseconds():
    origin = stamps.DEFAULT_ORIGIN_NS
    assert [stamps.frame_stamp_ns(origin, i, 10, 40.0) - origin for i in (10, 11, 12)] == [
        0, 25_000_000, 50_000_000]
    # Loop passes continue the time line.
    assert stamps.frame_stamp_ns(origin, 10, 10, 40.0, loop_pass=1, frames_per_pass=30) == \
        origin + 30 * 25_000_000
    assert stamps.frame_stamp_ns(0, 3, 0, 29.97) == round(3 * 1e9 / 29.97)
    t = stamps.time_msg(origin + 25_000_000)
    assert (t.sec, t.nanosec) == (1_275_350_400, 25_000_000)


def test_names():
    assert names.camera_frame_id(3) == 'cam03'
    assert names.silhouette_topic(3) == 'mpi08/cam03/silhouette'
    assert names.camera_info_topic(3) == 'mpi08/cam03/camera_info'
    assert names.absolute(names.imu_topic('neck')) == '/mpi08/imu/neck'
    assert names.absolute('mpi08/mesh', '/robot1') == '/robot1/mpi08/mesh'


def test_stream_frame_messages_equal_the_dataset(take):
    stream = TakeStream(take)
    stamp_ns = stamps.DEFAULT_ORIGIN_NS + 7 * 25_000_000
    decoded = [(stream.topics[i], deserialize_message(data, stream.topics[i].msg_class))
               for i, data in stream.frame_messages(7, stamp_ns)]
    assert [topic.name for topic, _ in decoded] == (
        [names.imu_topic(s) for s in take.sensors.names] +
        [name for v in take.views for name in (names.camera_info_topic(v),
                                               names.silhouette_topic(v))])
    assert {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in decoded} == {
        divmod(stamp_ns, 1_000_000_000)}
    for (_, msg), q in zip(decoded, take.sensors.quaternions[7]):
        assert [msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z] == \
            list(q)
    images = [m for t, m in decoded if t.msg_class.__name__ == 'Image']
    for view, msg in zip(take.views, images):
        np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), np.uint8).reshape(120, 160),
                                      take.mask(view, 7))
    infos = [m for t, m in decoded if t.msg_class.__name__ == 'CameraInfo']
    assert infos[0].header.frame_id == 'cam00' and list(infos[0].k) == list(
        take.cameras[0].K.reshape(-1))


def test_stream_static_messages(take):
    stream = TakeStream(take)
    static = {stream.topics[i].name: deserialize_message(d, stream.topics[i].msg_class)
              for i, d in stream.static_messages(stamps.DEFAULT_ORIGIN_NS)}
    assert set(static) >= {'mpi08/mesh', 'mpi08/skeleton', 'mpi08/cam00/pose'}
    assert all(t.role == 'latched' for t in stream.topics if t.name in static)
    assert len(static['mpi08/mesh'].points) == 3 * take.mesh.num_faces


def test_stream_applies_up_axis_to_imu(small_dir):
    take = open_take(small_dir, up_axis='z')
    stream = TakeStream(take)
    index, data = stream.frame_messages(0, stamps.DEFAULT_ORIGIN_NS)[0]
    msg = deserialize_message(data, stream.topics[index].msg_class)
    expected = take.world.quaternions_wxyz(take.sensors.quaternions[0, 0])
    np.testing.assert_allclose([msg.orientation.w, msg.orientation.x, msg.orientation.y,
                                msg.orientation.z], expected)
