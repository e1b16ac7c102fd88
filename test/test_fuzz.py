"""Property-based fuzzing: every parser either parses or raises DatasetError.

Arbitrary bytes and mutations of small valid files (flipped, deleted, repeated
and inserted bytes, hostile tokens) are fed to each reader; any other exception
is a bug. ``make test`` runs a short pass; ``make fuzz`` runs 100 000 examples
per parser (HYPOTHESIS_PROFILE=fuzz).
"""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mpi08_ros.dataset import (
    DatasetError,
    read_camera,
    read_mesh,
    read_sensor_header,
    read_sensor_stream,
    read_silhouette_header,
    read_silhouettes,
    rle,
)
from mpi08_ros.demo import writers

MESH = (b'4 2 2 2\n0 0 0 1 0.5 2 0.5\n1 0 0 1 1.0 2 0\n0 1 0 2 1.0 1 0\n'
        b'0 0 1 1 0.25 2 0.75\n1 2 3\n2 3 4\n1 0 0 0 1 0 0 0 0\n2 0 1 0 0 1 0 1 1\n')
SENSORS = (b'Numframes: 2 NumSensors 2\nlknee lankle 15 neck 3\n'
           b'1 0 0 0 0.5 0.5 0.5 0.5\n0 1 0 0 0 0 1 0\n')
CAMERA = (b'P\n1000 0 500 0\n0 1000 400 0\n0 0 1 3000\n\nK\n1000 0 500\n0 1000 400\n0 0 1\n\n'
          b'M\n1 0 0 0\n0 1 0 0\n0 0 1 3000\n0 0 0 1\n')
TOKENS = [b' -1 ', b' nan ', b' inf ', b'1e309', b' 99999999999999999999 ', b'\x00', b'\xff\xfe',
          b'\r\n', b'\t', b' 0 ', b' 1.5 ', b':', b'P\n', b'K\n', b'M\n', b'\n\n', b'-0']


def _masks():
    rng = np.random.default_rng(3)
    masks = (rng.random((3, 5, 4)) > 0.5).astype(np.uint8) * 255
    masks[:, 0, 0] = 0
    return masks


def _silhouette_seeds() -> dict[str, bytes]:
    folder = Path(tempfile.mkdtemp(prefix='mpi08_fuzz_seed_'))
    streams = writers.encode_masks(_masks(), 'A', 'column')
    seeds = {}
    for name, write in (('dat', lambda p: writers.write_silhouettes_dat(p, streams, 5, 4, 40.0)),
                        ('mat', lambda p: writers.write_silhouettes_mat(p, streams, 5, 4, 40.0)),
                        ('mat73', lambda p: writers.write_silhouettes_mat(p, streams, 5, 4, 40.0,
                                                                          version='7.3'))):
        path = folder / f'MPI_xx_seq_01_40_00.{"dat" if name == "dat" else "mat"}'
        write(path)
        seeds[name] = path.read_bytes()
    return seeds


SEEDS = _silhouette_seeds()
WORKDIR = Path(tempfile.mkdtemp(prefix='mpi08_fuzz_'))


@st.composite
def mutated(draw, seed: bytes):
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(['flip', 'delete', 'repeat', 'insert', 'truncate', 'token']))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == 'flip' and data:
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == 'delete':
            del data[at:at + draw(st.integers(1, 64))]
        elif op == 'repeat':
            piece = data[at:at + draw(st.integers(1, 64))]
            data[at:at] = piece * draw(st.integers(1, 4))
        elif op == 'insert':
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif op == 'truncate':
            del data[at:]
        else:
            data[at:at] = draw(st.sampled_from(TOKENS))
    return bytes(data)


def inputs(seed: bytes):
    return st.one_of(st.binary(max_size=2048), mutated(seed))


def must_parse_or_refuse(parse, data: bytes) -> None:
    try:
        parse(data)
    except DatasetError:
        pass


@given(inputs(MESH))
def test_mesh_parser(data):
    must_parse_or_refuse(lambda d: read_mesh(io.BytesIO(d)), data)


@given(inputs(SENSORS))
def test_sensor_parser(data):
    must_parse_or_refuse(lambda d: read_sensor_stream(io.BytesIO(d)), data)


@given(inputs(CAMERA))
def test_camera_parser(data):
    must_parse_or_refuse(lambda d: read_camera(io.BytesIO(d)), data)


def _silhouette_file(kind: str):
    def parse(data: bytes) -> None:
        path = WORKDIR / f'MPI_xx_seq_01_40_00.{"dat" if kind == "dat" else "mat"}'
        path.write_bytes(data)
        silhouettes = read_silhouettes(path)
        for frame in range(silhouettes.num_frames):
            mask = silhouettes.mask(frame)
            assert mask.shape == (silhouettes.height, silhouettes.width)
    return parse


@given(inputs(SEEDS['dat']))
def test_silhouette_dat_parser(data):
    must_parse_or_refuse(_silhouette_file('dat'), data)


@given(inputs(SEEDS['mat']))
def test_silhouette_mat_parser(data):
    must_parse_or_refuse(_silhouette_file('mat'), data)


@given(mutated(SEEDS['mat73']))
def test_silhouette_mat73_parser(data):
    must_parse_or_refuse(_silhouette_file('mat73'), data)


def _header_file(kind: str):
    """The header-only reader refuses or reads, and agrees with the full read."""
    def parse(data: bytes) -> None:
        path = WORKDIR / f'MPI_xx_seq_01_40_00.{"dat" if kind == "dat" else "mat"}'
        path.write_bytes(data)
        header = read_silhouette_header(path)
        try:
            full = read_silhouettes(path)
        except DatasetError:
            return  # the header does not check the runs
        assert (header.height, header.width, header.num_frames, header.sampling_rate) == (
            full.height, full.width, full.num_frames, full.sampling_rate)
    return parse


@given(inputs(SEEDS['dat']))
def test_silhouette_dat_header(data):
    must_parse_or_refuse(_header_file('dat'), data)


@given(inputs(SEEDS['mat']))
def test_silhouette_mat_header(data):
    must_parse_or_refuse(_header_file('mat'), data)


@given(mutated(SEEDS['mat73']))
def test_silhouette_mat73_header(data):
    must_parse_or_refuse(_header_file('mat73'), data)


@given(inputs(SENSORS))
def test_sensor_header(data):
    def parse(data: bytes) -> None:
        path = WORKDIR / 'SensorOrisTaSa_xx.dat'
        path.write_bytes(data)
        counts = read_sensor_header(path)
        try:
            stream = read_sensor_stream(path)
        except DatasetError:
            return
        assert counts == (stream.num_frames, stream.num_sensors)
    must_parse_or_refuse(parse, data)


@given(stream=st.lists(st.integers(-3, 40), max_size=30), height=st.integers(1, 6),
       width=st.integers(1, 6), order=st.sampled_from(rle.ORDERS))
def test_rle_decoder_on_arbitrary_streams(stream, height, width, order):
    runs = np.array(stream, dtype=np.int64)
    for layout in rle.fitting_layouts(runs, height * width):
        mask = rle.decode(runs, layout, height, width, order)
        assert mask.shape == (height, width)
        assert set(np.unique(mask)) <= {0, 255}
    rle.describe_sums(runs, height * width, height, width)
