"""SensorOris*.dat: header forms, names, variants, quaternion checks."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import find

from mpi08_ros.dataset import SensorFormatError, read_sensor_stream, sanitize_sensor_names
from mpi08_ros.dataset.sensors import variant_of
from mpi08_ros.demo import synthetic

Q1 = '1 0 0 0'
Q2 = '0.5 0.5 0.5 0.5'


def write(tmp_path, text, name='SensorOrisTaSa_x.dat'):
    path = tmp_path / name
    path.write_text(text, newline='')
    return path


def test_demo_streams_match_the_generator(demo_dir):
    times = np.arange(80) / 40.0
    expected = synthetic.sensor_orientations(times, [j for _, j in synthetic.SENSORS])
    for prefix, variant in (('SensorOrisTa_', 'aligned'), ('SensorOrisTaSa_', 'calibrated'),
                            ('SensorOrisTaSaOnlyGlobal_', 'global')):
        stream = read_sensor_stream(find(demo_dir, prefix + '*.dat'))
        assert stream.variant == variant
        assert stream.names == ('lknee_lankle', 'rknee_rankle', 'chest_neck', 'lwrist_lhand',
                                'rwrist_rhand')
        assert list(stream.joint_ids) == [10, 13, 1, 5, 8]
        np.testing.assert_allclose(stream.quaternions, expected[variant], atol=1e-8)
        assert stream.num_frames == 80 and stream.num_sensors == 5


@pytest.mark.parametrize('line, names, ids', [
    ('lankle 556 lankle 1032 neck 134 lwrist 432 rlwrist 916',
     ('lankle', 'lankle_2', 'neck', 'lwrist', 'rlwrist'), [556, 1032, 134, 432, 916]),
    ('lknee lankle 15 rknee lankle 20 chest neck 22 lwrist lhand 6 rlwrist lhand 11',
     ('lknee_lankle', 'rknee_lankle', 'chest_neck', 'lwrist_lhand', 'rlwrist_lhand'),
     [15, 20, 22, 6, 11]),
])
def test_both_header_forms_from_the_format_description(tmp_path, line, names, ids):
    text = f'Numframes: 2 NumSensors 5\n{line}\n' + '\n'.join([' '.join([Q1] * 5)] * 2) + '\n'
    stream = read_sensor_stream(write(tmp_path, text))
    assert stream.names == names
    assert list(stream.joint_ids) == ids


def test_name_sanitising_rules():
    assert sanitize_sensor_names(['L-Knee  (left)', '3d', '---', 'Neck', 'neck', 'NECK']) == [
        'l_knee_left', 'sensor2', 'sensor3', 'neck', 'neck_2', 'neck_3']


def test_suffix_does_not_collide_with_a_literal_name():
    assert sanitize_sensor_names(['a', 'a', 'a_2']) == ['a', 'a_3', 'a_2']


@pytest.mark.parametrize('name, variant', [
    ('SensorOrisTaSaOnlyGlobal_ab.dat', 'global'), ('SensorOrisTaSa_ab.dat', 'calibrated'),
    ('SensorOrisTa_ab.dat', 'aligned'), ('sensororistasa.dat', 'calibrated'),
    ('SensorOris.dat', None)])
def test_variant_by_longest_prefix(name, variant):
    assert variant_of(name) == variant


def test_quaternions_are_stored_w_first(tmp_path):
    text = 'Numframes: 1 NumSensors 2\na 1 b 2\n' + Q1 + ' ' + Q2 + '\n'
    stream = read_sensor_stream(write(tmp_path, text))
    np.testing.assert_array_equal(stream.quaternions[0], [[1, 0, 0, 0], [0.5, 0.5, 0.5, 0.5]])


def test_slightly_off_norms_are_normalised_with_one_warning(tmp_path):
    text = 'Numframes: 2 NumSensors 1\na 1\n1.005 0 0 0\n0 1.004 0 0\n'
    stream = read_sensor_stream(write(tmp_path, text))
    np.testing.assert_allclose(np.linalg.norm(stream.quaternions, axis=2), 1.0)
    assert len(stream.warnings) == 1
    assert stream.warnings[0].what.startswith('2 quaternions had norms off by more than 0.001')
    assert 'SensorOrisTaSa_x.dat' in str(stream.warnings[0])


@pytest.mark.parametrize('frame_line, message', [
    ('1 0 0 0 1.1 0 0 0', r':4: frame 1: sensor 2 \(b\): quaternion .* has norm 1\.1'),
    ('1 0 0 0 0 0 0 0', r':4: frame 1: sensor 2 \(b\): quaternion .* is zero'),
    ('1 0 0 0 nan 0 0 0', r":4: frame line: token 5 'nan' is not a finite number"),
    ('1 0 0 0 0 1 0', r':4: frame line: expected 8 numbers .* found 7'),
    ('1 0 0 0 one 0 0 0', r":4: frame line: token 5 'one' is not a number"),
])
def test_bad_frames_name_file_line_and_sensor(tmp_path, frame_line, message):
    text = f'Numframes: 2 NumSensors 2\na 1 b 2\n{Q1} {Q1}\n{frame_line}\n'
    with pytest.raises(SensorFormatError, match=r'SensorOrisTaSa_x\.dat' + message):
        read_sensor_stream(write(tmp_path, text))


def test_numframes_larger_than_the_lines_present(tmp_path):
    text = f'Numframes: 5 NumSensors 1\na 1\n{Q1}\n{Q1}\n'
    with pytest.raises(SensorFormatError, match=r':4: Numframes is 5 but only 2 frame lines'):
        read_sensor_stream(write(tmp_path, text))


def test_extra_frame_lines(tmp_path):
    text = f'Numframes: 1 NumSensors 1\na 1\n{Q1}\n{Q1}\n'
    with pytest.raises(SensorFormatError, match=r':4: Numframes is 1 but more frame lines'):
        read_sensor_stream(write(tmp_path, text))


@pytest.mark.parametrize('text, message', [
    ('', 'file is empty'),
    ('Frames 3 Sensors 1\n', r':1: header "Numframes: N NumSensors S" expected'),
    ('Numframes: x NumSensors 1\n', r":1: .*numframes 'x' is not an integer"),
    ('Numframes: 1 NumSensors 2\na 1\n', r':2: sensor line .* found 1 sensors, the header says 2'),
    ('Numframes: 1 NumSensors 1\na 1 b\n', r":2: sensor line .* 'b' at the end has no joint id"),
])
def test_bad_headers(tmp_path, text, message):
    with pytest.raises(SensorFormatError, match=message):
        read_sensor_stream(write(tmp_path, text))


def test_crlf_tabs_and_colon_variants(tmp_path):
    text = f'Numframes 1 NumSensors: 1\r\nleft\tknee\t3\r\n{Q2}\r\n'.replace(' ', '\t')
    stream = read_sensor_stream(write(tmp_path, text))
    assert stream.names == ('left_knee',) and list(stream.joint_ids) == [3]
