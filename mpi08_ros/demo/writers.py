"""Writers for the MPI08 file formats: the inverse of the dataset readers.

Used by the synthetic demo take and by tests that need variants of the formats
(CRLF or tab-separated text, 0- or 1-based faces, each RLE layout, MATLAB v5 and
v7.3 files). Text layout follows the format description.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mpi08_ros.dataset import rle


@dataclass(frozen=True)
class TextStyle:
    """How text files are laid out: line end and field separator."""

    newline: str = '\n'
    separator: str = ' '

    def lines(self, rows: list[str]) -> str:
        """Join rows with the line end, ending with one."""
        return self.newline.join(rows) + self.newline

    def join(self, fields) -> str:
        """Join fields with the separator."""
        return self.separator.join(str(field) for field in fields)


def _num(value: float) -> str:
    text = f'{value:.10g}'
    return '0' if text == '-0' else text


def write_mesh(path: Path, vertices: np.ndarray, faces: np.ndarray, skin_ids: np.ndarray,
               skin_weights: np.ndarray, joints: list[tuple], *, face_base: int = 1,
               style: TextStyle = TextStyle()) -> None:
    """Write MeshModel.dat.

    Args:
        path: the file to write.
        vertices: (V, 3) vertex positions.
        faces: (F, 3) vertex indices, 0-based.
        skin_ids: (V, W) the joint ids skinning each vertex.
        skin_weights: (V, W) the matching skinning weights.
        joints: (id, (x, y, z), (w1, w2, w3), parent id, ball) per listed joint.
        face_base: 1 (MATLAB) or 0, the base of the face indices written.
        style: the text layout (line end and field separator).
    """
    rows = [style.join([len(vertices), len(faces), len(joints), skin_ids.shape[1]])]
    for vertex, ids, weights in zip(vertices, skin_ids, skin_weights):
        fields = [_num(c) for c in vertex]
        for joint, weight in zip(ids, weights):
            fields += [str(int(joint)), _num(weight)]
        rows.append(style.join(fields))
    rows += [style.join(int(v) + face_base for v in face) for face in faces]
    for joint_id, position, axis, parent, ball in joints:
        rows.append(style.join([joint_id, *(_num(c) for c in position),
                                *(_num(c) for c in axis), parent, int(ball)]))
    path.write_text(style.lines(rows), newline='')


def write_sensors(path: Path, entries: list[tuple[str, int]], quaternions_wxyz: np.ndarray,
                  *, style: TextStyle = TextStyle()) -> None:
    """Write a SensorOris file: (body part text, joint id) entries, (N, S, 4) w-first."""
    frames, sensors = quaternions_wxyz.shape[:2]
    rows = [style.join(['Numframes:', frames, 'NumSensors', sensors])]
    rows.append(style.join(f'{text} {joint}' for text, joint in entries))
    for frame in quaternions_wxyz:
        rows.append(style.join(f'{c:.9f}' for c in frame.reshape(-1)))
    path.write_text(style.lines(rows), newline='')


def write_projection(path: Path, P: np.ndarray, K: np.ndarray, M: np.ndarray, *,
                     order: str = 'PKM', style: TextStyle = TextStyle()) -> None:
    """Write a proj??.dat file: letter-headed blocks separated by blank lines."""
    blocks = {'P': P, 'K': K, 'M': M}
    rows: list[str] = []
    for letter in order:
        if rows:
            rows.append('')
        rows.append(letter)
        rows += [style.join(_num(c) for c in row) for row in blocks[letter]]
    path.write_text(style.lines(rows), newline='')


def encode_masks(masks, layout: str, order: str) -> list[np.ndarray]:
    """RLE streams of a sequence of (H, W) masks."""
    return [rle.encode(mask, layout, order) for mask in masks]


def write_silhouettes_mat(path: Path, streams: list[np.ndarray], height: int, width: int,
                          fps: float, *, version: str = '5') -> None:
    """Write a silhouette .mat file (``5``: MATLAB v5/v7 via scipy; ``7.3``: HDF5)."""
    if version == '7.3':
        _write_mat_v73(path, streams, height, width, fps)
        return
    import scipy.io

    cells = np.empty((1, len(streams)), dtype=object)
    for k, stream in enumerate(streams):
        cells[0, k] = np.asarray(stream, dtype=np.float64).reshape(1, -1)
    scipy.io.savemat(path, {
        'frameHeight': float(height), 'frameWidth': float(width),
        'nframes': float(len(streams)), 'samplingRate': float(fps), 'frameRLE': cells,
    }, do_compression=True, oned_as='row')


def _write_mat_v73(path: Path, streams: list[np.ndarray], height: int, width: int,
                   fps: float) -> None:
    import h5py

    with h5py.File(path, 'w', userblock_size=512) as handle:
        def scalar(name: str, value: float) -> None:
            dataset = handle.create_dataset(name, data=np.array([[value]], dtype=np.float64))
            dataset.attrs['MATLAB_class'] = np.bytes_('double')

        scalar('frameHeight', height)
        scalar('frameWidth', width)
        scalar('nframes', len(streams))
        scalar('samplingRate', fps)
        refs_group = handle.create_group('#refs#')
        refs = []
        for k, stream in enumerate(streams):
            # MATLAB stores a 1 x n row vector as an HDF5 (n, 1) dataset.
            cell = refs_group.create_dataset(
                f'r{k}', data=np.asarray(stream, dtype=np.float64).reshape(-1, 1))
            cell.attrs['MATLAB_class'] = np.bytes_('double')
            refs.append(cell.ref)
        frame_rle = handle.create_dataset('frameRLE', data=np.array(refs, dtype=h5py.ref_dtype)
                                          .reshape(-1, 1), dtype=h5py.ref_dtype)
        frame_rle.attrs['MATLAB_class'] = np.bytes_('cell')
    created = datetime.datetime(2010, 6, 1).strftime('%a %b %d %H:%M:%S %Y')
    header = (f'MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: {created} '
              f'HDF5 schema 1.00 .').encode('ascii').ljust(116, b' ')
    header += b'\x00' * 8 + b'\x00\x02' + b'IM'
    with open(path, 'r+b') as mat_file:
        mat_file.write(header.ljust(512, b'\x00'))


def write_silhouettes_dat(path: Path, streams: list[np.ndarray], height: int, width: int,
                          fps: float, *, style: TextStyle = TextStyle()) -> None:
    """Write the .dat text twin: header key/value lines, then one line of runs per frame."""
    rows = [style.join(['frameHeight', height]), style.join(['frameWidth', width]),
            style.join(['nframes', len(streams)]), style.join(['samplingRate', _num(fps)])]
    rows += [style.join(int(v) for v in stream) for stream in streams]
    path.write_text(style.lines(rows), newline='')
