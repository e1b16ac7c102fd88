"""The tracker's building blocks without a graph: the exact-time synchroniser, the
newest-frame mailbox, and the message <-> array conversions."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from geometry_msgs.msg import Point, Pose, Quaternion
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from visualization_msgs.msg import Marker

from mpi08_ros import open_take
from mpi08_ros.geometry import project
from mpi08_ros.messages.build import camera_info_message, camera_pose_message, mesh_marker
from mpi08_ros.messages.read import (
    MessageError,
    cloud_points,
    intrinsics,
    marker_points,
    mask,
    point_cloud,
    world_to_camera,
)
from mpi08_ros.messages.stamps import time_msg
from mpi08_ros.ros.sync import ExactTimeSync, Newest

KEYS = ('a', 'b', 'c')


# --- ExactTimeSync --------------------------------------------------------------------

def test_a_stamp_is_emitted_when_every_key_delivered_it_in_any_order():
    sync = ExactTimeSync(KEYS)
    assert sync.add('b', 10, 'b10') is None
    assert sync.add('c', 10, 'c10') is None
    assert sync.add('a', 20, 'a20') is None  # another stamp meanwhile
    out = sync.add('a', 10, 'a10')
    assert out is not None and out.stamp_ns == 10
    assert dict(out.messages) == {'a': 'a10', 'b': 'b10', 'c': 'c10'}
    assert (sync.emitted, sync.dropped, sync.late, sync.pending) == (1, 0, 0, 1)


@pytest.mark.parametrize('lead', [1, 9])
def test_interleaved_in_order_topics_emit_every_stamp_once_in_order(lead):
    sync = ExactTimeSync(KEYS)  # buffers 10 stamps
    rng = np.random.default_rng(lead)
    # Each topic in order, the topics interleaved at random (what DDS delivers), no
    # topic more than `lead` stamps ahead of the slowest.
    queues = {key: [(stamp, f'{key}{stamp}') for stamp in range(0, 500, 5)] for key in KEYS}
    emitted = []
    while any(queues.values()):
        slowest = max(len(q) for q in queues.values())
        key = rng.choice([k for k in KEYS if queues[k] and slowest - len(queues[k]) < lead])
        stamp, message = queues[key].pop(0)
        out = sync.add(key, stamp, message)
        if out is not None:
            emitted.append(out.stamp_ns)
            assert out.messages == {k: f'{k}{out.stamp_ns}' for k in KEYS}
    assert emitted == list(range(0, 500, 5))
    assert (sync.dropped, sync.late, sync.pending) == (0, 0, 0)


def test_a_lost_message_drops_its_stamp_once_a_newer_one_completes():
    sync = ExactTimeSync(KEYS)
    for key in ('a', 'b'):  # c's message of stamp 1 was lost
        sync.add(key, 1, key)
    for key in KEYS[:-1]:
        sync.add(key, 2, key)
    assert sync.add('c', 2, 'c').stamp_ns == 2
    assert (sync.emitted, sync.dropped, sync.pending) == (1, 1, 0)
    assert sync.add('c', 1, 'c') is None  # too late: stamp 1 can never be emitted now
    assert (sync.late, sync.pending) == (1, 0)


def test_the_buffer_is_bounded_by_dropping_the_oldest_stamps():
    sync = ExactTimeSync(KEYS, max_pending=3)
    for stamp in range(10):  # only a ever delivers
        sync.add('a', stamp, stamp)
    assert (sync.pending, sync.dropped) == (3, 7)
    assert sync.add('b', 2, 'old') is None and sync.late == 1  # dropped already
    sync.add('b', 9, 'b')
    assert sync.add('c', 9, 'c').stamp_ns == 9
    assert (sync.dropped, sync.pending) == (9, 0)  # 7 and 8 can never complete


def test_duplicates_are_late_and_the_first_message_is_kept():
    sync = ExactTimeSync(('a', 'b'))
    sync.add('a', 5, 'first')
    assert sync.add('a', 5, 'second') is None and sync.late == 1
    assert sync.add('b', 5, 'b').messages['a'] == 'first'


def test_unknown_keys_and_empty_key_sets_are_wiring_bugs():
    with pytest.raises(KeyError):
        ExactTimeSync(KEYS).add('d', 1, None)
    with pytest.raises(ValueError):
        ExactTimeSync(())
    with pytest.raises(ValueError):
        ExactTimeSync(KEYS, max_pending=0)


# --- Newest ---------------------------------------------------------------------------

def test_newest_hands_the_newest_item_and_counts_the_replaced_ones():
    box: Newest[int] = Newest()
    assert box.put(1) is False
    assert box.put(2) is True and box.put(3) is True
    assert box.take() == 3 and box.replaced == 2
    assert box.take(timeout=0.01) is None
    box.put(4)
    box.close()  # 4 was never taken: skipped
    assert box.replaced == 3 and box.take() is None
    assert box.put(5) is True and box.replaced == 4 and box.take() is None  # closed: dropped


def test_newest_wakes_a_waiting_worker_on_put_and_on_close():
    box: Newest[str] = Newest()
    got = []
    worker = threading.Thread(target=lambda: got.extend([box.take(), box.take()]))
    worker.start()
    box.put('frame')
    while box._item is not None:  # the worker took it
        threading.Event().wait(0.001)
    box.close()
    worker.join(5)
    assert not worker.is_alive() and got == ['frame', None]


def test_a_slow_worker_sees_every_frame_carved_or_skipped_and_always_the_last():
    box: Newest[int] = Newest()
    taken = []

    def work():
        while (item := box.take()) is not None:
            taken.append(item)
            threading.Event().wait(0.002)  # slower than the producer
    worker = threading.Thread(target=work)
    worker.start()
    for item in range(200):
        box.put(item)
    while box._item is not None:
        threading.Event().wait(0.001)
    box.close()
    worker.join(5)
    assert taken == sorted(taken) and taken[-1] == 199
    assert len(taken) + box.replaced == 200 and box.replaced > 0


# --- messages -------------------------------------------------------------------------

@pytest.fixture(scope='module')
def take(small_dir):
    return open_take(small_dir)


def test_the_world_to_camera_transform_from_a_pose_message_projects_as_the_file_does(take):
    stamp = time_msg(0)
    vertices_m = take.world.points(take.mesh.vertices)
    for view in take.views:
        cam = take.cameras[view]
        msg = deserialize_message(serialize_message(camera_pose_message(
            cam, take.world, stamp, 'mpi08_world')), type(camera_pose_message(
                cam, take.world, stamp, 'mpi08_world')))
        M = world_to_camera(msg.pose)
        info = camera_info_message(cam, *take.image_size(view), stamp, 'cam')
        K, size = intrinsics(info)
        assert size == take.image_size(view)
        ours = project(vertices_m, K, M, size)
        # The file's own calibration on the file's (mm, y-up) vertices: the same pixels.
        theirs = project(take.mesh.vertices, cam.K, cam.M, size)
        np.testing.assert_allclose(ours.uv, theirs.uv, atol=1e-6)
        np.testing.assert_allclose(ours.depth, theirs.depth * take.world.scale, rtol=1e-9)


def test_a_degenerate_pose_or_camera_matrix_is_refused():
    with pytest.raises(MessageError, match='zero quaternion'):
        world_to_camera(Pose(orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)))
    with pytest.raises(MessageError, match='not finite'):
        world_to_camera(Pose(position=Point(x=float('nan'))))
    info = CameraInfo(width=4, height=3)
    with pytest.raises(MessageError, match='pinhole'):
        intrinsics(info)  # k all zeros
    info.k = [500.0, 0.0, 2.0, 0.0, 500.0, 1.5, 0.0, 0.0, 1.0]
    assert intrinsics(info)[1] == (4, 3)
    info.width = 0
    with pytest.raises(MessageError, match='size'):
        intrinsics(info)


def test_masks_are_views_of_mono8_images_with_any_step():
    pixels = np.arange(4 * 6, dtype=np.uint8).reshape(4, 6)
    image = Image(height=4, width=5, step=6, encoding='mono8', data=pixels.tobytes())
    np.testing.assert_array_equal(mask(image), pixels[:, :5])
    with pytest.raises(MessageError, match='encoding'):
        mask(Image(height=1, width=1, step=1, encoding='rgb8', data=b'\0'))
    with pytest.raises(MessageError, match='holds 23 bytes'):
        mask(Image(height=4, width=5, step=6, encoding='mono8', data=pixels.tobytes()[:-1]))


def test_mesh_marker_points_are_the_mesh_in_metres(take):
    marker = mesh_marker(take.mesh, take.world, time_msg(0), 'mpi08_world')
    points = marker_points(marker)
    expected = take.world.points(take.mesh.vertices)[take.mesh.faces.reshape(-1)]
    np.testing.assert_allclose(points, expected, atol=1e-12)
    marker.pose.orientation.w = 0.0  # unset orientation: identity, as RViz reads it
    marker.pose.position.z = 1.0
    np.testing.assert_allclose(marker_points(marker), expected + [0, 0, 1], atol=1e-12)


def test_point_clouds_are_xyz_float32_little_endian_and_read_back():
    points = np.random.default_rng(0).normal(size=(1000, 3))
    msg = deserialize_message(serialize_message(point_cloud(points, time_msg(5), 'w')),
                              PointCloud2)
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ('x', 0, PointField.FLOAT32, 1), ('y', 4, PointField.FLOAT32, 1),
        ('z', 8, PointField.FLOAT32, 1)]
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 1000, 12, 12000)
    assert msg.is_dense and not msg.is_bigendian and msg.header.frame_id == 'w'
    assert msg.header.stamp.nanosec == 5
    np.testing.assert_array_equal(cloud_points(msg), points.astype(np.float32))
    raw = np.frombuffer(bytes(msg.data), dtype='<f4').reshape(-1, 3)  # what C++ reads
    np.testing.assert_array_equal(raw, points.astype(np.float32))
    empty = point_cloud(np.zeros((0, 3)), time_msg(0), 'w')
    assert empty.width == 0 and cloud_points(empty).shape == (0, 3)


def test_clouds_of_other_layouts_are_read_and_bad_ones_refused():
    records = np.zeros(3, dtype=[('intensity', '>f4'), ('z', '>f4'), ('x', '>f4'),
                                 ('y', '>f4'), ('pad', 'V4')])
    records['x'], records['y'], records['z'] = [1, 2, 3], [4, 5, 6], [7, 8, 9]
    fields = [PointField(name=n, offset=o, datatype=PointField.FLOAT32, count=1)
              for n, o in (('intensity', 0), ('z', 4), ('x', 8), ('y', 12))]
    cloud = PointCloud2(height=1, width=3, fields=fields, is_bigendian=True, point_step=20,
                        row_step=60, data=records.tobytes())
    np.testing.assert_array_equal(cloud_points(cloud), [[1, 4, 7], [2, 5, 8], [3, 6, 9]])
    cloud.fields = fields[:3]
    with pytest.raises(MessageError, match='no float32 y'):
        cloud_points(cloud)
    cloud.fields = fields
    cloud.data = records.tobytes()[:-1]
    with pytest.raises(MessageError, match='holds 59 bytes'):
        cloud_points(cloud)


def test_an_empty_marker_has_no_points():
    assert marker_points(Marker()).shape == (0, 3)
