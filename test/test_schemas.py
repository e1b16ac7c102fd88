"""Message definitions and type hashes as rosbag2 writes them, proven independently.

* The full texts of sensor_msgs/msg/Imu, visualization_msgs/msg/Marker and
  tf2_msgs/msg/TFMessage are compared with literal files (test/fixtures/schemas),
  written by applying rosbag2 Jazzy's LocalMessageDefinitionSource::get_full_text
  by hand to common_interfaces 5.3.6 (root text; per dependency, depth first in
  sorted order, each once: a newline, 80 '=', 'MSG: pkg/Type' and its .msg text).
* The RIHS01 hash of our vendored TFMessage is recomputed from its .msg text with
  rosidl's own tools (rosidl_adapter: .msg -> .idl; rosidl_generator_type_description:
  type description and hash), and the same computation reproduces the installed
  hashes of Imu and Marker.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import sys
from pathlib import Path

import pytest

from mpi08_ros.recording import schemas

FIXTURES = Path(__file__).parent / 'fixtures' / 'schemas'
LITERALS = ['sensor_msgs/msg/Imu', 'visualization_msgs/msg/Marker', 'tf2_msgs/msg/TFMessage']
#: TFMessage's hash as ROS 2 Jazzy systems announce it (e.g. rmw_zenoh's liveliness tokens).
TF_MESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


@pytest.mark.parametrize('type_name', LITERALS)
def test_full_text_equals_the_literal_rosbag2_text(type_name):
    literal = (FIXTURES / f'{type_name.replace("/", "_")}.txt').read_text()
    assert schemas.message_definition(type_name) == literal


def test_the_literal_texts_follow_rosbag2s_layout():
    text = (FIXTURES / 'sensor_msgs_msg_Imu.txt').read_text()
    blocks = text.split('\n' + '=' * 80 + '\n')
    assert [b.splitlines()[0] for b in blocks[1:]] == [
        'MSG: geometry_msgs/Quaternion', 'MSG: geometry_msgs/Vector3', 'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time']
    assert blocks[0].startswith('# This is a message to hold data from an IMU')


def _installed_share() -> Path:
    return Path(sys.prefix) / 'share'


def rihs01(msg_file: Path, package: str) -> str:
    """The RIHS01 hash of a .msg file, computed as rosidl_generate_interfaces does."""
    import tempfile

    from rosidl_adapter.msg import convert_msg_to_idl
    from rosidl_generator_type_description import generate_type_hash

    name = msg_file.stem
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        source = root / 'src' / package
        (source / 'msg').mkdir(parents=True)
        shutil.copyfile(msg_file, source / 'msg' / msg_file.name)
        idl = root / 'idl'
        (idl / 'msg').mkdir(parents=True)
        with contextlib.redirect_stdout(io.StringIO()):
            convert_msg_to_idl(source, package, Path('msg') / msg_file.name, idl / 'msg')
        share = _installed_share()
        includes = [f'{p.name}:{p}' for p in sorted(share.iterdir())
                    if (p / 'msg').is_dir() and p.name != package]
        out = root / 'out'
        (out / 'msg').mkdir(parents=True)
        for sibling in (share / package / 'msg').glob('*.json'):  # same-package references
            if sibling.stem != name:
                shutil.copyfile(sibling, out / 'msg' / sibling.name)
        arguments = root / 'args.json'
        arguments.write_text(json.dumps({'package_name': package, 'output_dir': str(out),
                                         'idl_tuples': [f'{idl}:msg/{name}.idl'],
                                         'include_paths': includes}))
        generate_type_hash(str(arguments))
        result = json.loads((out / 'msg' / f'{name}.json').read_text())
    top = result['type_hashes'][0]
    assert top['type_name'] == f'{package}/msg/{name}'
    return top['hash_string']


@pytest.mark.parametrize('type_name', ['sensor_msgs/msg/Imu', 'visualization_msgs/msg/Marker'])
def test_the_hash_computation_reproduces_installed_hashes(type_name):
    package, _, name = type_name.split('/')
    msg = _installed_share() / package / 'msg' / f'{name}.msg'
    assert rihs01(msg, package) == schemas.type_hash(type_name)


def test_the_vendored_tfmessage_hash_is_computed_from_its_msg_text():
    vendored = schemas.VENDORED_PREFIX / 'share' / 'tf2_msgs' / 'msg'
    assert (vendored / 'TFMessage.msg').read_text() == \
        'geometry_msgs/TransformStamped[] transforms\n'
    assert rihs01(vendored / 'TFMessage.msg', 'tf2_msgs') == TF_MESSAGE_HASH
    assert schemas.type_hash('tf2_msgs/msg/TFMessage') == TF_MESSAGE_HASH
