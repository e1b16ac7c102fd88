"""The shared text helpers: one lenient key/value header parser for every header."""

from __future__ import annotations

import pytest

from mpi08_ros.dataset import read_sensor_stream, read_silhouettes
from mpi08_ros.dataset._text import HeaderPair, header_pairs

KEYS = {'numframes': 'numframes', 'numsensors': 'numsensors', 'samplingrate': 'samplingRate'}


@pytest.mark.parametrize('line, expected', [
    ('Numframes: 406 NumSensors 5', [('numframes', '406'), ('numsensors', '5')]),
    ('Numframes 406 NumSensors: 5', [('numframes', '406'), ('numsensors', '5')]),
    ('Numframes = 406; NumSensors = 5;', [('numframes', '406'), ('numsensors', '5')]),
    ('sampling Rate 40, Num_frames : 3', [('samplingRate', '40'), ('numframes', '3')]),
    ('Numframes: x', [('numframes', 'x')]),  # a bad value is still the key's value
])
def test_header_pairs_forms(line, expected):
    pairs = list(header_pairs(line.split(), KEYS))
    assert [(pair.key, pair.value) for pair in pairs] == expected
    assert all(pair.exact for pair in pairs)


def test_header_pairs_keep_what_callers_judge():
    assert list(header_pairs('the Numframes 4 colour 3 NumSensors'.split(), KEYS)) == [
        HeaderPair('numframes', 'the Numframes', '4', exact=False),
        HeaderPair(None, 'colour', '3', exact=False),
        HeaderPair('numsensors', 'NumSensors', None, exact=True),
    ]
    # A key right after a key has no value; a value without words has no key.
    assert list(header_pairs('Numframes NumSensors 5 7'.split(), KEYS)) == [
        HeaderPair('numframes', 'Numframes', None, exact=True),
        HeaderPair('numsensors', 'NumSensors', '5', exact=True),
        HeaderPair(None, '', '7', exact=False),
    ]


def test_header_pairs_on_a_long_junk_line():
    junk = ['_', 'frame', 'Numframes', '4', 'sampling'] * 40_000  # quick: about a second
    pairs = list(header_pairs(junk + ['_'] * 100_000, KEYS))
    assert len(pairs) == 40_001 and pairs[-1].value is None
    assert pairs[0] == HeaderPair('numframes', '_ frame Numframes', '4', exact=False)


Q = '1 0 0 0'


@pytest.mark.parametrize('form', ['{} {}', '{}: {}', '{} = {};', '{}\t:\t{},'])
def test_one_parser_serves_both_headers(tmp_path, form):
    sensors = tmp_path / 'SensorOrisTaSa_x.dat'
    sensors.write_text(' '.join([form.format('Numframes', 2), form.format('Num Sensors', 1)]) +
                       f'\nneck 3\n{Q}\n{Q}\n')
    assert read_sensor_stream(sensors).quaternions.shape == (2, 1, 4)
    silhouettes = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    silhouettes.write_text(' '.join([form.format('frameHeight', 2), form.format('frameWidth', 3)]) +
                           '\n' + ' '.join([form.format('nframes', 2),
                                            form.format('sampling Rate', 40)]) + '\n6\n6\n')
    read = read_silhouettes(silhouettes)
    assert (read.height, read.width, read.num_frames, read.sampling_rate) == (2, 3, 2, 40.0)
