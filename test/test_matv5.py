"""Our MAT v5 reader returns what scipy.io.loadmat returns, and the batch layout fit equals
the per-frame one."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from mpi08_ros.dataset import SilhouetteError, matv5, read_silhouettes, rle
from mpi08_ros.demo import writers


def _cells(values) -> np.ndarray:
    cells = np.empty((1, len(values)), dtype=object)
    for k, value in enumerate(values):
        cells[0, k] = value
    return cells


CONTENTS = {
    'double_scalar': 9.0,
    'int_row': np.arange(7, dtype=np.int16).reshape(1, -1),
    'uint_matrix': np.arange(12, dtype=np.uint32).reshape(3, 4),
    'single': np.float32([[1.5, -2.0]]),
    'logical': np.array([[True, False, True]]),
    'complex': np.array([[1 + 2j, 3 - 1j]]),
    'empty': np.zeros((0, 0)),
    'cells': _cells([np.arange(5.0).reshape(1, -1), np.zeros((0, 0)),
                     np.arange(6, dtype=np.uint8).reshape(2, 3),
                     np.array([[1 + 1j]]), np.array([[True]])]),
}


@pytest.mark.parametrize('compression', [True, False])
def test_variables_equal_scipy_loadmat(compression):
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, CONTENTS, do_compression=compression)
    data = buffer.getvalue()
    ours = matv5.read_variables(data, Path('x.mat'), set(CONTENTS), 1 << 24)
    theirs = scipy.io.loadmat(io.BytesIO(data), squeeze_me=False, struct_as_record=True)
    assert set(ours) == set(CONTENTS)
    for name in CONTENTS:
        mine, reference = ours[name], theirs[name]
        assert (mine.dtype, mine.shape) == (reference.dtype, reference.shape), name
        if mine.dtype == object:
            for a, b in zip(mine.reshape(-1), reference.reshape(-1)):
                assert (a.dtype, a.shape) == (b.dtype, b.shape), name
                np.testing.assert_array_equal(a, b)
        else:
            np.testing.assert_array_equal(mine, reference)


def test_cells_in_compact_integer_storage_read_like_doubles(tmp_path):
    # MATLAB may store a double cell's integers as uint8/int16 data: the values are read
    # as the class (double), so the file decodes as if stored in full.
    masks = (np.random.default_rng(3).random((4, 9, 7)) > 0.5).astype(np.uint8) * 255
    streams = writers.encode_masks(masks, 'A', 'column')
    compact = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    cells = _cells([np.asarray(s, dtype=np.uint8 if k % 2 else np.int16).reshape(1, -1)
                    for k, s in enumerate(streams)])
    scipy.io.savemat(compact, {'frameHeight': 9.0, 'frameWidth': 7.0, 'nframes': 4.0,
                               'samplingRate': 40.0, 'frameRLE': cells})
    silhouettes = read_silhouettes(compact)
    np.testing.assert_array_equal(np.stack([silhouettes.mask(i) for i in range(4)]), masks)


def test_first_bad_cell_is_named(tmp_path):
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    good = np.array([[0.0, 63.0]])
    scipy.io.savemat(path, {'frameHeight': 9.0, 'frameWidth': 7.0, 'nframes': 4.0,
                            'samplingRate': 40.0,
                            'frameRLE': _cells([good, good, np.array([[0.5, 62.5]]), good])})
    with pytest.raises(SilhouetteError, match='frame 2: run lengths are not integers'):
        read_silhouettes(path)


def test_batch_layout_fit_equals_the_per_frame_fit():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        streams = []
        for _ in range(int(rng.integers(1, 6))):
            n = int(rng.integers(0, 8))
            kind = int(rng.integers(0, 3))
            values = (rng.integers(-1, 5, n) if kind == 0 else
                      rng.choice([0, 1, 255, 3], n) if kind == 1 else rng.integers(0, 4, n))
            streams.append(values.astype(np.int64))
        total = int(rng.integers(0, 12))
        offsets = np.concatenate([[0], np.cumsum([s.size for s in streams])]).astype(np.int64)
        values = np.concatenate(streams).astype(np.int64)
        fits = rle.fitting_layouts_batch(values, offsets, total)
        for frame, stream in enumerate(streams):
            expected = sum(rle.LAYOUT_BITS[name] for name in rle.fitting_layouts(stream, total))
            assert fits[frame] == expected, (stream, total)
