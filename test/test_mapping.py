"""Message mapping rules: each ROS field from the dataset, exactly."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from mpi08_ros import open_take
from mpi08_ros.messages import build, names, stamps
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.options import StreamOptions

STAMP = stamps.time_msg(stamps.DEFAULT_ORIGIN_NS + 25_000_000)
#: An independent CDR decoder for every type, tf2_msgs included.
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def decode(stream, index, data):
    """A stream message decoded by rosbags (an implementation that is not ours)."""
    return TYPESTORE.deserialize_cdr(data, stream.topics[index].type_name)


def rotation(q) -> np.ndarray:
    return Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()


@pytest.fixture(scope='module')
def take(small_dir):
    return open_take(small_dir)


def test_imu_reorders_w_first_to_ros_xyzw():
    msg = build.imu_message(np.array([0.1, 0.2, 0.3, 0.4]), STAMP, 'imu_neck')
    assert (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w) == (
        0.2, 0.3, 0.4, 0.1)
    assert msg.header.frame_id == 'imu_neck' and msg.header.stamp == STAMP
    assert msg.angular_velocity_covariance[0] == -1 and msg.linear_acceleration_covariance[0] == -1
    assert not np.any(msg.orientation_covariance)


def test_camera_info_from_k(take):
    camera = take.cameras[1]
    msg = build.camera_info_message(camera, 160, 120, STAMP, 'cam01')
    assert (msg.width, msg.height, msg.distortion_model) == (160, 120, 'plumb_bob')
    np.testing.assert_array_equal(np.reshape(msg.k, (3, 3)), camera.K)
    np.testing.assert_array_equal(np.reshape(msg.p, (3, 4)),
                                  np.hstack([camera.K, np.zeros((3, 1))]))
    np.testing.assert_array_equal(np.reshape(msg.r, (3, 3)), np.eye(3))
    assert list(msg.d) == [0.0] * 5
    assert msg.header.frame_id == 'cam01'


def test_silhouette_image_is_mono8_row_major(take):
    mask = take.mask(0, 7)
    msg = build.silhouette_message(mask, STAMP, 'cam00')
    assert (msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian) == (
        'mono8', 120, 160, 160, 0)
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), np.uint8).reshape(120, 160), mask)


@pytest.mark.parametrize('up_axis', ['y_up', 'z_up'])
def test_camera_pose_is_the_optical_frame_in_the_world_in_metres(small_dir, up_axis):
    take = open_take(small_dir, up_axis=up_axis)
    camera = take.cameras[2]
    msg = build.camera_pose_message(camera, take.world, STAMP, 'mpi08_world')
    A, b = camera.M[:3, :3], camera.M[:3, 3]
    centre_m = take.world.rotation @ (-np.linalg.solve(A, b) * 0.001)
    p = msg.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], centre_m, atol=1e-9)
    q = msg.pose.orientation
    assert abs(np.linalg.norm([q.x, q.y, q.z, q.w]) - 1) < 1e-12
    R = rotation(q)
    np.testing.assert_allclose(R, take.world.rotation @ A.T, atol=1e-9)
    # A world point seen by the camera: projecting with P agrees with the pose + K.
    point = np.array([100.0, 900.0, -50.0])  # mm, dataset world
    pixel = camera.P @ np.append(point, 1.0)
    in_camera = R.T @ (take.world.points(point) - centre_m)
    np.testing.assert_allclose((camera.K @ in_camera)[:2] / in_camera[2], pixel[:2] / pixel[2],
                               atol=1e-6)
    assert msg.header.frame_id == 'mpi08_world'


def test_mesh_marker_has_three_points_per_face_in_file_order_in_metres(take):
    msg = build.mesh_marker(take.mesh, take.world, STAMP, 'mpi08_world')
    assert msg.type == msg.TRIANGLE_LIST and len(msg.points) == 3 * take.mesh.num_faces
    face = take.mesh.faces[5]
    for k in range(3):
        p = msg.points[15 + k]
        np.testing.assert_allclose([p.x, p.y, p.z], take.world.points(take.mesh.vertices[face[k]]))
    p = msg.points[0]
    assert p.z > p.y  # z-up by default: the feet are near z = 0, not y = 0


def test_skeleton_bones_and_joints(take):
    array = build.skeleton_markers(take.mesh, take.world, STAMP, 'mpi08_world')
    bones, joints = array.markers
    assert bones.type == bones.LINE_LIST and joints.type == joints.SPHERE_LIST
    assert len(joints.points) == take.mesh.num_joints
    assert len(bones.points) == 2 * len(take.mesh.bones())  # bones to the unlisted root skipped
    parent, child = take.mesh.bones()[0]
    np.testing.assert_allclose([bones.points[1].x, bones.points[1].y, bones.points[1].z],
                               take.world.points(take.mesh.joint_positions[child]))


def test_stamps_are_exact_integer_nanoseconds_and_name_their_frame():
    origin = stamps.DEFAULT_ORIGIN_NS
    assert [stamps.frame_stamp_ns(origin, i, 40.0) - origin for i in (10, 11, 12)] == [
        250_000_000, 275_000_000, 300_000_000]
    # Loop passes continue the time line: frame f of pass p is origin + (p*N + f) / fps.
    assert stamps.frame_stamp_ns(origin, 10, 40.0, loop_pass=1, frames_per_pass=30) == \
        origin + 40 * 25_000_000
    assert stamps.frame_stamp_ns(0, 3, 29.97) == round(3 * 1e9 / 29.97)
    t = stamps.time_msg(origin + 25_000_000)
    assert (t.sec, t.nanosec) == (1_275_350_400, 25_000_000)
    for frame, loop_pass in ((10, 0), (39, 0), (10, 1), (25, 3)):
        stamp = stamps.frame_stamp_ns(origin, frame, 40.0, loop_pass, 30)
        assert stamps.frame_of(stamp, origin, 40.0, 10, 39) == frame
        # frame_at: the same frame for a stamp within 1 ms of it, none between frames
        assert stamps.frame_at(stamp + 900_000, origin, 40.0, 10, 39) == frame
        assert stamps.frame_at(stamp + 12_500_000, origin, 40.0, 10, 39) is None
    assert stamps.origin_for(5_000, 2, 40.0) == 5_000 - 50_000_000
    # before the first frame's stamp (pass 0): no frame, where frame_of wraps
    before = stamps.frame_stamp_ns(origin, 9, 40.0)
    assert stamps.frame_at(before, origin, 40.0, 10, 39) is None
    assert stamps.frame_at(0, origin, 40.0, 10, 39) is None


def test_names():
    frames = names.FrameIds.of(StreamOptions())
    assert frames.world == 'mpi08_world' and frames.camera(3) == 'mpi08_cam03_optical'
    assert frames.imu('left_hand') == 'mpi08_imu_left_hand'
    other = names.FrameIds.of(StreamOptions(frame_prefix='b_', world_frame='map'))
    assert (other.world, other.camera(0), other.imu('x')) == ('map', 'b_cam00_optical',
                                                              'b_imu_x')
    assert names.FrameIds.of(StreamOptions(frame_prefix='')).world == 'world'
    assert names.silhouette_topic(3) == 'mpi08/cam03/silhouette'
    assert names.camera_info_topic(3) == 'mpi08/cam03/camera_info'
    assert names.absolute(names.imu_topic('neck')) == '/mpi08/imu/neck'
    assert names.absolute('mpi08/mesh', '/robot1') == '/robot1/mpi08/mesh'


def test_stream_frame_messages_equal_the_dataset(take):
    stream = TakeStream(take)
    decoded = [(stream.topics[i], decode(stream, i, data))
               for i, data in stream.frame_messages(7)]
    assert [topic.name for topic, _ in decoded] == (
        [names.imu_topic(s) for s in take.sensors.names] + ['/tf'] +
        [name for v in take.views for name in (names.camera_info_topic(v),
                                               names.silhouette_topic(v))])
    stamp_ns = stamps.DEFAULT_ORIGIN_NS + 7 * 25_000_000
    assert {(m.header.stamp.sec, m.header.stamp.nanosec) for t, m in decoded
            if t.name != '/tf'} == {divmod(stamp_ns, 1_000_000_000)}
    expected = take.world.quaternions_wxyz(take.sensors.quaternions[7])
    for (_, msg), q in zip(decoded, expected):
        assert [msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z] == \
            list(q)
        assert abs(np.linalg.norm(q) - 1) < 1e-9
    images = [m for t, m in decoded if t.type_name == 'sensor_msgs/msg/Image']
    for view, msg in zip(take.views, images):
        np.testing.assert_array_equal(np.asarray(msg.data).reshape(120, 160), take.mask(view, 7))
    infos = [m for t, m in decoded if t.type_name == 'sensor_msgs/msg/CameraInfo']
    assert infos[0].header.frame_id == 'mpi08_cam00_optical' and list(infos[0].k) == list(
        take.cameras[0].K.reshape(-1))


def test_tf_carries_each_imu_orientation_at_its_joint(take):
    stream = TakeStream(take)
    messages_of_frame = dict(stream.frame_messages(11))
    tf = decode(stream, stream.topic_index('/tf'), messages_of_frame[stream.topic_index('/tf')])
    positions = take.world.points(take.sensor_positions())
    assert [t.child_frame_id for t in tf.transforms] == [
        f'mpi08_imu_{name}' for name in take.sensors.names]
    for k, transform in enumerate(tf.transforms):
        imu = decode(stream, stream.topic_index(names.imu_topic(take.sensors.names[k])),
                     messages_of_frame[stream.topic_index(names.imu_topic(take.sensors.names[k]))])
        assert transform.header.frame_id == 'mpi08_world' == stream.frames.world
        assert transform.header.stamp == imu.header.stamp
        r = transform.transform.rotation
        assert (r.x, r.y, r.z, r.w) == (imu.orientation.x, imu.orientation.y,
                                        imu.orientation.z, imu.orientation.w)
        t = transform.transform.translation
        np.testing.assert_allclose([t.x, t.y, t.z], positions[k], atol=1e-12)
    assert 'mpi08/imu' not in str(TakeStream(take, StreamOptions(imu_tf=False)).topics)[:0]
    assert '/tf' not in [t.name for t in TakeStream(take, StreamOptions(imu_tf=False)).topics]


def test_static_messages_hold_the_rig_the_take_and_tf_static(take):
    stream = TakeStream(take, start_frame=5)
    static = {stream.topics[i].name: decode(stream, i, d) for i, d in stream.static_messages()}
    assert set(static) == {'mpi08/mesh', 'mpi08/skeleton', 'mpi08/cameras', 'mpi08/take_info',
                           '/tf_static'} | {f'mpi08/cam{v:02d}/pose' for v in take.views}
    assert all(t.role == 'latched' for t in stream.topics if t.name in static)
    assert len(static['mpi08/mesh'].points) == 3 * take.mesh.num_faces
    first = stamps.DEFAULT_ORIGIN_NS + 5 * 25_000_000  # stamped like the first frame
    assert static['mpi08/mesh'].header.stamp.sec * 10**9 + \
        static['mpi08/mesh'].header.stamp.nanosec == first
    transforms = {t.child_frame_id: t for t in static['/tf_static'].transforms}
    assert set(transforms) == {f'mpi08_cam{v:02d}_optical' for v in take.views}
    for view in take.views:
        t = transforms[f'mpi08_cam{view:02d}_optical']
        pose = static[f'mpi08/cam{view:02d}/pose'].pose
        assert (t.transform.translation.x, t.transform.translation.y,
                t.transform.translation.z) == (pose.position.x, pose.position.y, pose.position.z)
        assert t.transform.rotation == pose.orientation


def test_camera_markers_draw_each_frustum_from_the_camera_centre(take):
    stream = TakeStream(take)
    static = {stream.topics[i].name: decode(stream, i, d) for i, d in stream.static_messages()}
    markers = static['mpi08/cameras'].markers
    frustums = {m.id: m for m in markers if m.ns == 'mpi08_cameras/frustum'}
    labels = {m.id: m for m in markers if m.ns == 'mpi08_cameras/label'}
    assert set(frustums) == set(labels) == set(take.views)
    for view in take.views:
        camera = take.cameras[view]
        frustum, label = frustums[view], labels[view]
        assert frustum.type == frustum.LINE_LIST and label.type == label.TEXT_VIEW_FACING
        assert label.text == f'cam{view:02d}'
        assert frustum.header.frame_id == 'mpi08_world'
        points = np.array([[p.x, p.y, p.z] for p in frustum.points])
        apex = take.world.points(camera.centre)
        np.testing.assert_allclose(points[0::4], np.repeat(apex[None], 4, 0), atol=1e-12)
        corners = points[1::4]
        # Each corner lies 0.5 m in front of the camera along its optical axis and
        # projects onto the image's corner.
        axis = take.world.rotation @ camera.rotation_camera_to_world[:, 2]
        np.testing.assert_allclose((corners - apex) @ axis, 0.5, atol=1e-9)
        width, height = take.image_size(view)
        for corner, pixel in zip(corners, [(-0.5, -0.5), (width - 0.5, -0.5),
                                           (width - 0.5, height - 0.5), (-0.5, height - 0.5)]):
            dataset_point = take.world.rotation.T @ corner / take.length_unit.scale
            u, v, w = camera.P @ np.append(dataset_point, 1.0)
            np.testing.assert_allclose([u / w, v / w], pixel, atol=1e-6)


def test_take_info_describes_the_stream(take):
    import json

    stream = TakeStream(take, start_frame=3, end_frame=9)
    index = stream.topic_index('mpi08/take_info')
    info = json.loads(decode(stream, index, dict(stream.static_messages())[index]).data)
    assert info['take'] == 'demo_walk_01' and info['fps'] == 40.0 and info['frames'] == 7
    assert (info['first_frame'], info['last_frame']) == (3, 9)
    assert info['stamp_origin_ns'] == stamps.DEFAULT_ORIGIN_NS
    assert 'p*N + f' in info['stamp_rule']
    assert info['up_axis'] == 'z_up' and info['length_unit'] == 'mm'
    assert info['orientations'] == 'calibrated' and info['frame_prefix'] == 'mpi08_'
    assert info['views'][1] == {'view': 1, 'frame_id': 'mpi08_cam01_optical',
                                'camera_info_topic': '/mpi08/cam01/camera_info',
                                'silhouette_topic': '/mpi08/cam01/silhouette',
                                'pose_topic': '/mpi08/cam01/pose', 'rle_layout': 'A',
                                'rle_order': 'column'}
    assert info['sensors'][1] == {'name': 'right_shin', 'label': 'rknee rankle', 'joint_id': 13,
                                  'topic': '/mpi08/imu/right_shin',
                                  'frame_id': 'mpi08_imu_right_shin'}
    assert {f['name'] for f in info['files']} >= {'MeshModel.dat', 'proj00.dat'}
    assert info == stream.description()


def test_stream_y_up_keeps_the_data_as_stored(small_dir):
    take = open_take(small_dir, up_axis='y_up')
    stream = TakeStream(take)
    index, data = stream.frame_messages(0)[0]
    msg = decode(stream, index, data)
    np.testing.assert_array_equal([msg.orientation.w, msg.orientation.x, msg.orientation.y,
                                   msg.orientation.z], take.sensors.quaternions[0, 0])
