"""MCAP files from convert: read back with independent readers, field by field."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from mpi08_ros import open_take
from mpi08_ros.messages import names
from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import IMAGE_DEPTH
from mpi08_ros.outputs import partial_path
from mpi08_ros.recording import schemas
from mpi08_ros.recording.convert import ConvertOptions, convert_take

FRAME_NS = 25_000_000
FIXTURES = Path(__file__).parent / 'fixtures' / 'schemas'


def decoded(path: Path):
    """(channel, schema, message record, decoded message) in file order, decoded by
    mcap_ros2, which builds its decoder from the schema text in the file."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return list(reader.iter_decoded_messages(log_time_order=False))


def by_topic(records):
    out = {}
    for _, channel, message, msg in records:
        out.setdefault(channel.topic, []).append((message, msg))
    return out


@pytest.fixture(scope='module')
def converted(small_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp('convert') / 'small.mcap'
    summary = convert_take(open_take(small_dir), out)
    return out, summary


def check_against_dataset(path: Path, take, start: int = 0, origin: int = DEFAULT_ORIGIN_NS):
    topics = by_topic(decoded(path))
    n = len(topics[names.absolute(names.imu_topic(take.sensors.names[0]))])
    for s, sensor in enumerate(take.sensors.names):
        entries = topics[names.absolute(names.imu_topic(sensor))]
        assert len(entries) == n
        q_ros = take.world.quaternions_wxyz(take.sensors.quaternions[start:start + n, s])
        for k, (message, msg) in enumerate(entries):
            w, x, y, z = q_ros[k]
            assert (msg.orientation.x, msg.orientation.y, msg.orientation.z,
                    msg.orientation.w) == (x, y, z, w)
            assert msg.header.frame_id == f'mpi08_imu_{sensor}'
            assert msg.angular_velocity_covariance[0] == -1.0
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert stamp == message.log_time == message.publish_time == origin + (
                start + k) * FRAME_NS
    for view in take.views:
        width, height = take.image_size(view)
        infos = topics[names.absolute(names.camera_info_topic(view))]
        images = topics[names.absolute(names.silhouette_topic(view))]
        assert len(infos) == len(images) == n
        _, info = infos[0]
        np.testing.assert_array_equal(np.reshape(info.k, (3, 3)), take.cameras[view].K)
        np.testing.assert_array_equal(np.reshape(info.p, (3, 4))[:, :3], take.cameras[view].K)
        assert (info.width, info.height, info.distortion_model) == (width, height, 'plumb_bob')
        for k in (0, n // 2, n - 1):
            message, image = images[k]
            assert image.encoding == 'mono8' and image.step == width
            np.testing.assert_array_equal(
                np.frombuffer(bytes(image.data), np.uint8).reshape(height, width),
                take.mask(view, start + k))
            assert message.log_time == origin + (start + k) * FRAME_NS
        (_, pose), = topics[names.absolute(names.pose_topic(view))]
        position, _ = take.cameras[view].centre, None
        expected = take.world.points(position)
        np.testing.assert_allclose([pose.pose.position.x, pose.pose.position.y,
                                    pose.pose.position.z], expected, atol=1e-12)
    (_, mesh), = topics['/mpi08/mesh']
    assert len(mesh.points) == 3 * take.mesh.num_faces
    (_, skeleton), = topics['/mpi08/skeleton']
    assert len(skeleton.markers) == 2
    return n


def test_independent_reader_sees_every_field_of_the_dataset(converted, small_dir):
    path, summary = converted
    take = open_take(small_dir)
    assert check_against_dataset(path, take) == take.num_frames
    stream = TakeStream(take)
    assert summary.messages == take.num_frames * (5 + 1 + 2 * 4) + len(
        [t for t in stream.topics if t.role == 'latched'])


@pytest.mark.parametrize('changes, open_options', [
    ({'mat_version': '7.3', 'rle_layout': 'B', 'rle_order': 'row'}, {'rle_order': 'row'}),
    ({'rle_layout': 'C', 'mat_version': None, 'face_base': 0}, {}),
    ({}, {'up_axis': 'y_up', 'orientations': 'global'}),
])
def test_variants_convert_exactly(make_take, tmp_path, changes, open_options):
    take = open_take(make_take(**changes), **open_options)
    out = tmp_path / 'variant.mcap'
    convert_take(take, out)
    check_against_dataset(out, take)


def test_frame_range_and_origin(small_dir, tmp_path):
    take = open_take(small_dir, views=[1])
    out = tmp_path / 'range.mcap'
    origin = 1_700_000_000_123_456_789
    convert_take(take, out, ConvertOptions(start_frame=5, end_frame=9, stamp_origin_ns=origin))
    assert check_against_dataset(out, take, start=5, origin=origin) == 5
    assert '/mpi08/cam00/silhouette' not in by_topic(decoded(out))


def test_static_topics_come_first_stamped_like_frame_0(converted):
    path, _ = converted
    records = decoded(path)
    latched = {'/mpi08/mesh', '/mpi08/skeleton', '/mpi08/cameras', '/mpi08/take_info',
               '/tf_static'} | {f'/mpi08/cam{v:02d}/pose' for v in range(4)}
    first = [channel.topic for _, channel, _, _ in records[:len(latched)]]
    assert set(first) == latched
    assert {m.log_time for _, _, m, _ in records[:len(latched)]} == {DEFAULT_ORIGIN_NS}
    log_times = [m.log_time for _, _, m, _ in records]
    assert log_times == sorted(log_times)


def test_rosbags_reads_the_file_as_a_rosbag2_mcap(converted, small_dir):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path, _ = converted
    take = open_take(small_dir)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {}
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == '/mpi08/cam01/silhouette' and counts[connection.topic] == 3:
                np.testing.assert_array_equal(np.asarray(msg.data).reshape(120, 160),
                                              take.mask(1, 2))
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    assert counts['/mpi08/imu/upper_back'] == take.num_frames and counts['/mpi08/mesh'] == 1
    assert qos['/mpi08/mesh'].durability.name == 'TRANSIENT_LOCAL'
    assert qos['/mpi08/cam00/silhouette'].durability.name == 'VOLATILE'
    # The publisher's QoS: images keep fewer messages than the small per-frame topics.
    assert qos['/mpi08/cam00/silhouette'].depth == IMAGE_DEPTH == 10
    assert qos['/mpi08/imu/upper_back'].depth == 100


def test_schemas_channels_and_rosbag2_metadata(converted):
    path, summary = converted
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        info = reader.get_summary()
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
        attachments = {a.name: a for a in reader.iter_attachments()}
    assert header.profile == 'ros2'
    for schema in info.schemas.values():
        assert schema.encoding == 'ros2msg'
        assert schema.data.decode() == schemas.message_definition(schema.name)
    # ... and that text is rosbag2's, byte for byte (literal full texts, test_schemas.py).
    literal = {name: (FIXTURES / f'{name.replace("/", "_")}.txt').read_text()
               for name in ('sensor_msgs/msg/Imu', 'visualization_msgs/msg/Marker',
                            'tf2_msgs/msg/TFMessage')}
    by_name = {schema.name: schema.data.decode() for schema in info.schemas.values()}
    assert {name: by_name[name] for name in literal} == literal
    for channel in info.channels.values():
        assert channel.message_encoding == 'cdr'
        schema = info.schemas[channel.schema_id]
        assert channel.metadata['topic_type_hash'] == schemas.type_hash(schema.name)
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        latched = channel.topic in ('/mpi08/mesh', '/mpi08/skeleton', '/mpi08/cameras',
                                    '/mpi08/take_info', '/tf_static') or 'pose' in channel.topic
        assert qos[0]['durability'] == ('transient_local' if latched else 'volatile')
        assert qos[0]['reliability'] == 'reliable'
    bag = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap'
    assert bag['message_count'] == summary.messages == info.statistics.message_count
    assert bag['starting_time']['nanoseconds_since_epoch'] == DEFAULT_ORIGIN_NS
    assert {t['topic_metadata']['name']: t['message_count'] for t in
            bag['topics_with_message_count']}['/mpi08/imu/upper_back'] == 24
    assert info.statistics.channel_count == len(info.channels)
    assert info.chunk_indexes and all(index.message_index_offsets for index in info.chunk_indexes)
    provenance = metadata['mpi08']
    assert provenance['take'] == 'demo_walk_01' and provenance['fps'] == '40.0'
    assert [v['view'] for v in json.loads(provenance['views'])] == [0, 1, 2, 3]
    assert json.loads(provenance['sensors'])[0] == {
        'name': 'left_shin', 'label': 'lknee lankle', 'joint_id': 10,
        'topic': '/mpi08/imu/left_shin', 'frame_id': 'mpi08_imu_left_shin'}
    assert provenance['orientations'] == 'calibrated' and provenance['length_unit'] == 'mm'
    files = {f['role']: f for f in json.loads(provenance['files'])}
    assert set(attachments) == {'MeshModel.dat', 'proj00.dat', 'proj01.dat', 'proj02.dat',
                                'proj03.dat'}
    mesh = attachments['MeshModel.dat'].data
    assert hashlib.sha256(mesh).hexdigest() == files['mesh']['sha256']
    assert files['mesh']['size'] == len(mesh)


def test_schema_text_parses_and_matches_independent_definitions(converted):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path, _ = converted
    with open(path, 'rb') as stream:
        info = make_reader(stream).get_summary()
    jazzy = get_typestore(Stores.ROS2_JAZZY)  # rosbags' own Jazzy definitions
    for schema in info.schemas.values():
        types = get_types_from_msg(schema.data.decode(), schema.name)
        for name, definition in types.items():  # the root and every embedded type
            theirs = jazzy.fielddefs[name]
            assert [field for field, _ in definition[1]] == [field for field, _ in theirs[1]], \
                name


def test_same_inputs_give_byte_identical_files(small_dir, tmp_path):
    take = open_take(small_dir)
    first, second = tmp_path / 'a' / 'out.mcap', tmp_path / 'b' / 'out.mcap'
    first.parent.mkdir()
    second.parent.mkdir()
    convert_take(take, first)
    convert_take(open_take(small_dir), second)
    assert first.read_bytes() == second.read_bytes()


@pytest.mark.parametrize('compression', ['lz4', 'none'])
def test_other_compressions_hold_the_same_messages(converted, tmp_path, small_dir, compression):
    path, _ = converted
    out = tmp_path / f'{compression}.mcap'
    convert_take(open_take(small_dir), out, ConvertOptions(compression=compression))
    with open(out, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert {c.compression for c in chunks} == {'' if compression == 'none' else compression}
    with open(out, 'rb') as stream:
        ours = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(stream).iter_messages()]
    with open(path, 'rb') as stream:
        reference = [(c.topic, m.log_time, m.data)
                     for _, c, m in make_reader(stream).iter_messages()]
    assert ours == reference


def test_a_failure_midway_leaves_no_file(small_dir, tmp_path, monkeypatch):
    take = open_take(small_dir)
    out = tmp_path / 'fail.mcap'
    original = TakeStream.write_frame

    def failing(self, index, stamp, write, reserve, **kwargs):
        if index == 7:
            raise RuntimeError('injected failure')
        return original(self, index, stamp, write, reserve, **kwargs)
    monkeypatch.setattr(TakeStream, 'write_frame', failing)
    with pytest.raises(RuntimeError, match='injected'):
        convert_take(take, out)
    assert list(tmp_path.iterdir()) == []


def test_a_stale_partial_file_is_replaced(small_dir, tmp_path):
    out = tmp_path / 'out.mcap'
    partial_path(out).write_bytes(b'left over from a killed run')
    convert_take(open_take(small_dir), out)
    assert not partial_path(out).exists()
    assert out.read_bytes()[:8] == b'\x89MCAP0\r\n'


@pytest.mark.parametrize('background', [True, False])
def test_decoding_when_packed_writes_the_same_bytes(small_dir, tmp_path, background):
    """Silhouettes decoded as emitted or when their chunk is packed (on either thread),
    with small chunks so that many are packed while frames are emitted: one file."""
    take = open_take(small_dir)
    files = []
    for packed in (False, True):
        out = tmp_path / str(packed) / 'out.mcap'
        out.parent.mkdir()
        convert_take(take, out, ConvertOptions(decode_when_packing=packed, chunk_size=1 << 14,
                                               background=background))
        files.append(out.read_bytes())
    assert files[0] == files[1]
