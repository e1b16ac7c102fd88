"""``MeshModel.dat``: the actor's skinned triangle mesh and its joint skeleton.

Layout (format description, section 1.1)::

    NVertices NFaces NJoints NSkinningWeights          header
    X Y Z J.ID1 w1 ... J.IDn wn                        NVertices lines
    V.ID1 V.ID2 V.ID3                                  NFaces lines
    J-ID X Y Z w1 w2 w3 PJ.ID Ball                     NJoints lines

The root joint is not listed: a parent id that names no listed joint is a root.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mpi08_ros.dataset._text import (
    Source,
    expect_count,
    parse_floats,
    parse_ints,
    read_text,
    source_path,
    token_lines,
)
from mpi08_ros.dataset.errors import DatasetWarning, MeshFormatError

#: Tolerance on |axis| - 1 below which joint axes are taken as unit vectors.
AXIS_TOLERANCE = 1e-3
#: Beyond this, a joint axis is an error rather than renormalised with a warning.
AXIS_ERROR_TOLERANCE = 1e-2
#: Tolerance on the sum of a vertex's skinning weights.
WEIGHT_SUM_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Mesh:
    """A parsed MeshModel.dat, in the file's own length unit and world frame (y-up).

    Attributes:
        path: the file read.
        vertices: (V, 3) float64 vertex positions, file length unit.
        faces: (F, 3) int64 vertex indices, 0-based, in file order.
        face_index_base: 0 or 1, how the file numbered vertices in faces.
        skin_joint_ids: (V, W) int64 joint ids of each vertex's W skinning weights.
        skin_weights: (V, W) float64 weights (file values).
        joint_ids: (J,) int64 listed joint ids, in file order.
        joint_positions: (J, 3) float64 joint locations, file length unit.
        joint_axes: (J, 3) float64 unit rotation axes.
        joint_parents: (J,) int64 parent joint ids.
        joint_is_ball: (J,) bool, True for 3-DoF ball joints.
        root_ids: parent ids that name no listed joint (normally one).
        warnings: problems that did not stop parsing.
    """

    path: Path
    vertices: np.ndarray
    faces: np.ndarray
    face_index_base: int
    skin_joint_ids: np.ndarray
    skin_weights: np.ndarray
    joint_ids: np.ndarray
    joint_positions: np.ndarray
    joint_axes: np.ndarray
    joint_parents: np.ndarray
    joint_is_ball: np.ndarray
    root_ids: tuple[int, ...]
    warnings: tuple[DatasetWarning, ...] = field(default=())

    @property
    def num_vertices(self) -> int:
        """V, the number of vertices."""
        return int(self.vertices.shape[0])

    @property
    def num_faces(self) -> int:
        """F, the number of triangles."""
        return int(self.faces.shape[0])

    @property
    def num_joints(self) -> int:
        """J, the number of listed (non-root) joints."""
        return int(self.joint_ids.shape[0])

    @property
    def num_skinning_weights(self) -> int:
        """W, the number of (joint, weight) pairs per vertex."""
        return int(self.skin_weights.shape[1])

    def bounding_box_extent(self) -> float:
        """Largest side of the vertices' axis-aligned bounding box, file unit."""
        if self.num_vertices == 0:
            return 0.0
        return float(np.max(self.vertices.max(axis=0) - self.vertices.min(axis=0)))

    def height(self) -> float:
        """Extent along the world up axis (y in the file), file unit."""
        return float(self.vertices[:, 1].max() - self.vertices[:, 1].min())

    def bones(self) -> list[tuple[int, int]]:
        """(parent index, child index) pairs into ``joint_ids`` for listed parents."""
        index = {int(j): k for k, j in enumerate(self.joint_ids)}
        return [(index[int(p)], k) for k, p in enumerate(self.joint_parents) if int(p) in index]


#: Line descriptions used in messages.
_HEADER_WHAT = 'header "NVertices NFaces NJoints NSkinningWeights"'
_FACE_WHAT = 'face line "V.ID1 V.ID2 V.ID3"'
_JOINT_WHAT = 'joint line "J-ID X Y Z w1 w2 w3 PJ.ID Ball"'

_Lines = list[tuple[int, list[str]]]


def read_mesh(source: Source) -> Mesh:
    """Parse a MeshModel.dat file (path or stream) into a :class:`Mesh`.

    Raises:
        MeshFormatError: naming the file and line of the first problem.
    """
    path = source_path(source)
    lines = token_lines(read_text(source, MeshFormatError))
    # Arrays are sized from the lines present, never from the header's counts,
    # so an absurd header costs nothing before it is reported.
    nv, nf, nj, nw = _header(lines, path)
    _check_line_count(lines, nv, nf, nj, path)
    warnings: list[DatasetWarning] = []
    vertex_rows, vertex_lines = _block(lines, 1, nv, 3 + 2 * nw, path, _vertex_what(nw), 'float')
    face_rows, face_lines = _block(lines, 1 + nv, nf, 3, path, _FACE_WHAT, 'int')
    joint_rows, joint_lines = _block(lines, 1 + nv + nf, nj, 9, path, _JOINT_WHAT, 'float')

    skin_ids, skin_weights = _skinning(vertex_rows, nw, vertex_lines, path)
    base = _face_base(face_rows, nv, face_lines, path, warnings)
    joint_ids, joint_parents, ball = _joint_columns(joint_rows, joint_lines, path)
    _check_unique_joint_ids(joint_ids, joint_lines, path)
    axes = _unit_axes(joint_rows[:, 4:7], joint_ids, joint_lines, path, warnings)
    roots = _roots(joint_ids, joint_parents, joint_lines, path, warnings)
    _check_skinning_joints(skin_ids, skin_weights, joint_ids, roots, base, vertex_lines, path)
    _check_weight_sums(skin_weights, path, warnings)
    return Mesh(
        path=path,
        vertices=np.ascontiguousarray(vertex_rows[:, :3]),
        faces=np.ascontiguousarray(face_rows - base),
        face_index_base=base,
        skin_joint_ids=skin_ids,
        skin_weights=skin_weights,
        joint_ids=joint_ids,
        joint_positions=np.ascontiguousarray(joint_rows[:, 1:4]),
        joint_axes=axes,
        joint_parents=joint_parents,
        joint_is_ball=ball.astype(bool),
        root_ids=roots,
        warnings=tuple(warnings),
    )


# --- the steps of read_mesh, in order ---------------------------------------------------

def _header(lines: _Lines, path: Path) -> tuple[int, int, int, int]:
    """The four counts of the first line; a mesh needs vertices and faces."""
    if not lines:
        raise MeshFormatError(path, 'file is empty (expected the header '
                              '"NVertices NFaces NJoints NSkinningWeights")')
    number, tokens = lines[0]
    expect_count(tokens, 4, path, number, MeshFormatError, _HEADER_WHAT)
    counts = parse_ints(tokens, path, number, MeshFormatError, _HEADER_WHAT)
    if np.any(counts < 0):
        raise MeshFormatError(path, f'{_HEADER_WHAT}: counts must not be negative, got {tokens}',
                              line=number)
    nv, nf, nj, nw = (int(c) for c in counts)
    if nv == 0 or nf == 0:
        raise MeshFormatError(path, f'{_HEADER_WHAT}: a mesh needs vertices and faces, got '
                              f'{tokens}', line=number)
    return nv, nf, nj, nw


def _check_line_count(lines: _Lines, nv: int, nf: int, nj: int, path: Path) -> None:
    """The file holds exactly the data lines the header declares."""
    expected = 1 + nv + nf + nj
    if len(lines) < expected:
        have = len(lines) - 1
        section = ('vertex' if have < nv else 'face' if have < nv + nf else 'joint')
        raise MeshFormatError(
            path, f'truncated: the header declares {nv} vertices, {nf} faces and {nj} joints '
            f'({expected - 1} data lines) but the file has {have}; it ends in the {section} '
            f'lines', line=lines[-1][0])
    if len(lines) > expected:
        number, tokens = lines[expected]
        raise MeshFormatError(
            path, f'extra data after the {nj} joint lines the header declares '
            f'(first extra line starts {" ".join(tokens[:4])!r})', line=number)


def _vertex_what(nw: int) -> str:
    return f'vertex line "X Y Z" + {nw} x "J.ID w"'


def _block(lines: _Lines, start: int, count: int, width: int, path: Path, what: str,
           kind: str) -> tuple[np.ndarray, list[int]]:
    """Parse ``count`` lines of ``width`` numbers.

    The result is one array for the block, and the line numbers of its rows.
    """
    block = lines[start:start + count]
    for number, tokens in block:
        expect_count(tokens, width, path, number, MeshFormatError, what)
    flat = [token for _, tokens in block for token in tokens]
    parse = parse_ints if kind == 'int' else parse_floats
    try:
        values = parse(flat, path, block[0][0] if block else 0, MeshFormatError, what)
    except MeshFormatError:
        # Re-parse line by line to name the line that holds the bad token.
        for number, tokens in block:
            parse(tokens, path, number, MeshFormatError, what)
        raise
    return values.reshape(count, width), [number for number, _ in block]


def _skinning(vertex_rows: np.ndarray, nw: int, numbers: list[int],
              path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The vertices' (joint id, weight) pairs as (V, W) ids and weights; ids are integers."""
    pairs = vertex_rows[:, 3:].reshape(len(vertex_rows), nw, 2)
    ids = pairs[:, :, 0]
    fractional = np.any(ids != np.round(ids), axis=1)
    if np.any(fractional):
        raise MeshFormatError(path, f'{_vertex_what(nw)}: skinning joint ids must be integers',
                              line=numbers[int(np.nonzero(fractional)[0][0])])
    return ids.astype(np.int64), np.ascontiguousarray(pairs[:, :, 1])


def _face_base(faces: np.ndarray, nv: int, numbers: list[int], path: Path,
               warnings: list[DatasetWarning]) -> int:
    """Whether faces number vertices from 0 or from 1, by their range."""
    low, high = int(faces.min()), int(faces.max())
    if low >= 1 and high <= nv:
        if high <= nv - 1:
            warnings.append(DatasetWarning(
                path, f'face vertex ids {low}..{high} fit both 0-based and 1-based numbering '
                f'of {nv} vertices; taken as 1-based (MATLAB)'))
        return 1
    if low == 0 and high <= nv - 1:
        return 0
    if low < 0 or high > nv:
        bad = np.nonzero(np.any((faces < 0) | (faces > nv), axis=1))[0][0]
        raise MeshFormatError(
            path, f'face vertex id out of range: {faces[bad].tolist()} (the mesh has {nv} '
            f'vertices: ids 1..{nv}, or 0..{nv - 1})', line=numbers[bad])
    row_zero = np.nonzero(np.any(faces == 0, axis=1))[0][0]
    row_top = np.nonzero(np.any(faces == nv, axis=1))[0][0]
    raise MeshFormatError(
        path, f'face vertex ids use both 0 (line {numbers[row_zero]}) and {nv} '
        f'(line {numbers[row_top]}): neither 0-based nor 1-based numbering of {nv} vertices',
        line=numbers[row_top])


def _joint_columns(joint_rows: np.ndarray, numbers: list[int],
                   path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The integer columns of the joint lines: ids, parent ids and Ball (0 or 1)."""
    for column, name in ((0, 'J-ID'), (7, 'PJ.ID'), (8, 'Ball')):
        values = joint_rows[:, column]
        if np.any(values != np.round(values)):
            bad = np.nonzero(values != np.round(values))[0][0]
            raise MeshFormatError(path, f'{_JOINT_WHAT}: {name} must be an integer',
                                  line=numbers[bad])
    ids = joint_rows[:, 0].astype(np.int64)
    parents = joint_rows[:, 7].astype(np.int64)
    ball = joint_rows[:, 8].astype(np.int64)
    if np.any((ball != 0) & (ball != 1)):
        bad = np.nonzero((ball != 0) & (ball != 1))[0][0]
        raise MeshFormatError(path, f'{_JOINT_WHAT}: Ball must be 0 or 1, got {ball[bad]}',
                              line=numbers[bad])
    return ids, parents, ball


def _check_unique_joint_ids(ids: np.ndarray, numbers: list[int], path: Path) -> None:
    """No joint id is listed twice (the second listing is named)."""
    if len(set(ids.tolist())) == len(ids):  # not np.unique: it imports numpy.ma
        return
    seen: set[int] = set()
    for k, j in enumerate(ids):
        if int(j) in seen:
            raise MeshFormatError(path, f'joint id {int(j)} is listed twice', line=numbers[k])
        seen.add(int(j))


def _unit_axes(axes: np.ndarray, ids: np.ndarray, numbers: list[int], path: Path,
               warnings: list[DatasetWarning]) -> np.ndarray:
    """The joints' rotation axes as unit vectors.

    Slightly off ones are renormalised (one warning), clearly off ones are an error.
    """
    axes = np.ascontiguousarray(axes)
    if not len(axes):
        return axes
    norms = np.linalg.norm(axes, axis=1)
    off = np.abs(norms - 1.0)
    if np.any(off > AXIS_ERROR_TOLERANCE):
        bad = int(np.argmax(off > AXIS_ERROR_TOLERANCE))
        raise MeshFormatError(
            path, f'joint {int(ids[bad])}: rotation axis {axes[bad].tolist()} is not a '
            f'unit vector (norm {norms[bad]:.6g})', line=numbers[bad])
    if np.any(off > AXIS_TOLERANCE):
        count = int(np.count_nonzero(off > AXIS_TOLERANCE))
        warnings.append(DatasetWarning(
            path, f'{count} joint axes were not unit vectors (norm off by up to '
            f'{float(off.max()):.3g}); normalised'))
        axes = axes / norms[:, None]
    return axes


def _roots(ids: np.ndarray, parents: np.ndarray, numbers: list[int], path: Path,
           warnings: list[DatasetWarning]) -> tuple[int, ...]:
    """The parent ids that name no listed joint; the parents must form a tree."""
    roots = _check_tree(ids, parents, numbers, path)
    if len(roots) > 1:
        warnings.append(DatasetWarning(
            path, f'joints hang from {len(roots)} unlisted parents {list(roots)}; each is '
            f'taken as a root'))
    return roots


def _check_tree(ids: np.ndarray, parents: np.ndarray, numbers: list[int],
                path: Path) -> tuple[int, ...]:
    parent_of = {int(j): int(p) for j, p in zip(ids, parents)}
    line_of = {int(j): n for j, n in zip(ids, numbers)}
    roots = sorted(set(parent_of.values()) - set(parent_of))
    settled: set[int] = set()
    for start in parent_of:
        chain: list[int] = []
        node = start
        while node in parent_of and node not in settled:
            if node in chain:
                cycle = chain[chain.index(node):] + [node]
                raise MeshFormatError(
                    path, 'joint parents form a cycle: ' + ' -> '.join(map(str, cycle)),
                    line=line_of[node])
            chain.append(node)
            node = parent_of[node]
        settled.update(chain)
    return tuple(roots)


def _check_skinning_joints(skin_ids: np.ndarray, skin_weights: np.ndarray,
                           joint_ids: np.ndarray, roots: tuple[int, ...], base: int,
                           numbers: list[int], path: Path) -> None:
    """Weighted skinning pairs name a listed joint or a root; no weight is negative."""
    known = set(int(j) for j in joint_ids) | set(roots)
    used = skin_weights != 0
    unknown = used & ~np.isin(skin_ids, np.array(sorted(known), dtype=np.int64))
    if np.any(unknown):
        row, col = (int(x[0]) for x in np.nonzero(unknown))
        raise MeshFormatError(
            path, f'vertex {row + base}: skinning joint id {int(skin_ids[row, col])} is not a '
            f'joint of this mesh (listed joints and roots: {sorted(known)})',
            line=numbers[row])
    if np.any(skin_weights < 0):
        row = int(np.nonzero(np.any(skin_weights < 0, axis=1))[0][0])
        raise MeshFormatError(path, f'vertex {row + base}: negative skinning weight',
                              line=numbers[row])


def _check_weight_sums(skin_weights: np.ndarray, path: Path,
                       warnings: list[DatasetWarning]) -> None:
    """Each vertex's weights sum to 1, or one warning counts the vertices that do not."""
    nv, nw = skin_weights.shape
    if not nw:
        return
    deviation = np.abs(skin_weights.sum(axis=1) - 1.0)
    off_count = int(np.count_nonzero(deviation > WEIGHT_SUM_TOLERANCE))
    if off_count:
        warnings.append(DatasetWarning(
            path, f'{off_count} of {nv} vertices have skinning weights that do not sum '
            f'to 1 (off by up to {float(deviation.max()):.3g})'))
