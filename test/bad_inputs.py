"""A corpus of broken takes, each made from a valid small take by one change.

Every case says what a user must be told: the file (and line or frame) named
on stderr, and whether it is an error (exit 1) or only a warning (exit 0).
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from mpi08_ros.demo import writers

TAKE = 'demo_walk_01'
MESH = 'InputFiles/MeshModel.dat'
SENSOR = f'PriorFiles/SensorOrisTaSa_{TAKE}.dat'
PROJ = 'InputFiles/ProjectionMatrices/proj01.dat'
MAT = f'Silhouettes/MPI_{TAKE}_40_02.mat'
DAT = f'Silhouettes/MPI_{TAKE}_40_02.dat'


@dataclass(frozen=True)
class Case:
    """One broken take.

    Attributes:
        name: test id.
        make: changes a copy of the valid take in place.
        names: regex that stderr must match (file, line or frame).
        error: True for exit 1, False for a warning with exit 0.
    """

    name: str
    make: Callable[[Path], None]
    names: str
    error: bool = True


def _lines(root: Path, relative: str) -> list[str]:
    return (root / relative).read_text().splitlines()


def _write(root: Path, relative: str, lines: list[str]) -> None:
    (root / relative).write_text('\n'.join(lines) + '\n')


def _edit_line(relative: str, number: int, change: Callable[[str], str]):
    def make(root: Path) -> None:
        lines = _lines(root, relative)
        lines[number - 1] = change(lines[number - 1])
        _write(root, relative, lines)
    return make


def _only_dat(root: Path) -> None:
    """Remove the .mat twins so the .dat files are read."""
    for path in (root / 'Silhouettes').glob('*.mat'):
        path.unlink()


def _dat_frames(change: Callable[[list[str]], list[str]]):
    def make(root: Path) -> None:
        _only_dat(root)
        lines = _lines(root, DAT)
        _write(root, DAT, lines[:4] + change(lines[4:]))
    return make


def _dat_header(change: Callable[[list[str]], list[str]]):
    def make(root: Path) -> None:
        _only_dat(root)
        lines = _lines(root, DAT)
        _write(root, DAT, change(lines[:4]) + lines[4:])
    return make


def _mat(**variables):
    def make(root: Path) -> None:
        import scipy.io

        path = root / MAT
        contents = {k: v for k, v in scipy.io.loadmat(path).items() if not k.startswith('__')}
        for name, value in variables.items():
            if value is None:
                contents.pop(name, None)
            else:
                contents[name] = value
        scipy.io.savemat(path, contents)
        (root / DAT).unlink()
    return make


def _random_mat(root: Path) -> None:
    (root / MAT).write_bytes(np.random.default_rng(7).bytes(5000))
    (root / DAT).unlink()


def _v73_dangling(root: Path) -> None:
    import h5py

    from mpi08_ros.dataset import read_silhouettes

    original = read_silhouettes(root / MAT)
    streams = [np.asarray(original.stream(i)) for i in range(original.num_frames)]
    writers.write_silhouettes_mat(root / MAT, streams, original.height, original.width, 40.0,
                                  version='7.3')
    with h5py.File(root / MAT, 'r') as handle:
        offset = handle['frameRLE'].id.get_offset()
    data = bytearray((root / MAT).read_bytes())
    data[offset + 8 * 5:offset + 8 * 6] = (0x7777777).to_bytes(8, 'little')  # frame 5
    (root / MAT).write_bytes(bytes(data))
    (root / DAT).unlink()


def _mat_bomb(root: Path) -> None:
    """A v5 .mat whose compressed variable inflates to 600 MB of zeros."""
    header = b'MATLAB 5.0 MAT-file, crafted'.ljust(116, b' ') + b'\x00' * 8 + b'\x00\x01IM'
    compressor = zlib.compressobj(9)
    body = compressor.compress(struct.pack('<II', 14, 600 << 20))
    block = bytes(1 << 20)
    for _ in range(600):
        body += compressor.compress(block)
    body += compressor.flush()
    (root / MAT).write_bytes(header + struct.pack('<II', 15, len(body)) + body)
    (root / DAT).unlink()


def _mat_cell_count_bomb(root: Path) -> None:
    """An uncompressed .mat whose frameRLE claims 400 million cells in 300 bytes."""
    import io

    import scipy.io

    cells = np.empty((1, 2), dtype=object)
    cells[0, 0], cells[0, 1] = np.array([[19200.0]]), np.array([[19200.0]])
    buffer = io.BytesIO()
    scipy.io.savemat(buffer, {'frameHeight': 120.0, 'frameWidth': 160.0, 'nframes': 2.0,
                              'samplingRate': 40.0, 'frameRLE': cells}, do_compression=False)
    data = bytearray(buffer.getvalue())
    dims = data.find(struct.pack('<IIii', 5, 8, 1, 2))
    data[dims + 8:dims + 16] = struct.pack('<ii', 1, 400_000_000)
    (root / MAT).write_bytes(bytes(data))
    (root / DAT).unlink()


def _second_take(root: Path) -> None:
    for path in sorted((root / 'Silhouettes').glob('*.mat')):
        target = path.with_name(path.name.replace('_walk_01_', '_walk_02_'))
        target.write_bytes(path.read_bytes())


def _empty_directory(root: Path) -> None:
    import shutil

    for child in root.iterdir():
        shutil.rmtree(child) if child.is_dir() else child.unlink()


def _symlink_loop(root: Path) -> None:
    os.symlink(root / 'InputFiles', root / 'InputFiles' / 'ProjectionMatrices' / 'again')


def _directory_file(root: Path) -> None:
    (root / PROJ).unlink()
    (root / PROJ).mkdir()


def _no_matching_views(root: Path) -> None:
    for path in (root / 'InputFiles' / 'ProjectionMatrices').iterdir():
        path.rename(path.with_name(path.name.replace('proj0', 'proj1')))


def _unmatched_view(root: Path) -> None:
    (root / PROJ).unlink()


CASES: list[Case] = [
    Case('empty_mesh', lambda r: (r / MESH).write_text(''), r'MeshModel\.dat: file is empty'),
    Case('truncated_mesh', lambda r: _write(r, MESH, _lines(r, MESH)[:500]),
         r'MeshModel\.dat:500: truncated'),
    Case('mesh_extra_trailing_data', lambda r: _write(r, MESH, _lines(r, MESH) + ['1 2 3']),
         r'MeshModel\.dat:\d+: extra data'),
    Case('mesh_absurd_counts', _edit_line(MESH, 1, lambda _: '900000000000 900000000 50 2'),
         r'MeshModel\.dat:\d+: truncated: the header declares 900000000000 vertices'),
    Case('mesh_non_numeric', _edit_line(MESH, 20, lambda line: 'x' + line),
         r"MeshModel\.dat:20: vertex line .*'x"),
    Case('mesh_face_id_out_of_range', _edit_line(MESH, 1712, lambda _: '1 2 99999'),
         r'MeshModel\.dat:1712: face vertex id out of range'),
    Case('mesh_unknown_skin_joint', _edit_line(MESH, 3, lambda line: ' '.join(
        line.split()[:3] + ['77'] + line.split()[4:])), r'MeshModel\.dat:3: vertex 2: skinning '
         r'joint id 77'),
    Case('mesh_parent_cycle', _edit_line(MESH, 5072, lambda line: ' '.join(
        line.split()[:7] + ['2'] + line.split()[8:])), r'MeshModel\.dat:\d+: joint parents form '
         r'a cycle'),
    Case('mesh_weights_not_one', _edit_line(MESH, 2, lambda line: ' '.join(
        line.split()[:4] + ['0.3'] + line.split()[5:])), r'MeshModel\.dat: 1 of 1710 vertices '
         r'have skinning weights that do not sum to 1', error=False),
    Case('sensor_empty', lambda r: (r / SENSOR).write_text(''),
         r'SensorOrisTaSa_demo_walk_01\.dat: file is empty'),
    Case('sensor_short_frame_line', _edit_line(SENSOR, 7, lambda line: line.rsplit(' ', 1)[0]),
         r'SensorOrisTaSa_demo_walk_01\.dat:7: frame line: expected 20 numbers'),
    Case('sensor_numframes_too_large', _edit_line(SENSOR, 1, lambda _: 'Numframes: 500 '
                                                  'NumSensors 5'),
         r'SensorOrisTaSa_demo_walk_01\.dat:\d+: Numframes is 500 but only 24 frame lines'),
    Case('sensor_nan', _edit_line(SENSOR, 9, lambda line: 'nan ' + line.split(' ', 1)[1]),
         r"SensorOrisTaSa_demo_walk_01\.dat:9: frame line: token 1 'nan'"),
    Case('sensor_zero_quaternion', _edit_line(SENSOR, 10, lambda line: '0 0 0 0 ' + line.split(
        ' ', 4)[4]), r'SensorOrisTaSa_demo_walk_01\.dat:10: frame 7: sensor 1 \(lknee_lankle\): '
         r'quaternion .* is zero'),
    Case('proj_missing_block', lambda r: _write(r, PROJ, _lines(r, PROJ)[:10]),
         r'proj01\.dat: missing matrix block\(s\) M'),
    Case('proj_wrong_shape', _edit_line(PROJ, 2, lambda line: line + ' 7'),
         r'proj01\.dat:2: matrix P must be 3x4, row has 5 numbers'),
    Case('proj_singular_m', lambda r: _write(r, PROJ, _lines(r, PROJ)[:11] + [
        '0 0 0 0', '0 0 0 0', '0 0 0 0', '0 0 0 1']), r'proj01\.dat:\d+: M is singular'),
    Case('proj_non_triangular_k', _edit_line(PROJ, 8, lambda line: '5 ' + line.split(' ', 1)[1]),
         r'proj01\.dat:\d+: K is not upper triangular'),
    Case('proj_binary_garbage', lambda r: (r / PROJ).write_bytes(b'P\n\x00\x01\x02'),
         r'proj01\.dat: is not a text file'),
    Case('runs_do_not_sum', _dat_frames(lambda frames: frames[:3] + [frames[3] + ' 5'] +
                                        frames[4:]),
         r'MPI_demo_walk_01_40_02\.dat:8: frame 3: no RLE layout fits: runs sum to'),
    Case('negative_runs', _dat_frames(lambda frames: ['-5 ' + frames[0]] + frames[1:]),
         r'MPI_demo_walk_01_40_02\.dat:5: frame 0: no RLE layout fits: negative run length'),
    Case('nframes_not_cells', _mat(nframes=30.0), r'MPI_demo_walk_01_40_02\.mat: nframes is 30 '
         r'but frameRLE has 24 cells'),
    Case('frame_height_missing', _mat(frameHeight=None), r'MPI_demo_walk_01_40_02\.mat: missing '
         r'frameHeight'),
    Case('frame_width_zero', _dat_header(lambda header: [header[0], 'frameWidth 0'] +
                                         header[2:]),
         r'MPI_demo_walk_01_40_02\.dat: frameWidth must be a positive number'),
    Case('corrupt_mat', _random_mat, r'MPI_demo_walk_01_40_02\.mat: not a'),
    Case('mat_wrong_variables', _mat(frameRLE=None, images=np.zeros((2, 2))),
         r'MPI_demo_walk_01_40_02\.mat: missing frameRLE'),
    Case('v73_dangling_reference', _v73_dangling, r'MPI_demo_walk_01_40_02\.mat: frame 5: '
         r'frameRLE cell holds a dangling reference'),
    Case('mat_decompression_bomb', _mat_bomb, r'MPI_demo_walk_01_40_02\.mat: compressed '
         r'variables inflate to more than'),
    Case('mat_cell_count_bomb', _mat_cell_count_bomb, r'MPI_demo_walk_01_40_02\.mat: malformed '
         r'MATLAB data \(400000000 cells declared in'),
    Case('dat_absurd_image_size', _dat_header(lambda header: ['frameHeight 200000',
                                                              'frameWidth 200000'] + header[2:]),
         r'MPI_demo_walk_01_40_02\.dat: frameHeight x frameWidth = 200000x200000 exceeds'),
    Case('no_view_with_both', _no_matching_views, r'has no view with both silhouettes and a '
         r'projection file'),
    Case('single_unmatched_view', _unmatched_view, r'MPI_demo_walk_01_40_01\.mat: view 1 has '
         r'silhouettes but no proj01\.dat: skipped', error=False),
    Case('two_takes_without_selector', _second_take, r'holds 2 takes: demo_walk_01, '
         r'demo_walk_02'),
    Case('empty_directory', _empty_directory, r'no silhouette files'),
    Case('symlink_loop', _symlink_loop, r'again: symlink loop'),
    Case('file_is_a_directory', _directory_file, r'proj01\.dat: is a directory'),
]
