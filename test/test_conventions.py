"""What ROS tools see in a conversion, read by two independent readers (mcap_ros2,
which decodes from the schema text in the file, and rosbags, with its own Jazzy
definitions): z-up, the TF tree, canonical sensor names, the stamp rule, the rig."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from mpi08_ros import OptionError, open_take
from mpi08_ros.demo.synthetic import small_options, write_demo_take

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
#: The format description's own example sensor line, typos included.
TYPO_SENSORS = (('lknee lankle', 10), ('rknee lankle', 13), ('chest neck', 1),
                ('lwrist lhand', 5), ('rlwrist lhand', 8))
CANONICAL = ['left_shin', 'right_shin', 'upper_back', 'left_hand', 'right_hand']


def convert(take_dir, out, *args):
    result = subprocess.run([MPI08, 'convert', str(take_dir), '-o', str(out), '--quiet',
                             *map(str, args)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return out


def read_mcap_ros2(path) -> dict[str, list]:
    """topic -> [(log time, decoded message)] in file order, by mcap_ros2."""
    out: dict[str, list] = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, msg))
    return out


def read_rosbags(path) -> dict[str, list]:
    """topic -> [(log time, decoded message)] in file order, by rosbags."""
    out: dict[str, list] = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


READERS = {'mcap_ros2': read_mcap_ros2, 'rosbags': read_rosbags}


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope='module')
def typo_take(tmp_path_factory):
    return write_demo_take(tmp_path_factory.mktemp('typos'), small_options(
        frames=110, sensor_entries=TYPO_SENSORS))


@pytest.fixture(scope='module')
def conversions(typo_take, tmp_path_factory):
    folder = tmp_path_factory.mktemp('conversions')
    return {'whole': convert(typo_take, folder / 'whole.mcap'),
            'from_100': convert(typo_take, folder / 'from_100.mcap', '--start-frame', 100),
            'y_up': convert(typo_take, folder / 'y_up.mcap', '--up-axis', 'y_up',
                            '--frame-prefix', 'b_', '--world-frame', 'map')}


def test_canonical_sensor_names_whatever_the_labels_say(typo_take):
    take = open_take(typo_take)
    assert list(take.sensors.names) == CANONICAL
    assert take.sensors.body_parts[1] == 'rknee lankle'
    custom = ['a', 'b', 'c', 'd', 'e']
    assert list(open_take(typo_take, sensor_names=custom).sensors.names) == custom
    for bad, words in ((['a', 'b'], '2 names given'), (['a', 'a', 'b', 'c', 'd'], 'more than '
                                                       'once'), (['a', 'b', 'c', 'd', '9x'],
                                                                 'not valid names')):
        with pytest.raises(OptionError, match=words):
            open_take(typo_take, sensor_names=bad)


@pytest.mark.parametrize('reader', READERS)
def test_imu_topics_frames_and_labels_in_a_conversion(conversions, typo_take, reader):
    topics = READERS[reader](conversions['whole'])
    for name in CANONICAL:
        (_, msg), *_ = topics[f'/mpi08/imu/{name}']
        assert msg.header.frame_id == f'mpi08_imu_{name}'
    (_, info), = topics['/mpi08/take_info']
    sensors = json.loads(info.data)['sensors']
    assert [(s['name'], s['label'], s['joint_id']) for s in sensors] == [
        (name, label, joint) for name, (label, joint) in zip(CANONICAL, TYPO_SENSORS)]


@pytest.mark.parametrize('reader', READERS)
def test_frame_100_has_the_same_stamp_with_and_without_start_frame(conversions, reader):
    whole = READERS[reader](conversions['whole'])['/mpi08/imu/left_shin']
    cut = READERS[reader](conversions['from_100'])['/mpi08/imu/left_shin']
    assert len(whole) == 110 and len(cut) == 10
    assert [stamp(m) for _, m in cut] == [stamp(m) for _, m in whole[100:]]
    assert [t for t, _ in cut] == [t for t, _ in whole[100:]]
    assert stamp(cut[0][1]) == 1_275_350_400 * 10**9 + 100 * 25_000_000


@pytest.mark.parametrize('reader', READERS)
def test_tf_rotation_equals_the_imu_orientation_of_the_same_frame(conversions, typo_take,
                                                                  reader):
    topics = READERS[reader](conversions['whole'])
    tf = topics['/tf']
    assert len(tf) == 110
    take = open_take(typo_take)
    positions = take.world.points(take.sensor_positions())
    for frame in (0, 57, 109):
        _, transforms = tf[frame]
        for k, transform in enumerate(transforms.transforms):
            name = CANONICAL[k]
            _, imu = topics[f'/mpi08/imu/{name}'][frame]
            assert transform.child_frame_id == f'mpi08_imu_{name}'
            assert transform.header.frame_id == 'mpi08_world'
            assert stamp(transform) == stamp(imu)
            r, q = transform.transform.rotation, imu.orientation
            assert (r.x, r.y, r.z, r.w) == (q.x, q.y, q.z, q.w)
            assert abs(np.linalg.norm([q.x, q.y, q.z, q.w]) - 1) < 1e-9
            t = transform.transform.translation
            np.testing.assert_allclose([t.x, t.y, t.z], positions[k], atol=1e-12)


@pytest.mark.parametrize('reader', READERS)
def test_tf_static_frustums_and_up_axis(conversions, typo_take, reader):
    take = open_take(typo_take)
    topics = READERS[reader](conversions['whole'])
    (_, tf_static), = topics['/tf_static']
    transforms = {t.child_frame_id: t for t in tf_static.transforms}
    (_, cameras), = topics['/mpi08/cameras']
    frustums = {m.id: m for m in cameras.markers if m.ns == 'mpi08_cameras/frustum'}
    for view in take.views:
        centre = take.world.points(take.cameras[view].centre)
        t = transforms[f'mpi08_cam{view:02d}_optical'].transform.translation
        np.testing.assert_allclose([t.x, t.y, t.z], centre, atol=1e-12)
        apexes = [[p.x, p.y, p.z] for p in frustums[view].points[0::4]]
        np.testing.assert_allclose(apexes, [centre] * 4, atol=1e-12)
        assert 1.2 < centre[2] < 1.8  # z-up: the cameras hang at head height
    (_, mesh), = topics['/mpi08/mesh']
    heights = [p.z for p in mesh.points]
    assert min(heights) > -0.05 and 1.7 < max(heights) < 1.8  # standing on z = 0
    other = READERS[reader](conversions['y_up'])
    (_, mesh), = other['/mpi08/mesh']
    assert 1.7 < max(p.y for p in mesh.points) < 1.8 and mesh.header.frame_id == 'map'
    (_, tf_static), = other['/tf_static']
    assert {t.child_frame_id for t in tf_static.transforms} == {
        f'b_cam{view:02d}_optical' for view in take.views}
    (_, imu), *_ = other['/mpi08/imu/left_shin']
    assert imu.header.frame_id == 'b_imu_left_shin'


def test_tf_static_is_offered_as_rosbag2_records_tf2s_static_broadcaster(conversions):
    import yaml

    with open(conversions['whole'], 'rb') as stream:
        channels = {c.topic: c for c in make_reader(stream).get_summary().channels.values()}
    static = yaml.safe_load(channels['/tf_static'].metadata['offered_qos_profiles'])[0]
    assert (static['reliability'], static['durability'], static['history'], static['depth']) == (
        'reliable', 'transient_local', 'keep_last', 1)
    dynamic = yaml.safe_load(channels['/tf'].metadata['offered_qos_profiles'])[0]
    assert (dynamic['reliability'], dynamic['durability'], dynamic['depth']) == (
        'reliable', 'volatile', 100)
    assert channels['/tf'].metadata['topic_type_hash'] == (
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087')
