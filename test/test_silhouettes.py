"""Silhouette files: .mat v5/v7.3 and .dat read the same; detection per file; errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import find

from mpi08_ros.dataset import SilhouetteError, read_silhouettes
from mpi08_ros.dataset.silhouettes import parse_silhouette_name
from mpi08_ros.demo import writers


def masks_of(silhouettes):
    return np.stack([silhouettes.mask(i) for i in range(silhouettes.num_frames)])


def random_masks(count=6, height=9, width=7, seed=1):
    rng = np.random.default_rng(seed)
    masks = (rng.random((count, height, width)) > 0.6).astype(np.uint8) * 255
    masks[:, 0, 0] = 0  # background in the corner, as in real silhouettes
    return masks


def test_name_components():
    name = parse_silhouette_name('MPI_ab_walk_fast_03_40_07.mat')
    assert (name.actor, name.sequence, name.take, name.frame_rate, name.view) == (
        'ab', 'walk_fast', '03', 40, 7)
    assert name.take_id == 'ab_walk_fast_03'
    assert parse_silhouette_name('MPI_ab_40_07.mat') is None


def test_mat_and_dat_twins_decode_identically(demo_dir):
    mat = read_silhouettes(find(demo_dir, 'MPI_*_00.mat'))
    dat = read_silhouettes(find(demo_dir, 'MPI_*_00.dat'))
    assert (mat.height, mat.width, mat.num_frames, mat.sampling_rate) == (1004, 1004, 80, 40.0)
    assert mat.layout == dat.layout == 'A'
    for frame in range(mat.num_frames):
        np.testing.assert_array_equal(mat.stream(frame), dat.stream(frame))
    mask = mat.mask(40)
    assert mask.dtype == np.uint8 and set(np.unique(mask)) == {0, 255}
    assert 10_000 < np.count_nonzero(mask) < 200_000  # a person-sized region


@pytest.mark.parametrize('layout', ['A', 'B', 'C'])
@pytest.mark.parametrize('order', ['column', 'row'])
@pytest.mark.parametrize('kind', ['mat5', 'mat73', 'dat'])
def test_every_layout_order_and_container_round_trips(tmp_path, layout, order, kind):
    masks = random_masks()
    streams = writers.encode_masks(masks, layout, order)
    path = tmp_path / f'MPI_xx_seq_01_40_02.{"dat" if kind == "dat" else "mat"}'
    if kind == 'dat':
        writers.write_silhouettes_dat(path, streams, 9, 7, 40.0)
    else:
        writers.write_silhouettes_mat(path, streams, 9, 7, 40.0,
                                      version='7.3' if kind == 'mat73' else '5')
    silhouettes = read_silhouettes(path, order=order)
    assert silhouettes.layout == layout and silhouettes.view == 2
    np.testing.assert_array_equal(masks_of(silhouettes), masks)


def test_forced_layout_overrides_detection(tmp_path):
    masks = random_masks()
    masks[:, 0, 0] = 255  # A streams now start with a 0 run: A and B both fit
    streams = writers.encode_masks(masks, 'A', 'column')
    path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    writers.write_silhouettes_dat(path, streams, 9, 7, 40.0)
    assert read_silhouettes(path).layout == 'B'  # the rule: B when both fit every frame
    forced = read_silhouettes(path, layout='A')
    np.testing.assert_array_equal(masks_of(forced), masks)


def test_frames_fitting_no_single_layout_fall_back_per_frame(tmp_path):
    masks = random_masks(count=4)
    streams = [rle_stream for rle_stream in writers.encode_masks(masks[:2], 'A', 'column')]
    streams += writers.encode_masks(masks[2:], 'C', 'column')
    path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    writers.write_silhouettes_dat(path, streams, 9, 7, 40.0)
    silhouettes = read_silhouettes(path)
    assert silhouettes.layout == 'per-frame'
    assert silhouettes.layouts == ('A', 'A', 'C', 'C')
    assert 'detected per frame' in silhouettes.warnings[0].what
    np.testing.assert_array_equal(masks_of(silhouettes), masks)


def test_lenient_dat_headers(tmp_path):
    masks = random_masks(count=2)
    streams = writers.encode_masks(masks, 'A', 'column')
    lines = ['frameHeight: 9', 'frameWidth\t7', 'nframes = 2', 'sampling Rate 40']
    lines += ['\t'.join(str(v) for v in s) for s in streams]
    path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    path.write_text('\r\n'.join(lines) + '\r\n', newline='')
    np.testing.assert_array_equal(masks_of(read_silhouettes(path)), masks)


def write_dat(tmp_path, header, frames):
    path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    path.write_text('\n'.join(header + frames) + '\n')
    return path


HEADER = ['frameHeight 2', 'frameWidth 3', 'nframes 2', 'samplingRate 40']


@pytest.mark.parametrize('header, frames, message', [
    (HEADER, ['6', '2 3 2'], r':6: frame 1: no RLE layout fits: runs sum to 7'),
    (HEADER, ['6', '2 -3 7'], r':6: frame 1: no RLE layout fits: negative run length -3'),
    (HEADER, ['6'], r': nframes is 2 but the file has 1 frame lines'),
    (HEADER[1:], ['6', '6'], r': missing frameHeight'),
    (['frameHeight 0'] + HEADER[1:], ['6', '6'], r': frameHeight must be a positive number'),
    (HEADER, ['6', '3 x 3'], r":6: run lengths: token 2 'x' is not a number"),
    (['colour 3'] + HEADER, ['6', '6'], r":1: unknown header key 'colour'"),
])
def test_bad_dat_files(tmp_path, header, frames, message):
    with pytest.raises(SilhouetteError, match=r'MPI_xx_seq_01_40_00\.dat' + message):
        read_silhouettes(write_dat(tmp_path, header, frames))


def test_forced_layout_that_does_not_fit(tmp_path):
    path = write_dat(tmp_path, HEADER, ['0 6', '1 2 3'])
    with pytest.raises(SilhouetteError, match=r'frame 1: runs do not fit RLE layout B'):
        read_silhouettes(path, layout='B')


def test_oversized_image_is_refused(tmp_path):
    header = ['frameHeight 100000', 'frameWidth 100000', 'nframes 1', 'samplingRate 40']
    with pytest.raises(SilhouetteError, match='exceeds the .* pixel limit'):
        read_silhouettes(write_dat(tmp_path, header, ['10000000000']))


def test_corrupt_mat(tmp_path):
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    path.write_bytes(np.random.default_rng(0).bytes(4000))
    with pytest.raises(SilhouetteError, match=r'MPI_xx_seq_01_40_00\.mat: not a'):
        read_silhouettes(path)


def test_mat_with_the_wrong_variables(tmp_path):
    import scipy.io

    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    scipy.io.savemat(path, {'frameHeight': 2.0, 'images': np.zeros((2, 3))})
    with pytest.raises(SilhouetteError, match='missing frameWidth, nframes, samplingRate, '
                       'frameRLE'):
        read_silhouettes(path)


def test_mat_nframes_must_match_the_cells(tmp_path):
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    writers.write_silhouettes_mat(path, [np.array([6])] * 3, 2, 3, 40.0)
    import scipy.io

    contents = scipy.io.loadmat(path)
    contents['nframes'] = 5.0
    scipy.io.savemat(path, {k: v for k, v in contents.items() if not k.startswith('__')})
    with pytest.raises(SilhouetteError, match='nframes is 5 but frameRLE has 3 cells'):
        read_silhouettes(path)


def test_v73_dangling_reference(tmp_path):
    import h5py

    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    writers.write_silhouettes_mat(path, [np.array([6]), np.array([2, 4])], 2, 3, 40.0,
                                  version='7.3')
    with h5py.File(path, 'r') as handle:
        offset = handle['frameRLE'].id.get_offset()  # raw bytes of the reference array
    data = bytearray(path.read_bytes())
    data[offset + 8:offset + 16] = (0x7777777).to_bytes(8, 'little')  # frame 1 -> nowhere
    path.write_bytes(bytes(data))
    with pytest.raises(SilhouetteError, match=r'frame 1: frameRLE cell holds a dangling '
                       r'reference'):
        read_silhouettes(path)


def test_truncated_compressed_mat(tmp_path):
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    writers.write_silhouettes_mat(path, writers.encode_masks(random_masks(), 'A', 'column'),
                                  9, 7, 40.0)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) - 40])
    with pytest.raises(SilhouetteError, match=r'truncated \.mat'):
        read_silhouettes(path)


def test_long_takes_spill_runs_to_a_temporary_file(tmp_path, monkeypatch):
    from mpi08_ros.dataset import runstore

    monkeypatch.setattr(runstore, 'MAX_RESIDENT_BYTES', 200)
    masks = random_masks(count=30)
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    writers.write_silhouettes_mat(path, writers.encode_masks(masks, 'A', 'column'), 9, 7, 40.0)
    silhouettes = read_silhouettes(path)
    assert silhouettes.runs.spilled
    np.testing.assert_array_equal(masks_of(silhouettes), masks)


def test_decompression_bomb_is_refused_before_scipy(tmp_path, monkeypatch):
    from mpi08_ros.dataset import silhouettes as module

    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    writers.write_silhouettes_mat(path, [np.zeros(50_000)] * 4, 2, 3, 40.0)
    monkeypatch.setattr(module, 'MAX_INFLATED_BYTES', 100_000)
    with pytest.raises(SilhouetteError, match='inflate to more than 100000 bytes'):
        read_silhouettes(path)


def test_v73_links_and_external_storage_are_not_followed(tmp_path):
    import h5py

    outside = tmp_path / 'outside.h5'
    with h5py.File(outside, 'w') as handle:
        handle['frameRLE'] = np.zeros((1, 1))
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    writers.write_silhouettes_mat(path, [np.array([63])], 9, 7, 40.0, version='7.3')
    with h5py.File(path, 'r+') as handle:
        del handle['frameRLE']
        handle['frameRLE'] = h5py.ExternalLink(str(outside), 'frameRLE')
    with pytest.raises(SilhouetteError, match='frameRLE is a link .*ExternalLink.*not followed'):
        read_silhouettes(path)
    with h5py.File(path, 'r+') as handle:
        del handle['frameRLE']
        handle.create_dataset('frameRLE', shape=(1, 1), dtype='f8',
                              external=[(str(outside), 0, 8)])
    with pytest.raises(SilhouetteError, match='external file'):
        read_silhouettes(path)


def test_matlab_objects_in_cells_are_refused(tmp_path):
    import scipy.io

    cells = np.empty((1, 1), dtype=object)
    cells[0, 0] = np.empty((1, 1), dtype=object)  # a nested cell instead of numbers
    cells[0, 0][0, 0] = np.array([[63.0]])
    path = tmp_path / 'MPI_xx_seq_01_40_00.mat'
    scipy.io.savemat(path, {'frameHeight': 9.0, 'frameWidth': 7.0, 'nframes': 1.0,
                            'samplingRate': 40.0, 'frameRLE': cells})
    with pytest.raises(SilhouetteError, match='frame 0: frameRLE cell holds a nested cell'):
        read_silhouettes(path)


def test_dat_headers_matlab_style_and_without_keys(tmp_path):
    masks = random_masks(count=3)
    streams = writers.encode_masks(masks, 'A', 'column')
    frames = [' '.join(str(v) for v in s) for s in streams]
    for header in (['frameHeight = 9;', 'frameWidth = 7;', 'nframes = 3;', 'samplingRate = 40;'],
                   ['frameHeight 9 frameWidth 7', 'nframes 3 samplingRate 40'],
                   ['9 7 3 40']):
        path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
        path.write_text('\n'.join(header + frames) + '\n')
        silhouettes = read_silhouettes(path)
        assert (silhouettes.height, silhouettes.width, silhouettes.sampling_rate) == (9, 7, 40.0)
        np.testing.assert_array_equal(masks_of(silhouettes), masks)


def test_dat_lines_are_decoded_as_utf8_then_latin1(tmp_path):
    # UTF-8 comments and a no-break space (U+00A0) between pairs and after a value: read
    # as Latin-1 the space's first byte would stick to the numbers ('9Â').
    masks = random_masks(count=2)
    streams = writers.encode_masks(masks, 'A', 'column')
    lines = ['# Silhouetten für Kamera 0 — Größe 9×7', 'frameHeight 9\u00a0frameWidth 7',
             '% überprüft', 'nframes 2\u00a0', 'samplingRate: 40']
    lines += [' '.join(str(v) for v in s) for s in streams]
    path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    path.write_bytes(('\n'.join(lines) + '\n').encode('utf-8'))
    silhouettes = read_silhouettes(path)
    assert (silhouettes.height, silhouettes.width, silhouettes.num_frames) == (9, 7, 2)
    np.testing.assert_array_equal(masks_of(silhouettes), masks)


@pytest.mark.parametrize('encoding', ['utf-8', 'latin-1'])
def test_dat_header_keys_are_named_as_written(tmp_path, encoding):
    # A line that is not UTF-8 falls back to Latin-1, line by line.
    path = tmp_path / 'MPI_xx_seq_01_40_00.dat'
    path.write_bytes('# ok\nHöhe 9\nframeWidth 7\n'.encode(encoding))
    with pytest.raises(SilhouetteError, match=r"\.dat:2: unknown header key 'Höhe'"):
        read_silhouettes(path)
