"""MCAP files from convert, read by the readers Foxglove itself uses (in node).

``test/foxglove/read_mcap.mjs`` opens a file with @mcap/core's indexed reader
(summary, chunk and message indexes, as Foxglove opens a local file) and with a
plain streaming pass, decompresses chunks with @foxglove/wasm-zstd and
@foxglove/wasm-lz4, parses the ros2msg schemas with @foxglove/rosmsg and
decodes every message with @foxglove/rosmsg2-serialization. Its packages are
pinned in ``test/foxglove/package-lock.json``: ``npm ci --prefix test/foxglove``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory

from mpi08_ros import open_take
from mpi08_ros.messages import names
from mpi08_ros.recording import schemas

HERE = Path(__file__).resolve().parent / 'foxglove'
SCRIPT = HERE / 'read_mcap.mjs'
INSTALL = 'npm ci --prefix test/foxglove'


@pytest.fixture(scope='module')
def node() -> str:
    """The node executable, with the locked packages installed. Node.js is optional: without
    Node.js >= 18 these tests are skipped with the reason (make test installs the packages
    where it exists)."""
    executable = shutil.which('node')
    if executable is None:
        pytest.skip('Node.js is not installed: Foxglove\'s own readers cannot run here '
                    f'(install Node.js >= 18, then `{INSTALL}`, to run these tests)')
    version = subprocess.run([executable, '--version'], capture_output=True, text=True,
                             timeout=60).stdout.strip()
    major = int(version.lstrip('v').split('.')[0] or 0) if version.startswith('v') else 0
    if major < 18:
        pytest.skip(f'Node.js {version or "(unknown version)"} is older than 18: Foxglove\'s '
                    'readers need 18 or newer')
    if not (HERE / 'node_modules').is_dir():
        pytest.fail(f'test/foxglove/node_modules is not installed: run `{INSTALL}` '
                    '(make test does)', pytrace=False)
    lock = json.loads((HERE / 'package-lock.json').read_text())
    stale = []
    for path, entry in lock['packages'].items():
        if not path:
            continue
        installed = HERE / path / 'package.json'
        if not installed.is_file():
            if not entry.get('optional'):
                stale.append(f'{path} missing')
        elif json.loads(installed.read_text()).get('version') != entry['version']:
            stale.append(f'{path} is not {entry["version"]}')
    if stale:
        pytest.fail(f'test/foxglove/node_modules does not match package-lock.json '
                    f'({"; ".join(stale[:3])}): run `{INSTALL}`', pytrace=False)
    return executable


def read_with_foxglove(node: str, path: Path) -> dict:
    result = subprocess.run([node, str(SCRIPT), str(path)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr + result.stdout[-2000:]
    return json.loads(result.stdout)


def read_with_python(path: Path) -> dict:
    """Per topic: (count, first log time, last log time), by the Python ``mcap`` reader."""
    out = {}
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            count, first, _ = out.get(channel.topic, (0, message.log_time, 0))
            out[channel.topic] = (count + 1, first, message.log_time)
    return out


@pytest.fixture(scope='module')
def take(small_dir):
    return open_take(small_dir)


@pytest.fixture(scope='module', params=['zstd', 'lz4'])
def recording(request, node, small_dir, tmp_path_factory):
    """(path, Foxglove's report) of the small take converted with one compression."""
    out = tmp_path_factory.mktemp(f'foxglove_{request.param}') / 'out.mcap'
    result = subprocess.run([str(Path(sys.executable).parent / 'mpi08'), 'convert',
                             str(small_dir), '-o', str(out), '--compression', request.param,
                             '--quiet'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return out, read_with_foxglove(node, out), request.param


def test_the_file_opens_as_an_indexed_ros2_mcap(recording):
    path, report, compression = recording
    assert 'fatal' not in report
    assert report['header']['profile'] == 'ros2'
    assert report['header']['library'].startswith('mpi08_ros ')
    assert report['chunk_indexes']['count'] >= 1
    assert set(report['chunk_indexes']['compressions']) == {compression}
    assert {m['name'] for m in report['metadata']} == {'mpi08', 'rosbag2'}
    assert {a['name'] for a in report['attachments']} >= {'MeshModel.dat', 'proj00.dat'}


def test_every_schema_parses(recording):
    _, report, _ = recording
    assert report['schemas']
    for schema in report['schemas']:
        assert schema['encoding'] == 'ros2msg', schema
        assert schema['parsed'], f'{schema["name"]}: {schema.get("error")}'
    by_name = {schema['name']: schema for schema in report['schemas']}
    assert by_name['sensor_msgs/msg/Image']['root_fields'] == [
        'header', 'height', 'width', 'encoding', 'is_bigendian', 'step', 'data']


def test_channels_carry_their_schema_and_qos(recording):
    path, report, _ = recording
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    expected = {c.topic: (summary.schemas[c.schema_id].name, c.metadata)
                for c in summary.channels.values()}
    assert {c['topic'] for c in report['channels']} == set(expected)
    for channel in report['channels']:
        schema_name, metadata = expected[channel['topic']]
        assert channel['schema_name'] == schema_name
        assert channel['message_encoding'] == 'cdr'
        assert channel['metadata_keys'] == sorted(metadata)
        assert channel['offered_qos_profiles'] == metadata['offered_qos_profiles']
        assert channel['offered_qos_profiles'].startswith('- history: keep_last')


def test_every_message_of_every_topic_decodes(recording):
    _, report, _ = recording
    for topic, entry in report['indexed']['topics'].items():
        assert entry['decode_errors'] == 0, (topic, entry['errors'])
        assert entry['decoded'] == entry['count'] > 0, topic
        # What follows the decoded message is only CDR's final padding (zeros, < 4
        # bytes), and Foxglove's writer gives back the recorded bytes.
        assert entry['trailing_not_padding'] == 0, (topic, entry['trailing_bytes'])
        assert entry['reencoded_equal'] == entry['count'], (topic, entry['reencode_mismatches'])


def test_counts_equal_the_python_reader_and_both_passes_agree(recording):
    path, report, _ = recording
    python = read_with_python(path)
    indexed = report['indexed']['topics']
    assert set(indexed) == set(python)
    for topic, (count, first, last) in python.items():
        assert (indexed[topic]['count'], indexed[topic]['first_log_time'],
                indexed[topic]['last_log_time']) == (count, str(first), str(last)), topic
    total = sum(count for count, _, _ in python.values())
    assert report['indexed']['total'] == report['streaming']['total'] == total
    assert report['indexed']['out_of_order'] == 0
    assert report['streaming']['done'] and 'error' not in report['streaming']
    assert report['streaming']['topics'] == {t: c for t, (c, _, _) in python.items()}
    assert report['reverse']['total'] == total and 'reverse_error' not in report
    assert report['per_topic_reads'] == report['streaming']['topics']
    assert report['statistics']['message_count'] == str(total)
    assert report['statistics']['channel_message_counts'] == {
        t: str(c) for t, (c, _, _) in python.items()}


def test_seeking_finds_the_messages_foxglove_shows(recording):
    """At the middle message's time: the messages at that time, and per topic the
    latest one at or before it (Foxglove's backfill when it seeks)."""
    _, report, _ = recording
    seek = report['seek']
    assert 'error' not in seek and 'at_time_outside' not in seek
    assert seek['at_time'] == seek['expected_at_time'] > 1
    for topic, backfill in seek['backfill'].items():
        assert backfill['got'] == backfill['expected'] is not None, topic


def decoded(report: dict, topic: str) -> tuple[dict, dict]:
    """(first, last) decoded message of a topic."""
    entry = report['indexed']['topics'][topic]
    return entry['first']['message'], entry['last']['message']


def test_decoded_values_equal_the_dataset(recording, take):
    _, report, _ = recording
    last = take.num_frames - 1
    for s, sensor in enumerate(take.sensors.names):
        for msg, frame in zip(decoded(report, names.absolute(names.imu_topic(sensor))),
                              (0, last)):
            w, x, y, z = take.world.quaternions_wxyz(take.orientations(frame)[s]).tolist()
            q = msg['orientation']
            assert (q['x'], q['y'], q['z'], q['w']) == (x, y, z, w), (sensor, frame)
            assert msg['header']['frame_id'] == f'mpi08_imu_{sensor}'
    for view in take.views:
        width, height = take.image_size(view)
        for msg, frame in zip(decoded(report, names.absolute(names.silhouette_topic(view))),
                              (0, last)):
            mask = take.mask(view, frame)
            assert (msg['width'], msg['height'], msg['encoding'], msg['step']) == (
                width, height, 'mono8', width)
            data = msg['data']
            assert data['type'] == 'Uint8Array' and data['length'] == width * height
            assert data['sum'] == int(mask.sum(dtype=np.int64)), (view, frame)
            assert data['sha256'] == hashlib.sha256(mask.tobytes()).hexdigest(), (view, frame)
        for msg in decoded(report, names.absolute(names.camera_info_topic(view))):
            assert msg['k'] == take.cameras[view].K.reshape(-1).tolist()
            assert (msg['width'], msg['height']) == (width, height)
    for msg in decoded(report, '/mpi08/mesh'):
        assert msg['type'] == 11  # TRIANGLE_LIST
        assert msg['points']['length'] == 3 * take.mesh.num_faces


def summarised(value):
    """A message decoded by mcap_ros2, summarised as read_mcap.mjs summarises
    Foxglove's (arrays longer than 16: length, first 8 values; bytes: sum, sha256)."""
    if isinstance(value, (bytes, bytearray)):
        if len(value) <= 16:
            return list(value)
        return {'length': len(value), 'head': list(value[:8]), 'sum': sum(value),
                'sha256': hashlib.sha256(value).hexdigest()}
    if isinstance(value, (list, tuple)):
        if len(value) <= 16:
            return [summarised(item) for item in value]
        return {'length': len(value), 'head': [summarised(item) for item in value[:8]]}
    if hasattr(value, '__slots__'):
        return {name: summarised(getattr(value, name)) for name in value.__slots__}
    return value


def untyped(value):
    """A read_mcap.mjs summary without the JavaScript array type names."""
    if isinstance(value, dict):
        return {key: untyped(item) for key, item in value.items() if key != 'type' or
                not isinstance(item, str) or not item.endswith('Array')}
    if isinstance(value, list):
        return [untyped(item) for item in value]
    return value


def test_every_field_equals_the_python_ros2_decoder(recording):
    """First and last message of every topic, field by field, against mcap_ros2."""
    path, report, _ = recording
    python = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            python.setdefault(channel.topic, [msg, msg])[1] = msg
    for topic, entry in report['indexed']['topics'].items():
        first, last = python[topic]
        assert untyped(entry['first']['message']) == summarised(first), topic
        assert untyped(entry['last']['message']) == summarised(last), topic


def test_a_bad_topic_does_not_stop_the_others(node, tmp_path):
    """The reader itself: a schema that does not parse and a truncated message are
    reported on their own topics while a good topic decodes."""
    path = tmp_path / 'bad.mcap'
    header = schemas.message_definition('std_msgs/msg/Header').encode()
    good = b'\x00\x01\x00\x00' + (5).to_bytes(4, 'little') + (7).to_bytes(4, 'little') + \
        (4).to_bytes(4, 'little') + b'abc\x00'
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2', library='test')
        ok = writer.register_schema('std_msgs/msg/Header', 'ros2msg', header)
        broken = writer.register_schema('broken/msg/Broken', 'ros2msg', b'int32[ x\n')
        for topic, schema in (('/good', ok), ('/truncated', ok), ('/broken', broken)):
            channel = writer.register_channel(topic, 'cdr', schema)
            data = good[:6] if topic == '/truncated' else good
            writer.add_message(channel, log_time=1, publish_time=1, data=data)
        writer.finish()
    report = read_with_foxglove(node, path)
    topics = report['indexed']['topics']
    assert topics['/good']['decode_errors'] == 0
    assert topics['/good']['first']['message'] == {
        'stamp': {'sec': 5, 'nanosec': 7}, 'frame_id': 'abc'}
    assert topics['/truncated']['decode_errors'] == 1
    assert topics['/truncated']['errors'][0]['stage'] == 'decode'
    assert topics['/broken']['decode_errors'] == 1
    assert topics['/broken']['errors'][0]['stage'] == 'schema'
    assert [s['parsed'] for s in report['schemas']] == [True, False]
    assert report['streaming']['total'] == report['indexed']['total'] == 3
