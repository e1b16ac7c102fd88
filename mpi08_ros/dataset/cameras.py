"""``proj??.dat``: one camera's calibration as the matrices P (3x4), K (3x3), M (4x4).

Each block is headed by a line holding its letter; blocks are separated by blank
lines and may come in any order (format description, section 1.3). M maps world
to camera coordinates, ``M = [A | b; 0 0 0 1]``; the camera centre is
``C = -A^-1 b``; and ``P = [K | 0] M`` up to scale. The camera frame is the
optical frame of the Camera Calibration Toolbox: z forward, x right, y down.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mpi08_ros.dataset._text import Source, parse_floats, read_text, source_path, token_lines
from mpi08_ros.dataset.errors import CameraFormatError, DatasetWarning

BLOCK_SHAPES = {'P': (3, 4), 'K': (3, 3), 'M': (4, 4)}
#: Tolerance for K's zero entries and K[2,2] = 1, relative to K's largest entry.
K_TOLERANCE = 1e-9
#: Rotation orthonormality: warn above the first, error above the second.
ROTATION_WARN = 1e-3
ROTATION_ERROR = 1e-2
#: Relative error of P against [K|0]M (after fitting the scale) that is warned about.
P_WARN = 1e-3

_VIEW_RE = re.compile(r'^proj(\d+)\.dat$', re.IGNORECASE)


def view_of(filename: str) -> int | None:
    """The view number in a ``proj??.dat`` file name, or None if it is not one."""
    match = _VIEW_RE.match(filename)
    return int(match.group(1)) if match else None


@dataclass(frozen=True)
class Camera:
    """One calibrated camera, in the file's length unit and world frame.

    Attributes:
        path: the file read.
        view: the view number (``??`` of the file name; None for a stream).
        P: (3, 4) projection matrix as stored (pixels from world points).
        K: (3, 3) intrinsics, pixels; [0, 0] is the centre of the top-left pixel.
        M: (4, 4) world-to-camera transform as stored, file length unit.
        rotation: (3, 3) the nearest rotation to M's A (SVD, det +1): world to camera.
            Used for the pose, TF, frustum and centre alike.
        centre: (3,) camera centre in the world, ``-R^T b``, file length unit.
        orthonormality_error: max |A^T A - I| of the file's A.
        rotation_correction: max |A - R|: how far orthonormalising moved A.
        p_error: relative error of P against s[K|0]M for the best s (the larger of
            the 3x3 part's and the last column's Frobenius errors).
        warnings: problems that did not stop parsing.
    """

    path: Path
    view: int | None
    P: np.ndarray
    K: np.ndarray
    M: np.ndarray
    rotation: np.ndarray
    centre: np.ndarray
    p_error: float
    orthonormality_error: float
    rotation_correction: float
    warnings: tuple[DatasetWarning, ...] = field(default=())

    @property
    def rotation_camera_to_world(self) -> np.ndarray:
        """(3, 3) orientation of the optical frame in the world, R^T."""
        return self.rotation.T


def nearest_rotation(matrix: np.ndarray) -> np.ndarray:
    """The rotation closest to a 3x3 matrix in the Frobenius norm (SVD: U V^T, det +1)."""
    u, _, vt = np.linalg.svd(matrix)
    if np.linalg.det(u @ vt) < 0:
        u[:, -1] = -u[:, -1]
    return u @ vt


def _blocks(lines: list[tuple[int, list[str]]], path: Path) -> dict[str, tuple[int, list]]:
    blocks: dict[str, tuple[int, list]] = {}
    current = None
    for number, tokens in lines:
        head = tokens[0].rstrip(':=').upper()
        if len(tokens) <= 2 and head in BLOCK_SHAPES and (len(tokens) == 1 or tokens[1] in
                                                            (':', '=')):
            if head in blocks:
                raise CameraFormatError(path, f'matrix {head} appears twice', line=number)
            current = head
            blocks[head] = (number, [])
        elif len(tokens) == 1 and re.fullmatch(r'[A-Za-z]:?', tokens[0]):
            raise CameraFormatError(path, f'unknown block {tokens[0]!r} (expected P, K or M)',
                                    line=number)
        elif current is None:
            raise CameraFormatError(path, 'numbers before the first block header '
                                    '(a line holding P, K or M)', line=number)
        else:
            blocks[current][1].append((number, tokens))
    return blocks


def _matrix(name: str, start: int, rows: list, path: Path) -> np.ndarray:
    shape = BLOCK_SHAPES[name]
    if len(rows) != shape[0]:
        raise CameraFormatError(path, f'matrix {name} must be {shape[0]}x{shape[1]}, found '
                                f'{len(rows)} rows', line=start)
    values = []
    for number, tokens in rows:
        if len(tokens) != shape[1]:
            raise CameraFormatError(path, f'matrix {name} must be {shape[0]}x{shape[1]}, row has '
                                    f'{len(tokens)} numbers', line=number)
        values.append(parse_floats(tokens, path, number, CameraFormatError, f'matrix {name}'))
    return np.array(values)


def read_camera(source: Source, view: int | None = None) -> Camera:
    """Parse and check a proj??.dat file (path or stream).

    Checks: all three blocks with their shapes; K upper triangular with
    K[2,2] = 1; M's rotation orthonormal with det +1 and M's last row 0 0 0 1;
    P = [K|0]M up to scale (warning above 1e-3 relative error).

    Raises:
        CameraFormatError: naming the file and line.
    """
    path = source_path(source)
    if view is None:
        view = view_of(path.name)
    lines = token_lines(read_text(source, CameraFormatError))
    if not lines:
        raise CameraFormatError(path, 'file is empty (expected blocks P, K and M)')
    blocks = _blocks(lines, path)
    missing = [name for name in 'PKM' if name not in blocks]
    if missing:
        raise CameraFormatError(path, f'missing matrix block(s) {", ".join(missing)} '
                                f'(a proj file holds P, K and M)')
    mats = {name: _matrix(name, *blocks[name], path) for name in 'PKM'}
    warnings: list[DatasetWarning] = []
    K, M, P = mats['K'], mats['M'], mats['P']
    k_line, m_line, p_line = blocks['K'][0], blocks['M'][0], blocks['P'][0]

    scale = float(np.max(np.abs(K))) or 1.0
    if max(abs(K[1, 0]), abs(K[2, 0]), abs(K[2, 1])) > K_TOLERANCE * scale:
        raise CameraFormatError(path, f'K is not upper triangular: {K.tolist()}', line=k_line)
    if abs(K[2, 2] - 1.0) > K_TOLERANCE:
        raise CameraFormatError(path, f'K[2,2] must be 1, got {K[2, 2]:.9g}', line=k_line)
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CameraFormatError(path, f'K has non-positive focal lengths {K[0, 0]:.6g}, '
                                f'{K[1, 1]:.6g}', line=k_line)

    if np.any(np.abs(M[3] - [0.0, 0.0, 0.0, 1.0]) > 1e-9):
        raise CameraFormatError(path, f'M\'s last row must be 0 0 0 1, got {M[3].tolist()}',
                                line=m_line)
    A, b = M[:3, :3], M[:3, 3]
    det = float(np.linalg.det(A))
    if abs(det) < 1e-12:
        raise CameraFormatError(path, 'M is singular (its rotation has determinant 0)',
                                line=m_line)
    if det < 0:
        raise CameraFormatError(path, f'M\'s rotation has determinant {det:.6g}: a reflection, '
                                f'not a rotation', line=m_line)
    ortho = float(np.max(np.abs(A.T @ A - np.eye(3))))
    if ortho > ROTATION_ERROR:
        raise CameraFormatError(path, f'M\'s rotation is not orthonormal (|A^T A - I| up to '
                                f'{ortho:.3g})', line=m_line)
    if ortho > ROTATION_WARN:
        warnings.append(DatasetWarning(path, f'M\'s rotation is only roughly orthonormal '
                                       f'(|A^T A - I| up to {ortho:.3g})', line=m_line))
    rotation = nearest_rotation(A)
    centre = -rotation.T @ b

    reference = np.hstack([K, np.zeros((3, 1))]) @ M
    denominator = float(np.sum(reference * reference))
    fitted = float(np.sum(P * reference)) / denominator if denominator else 0.0
    if not np.any(P):
        raise CameraFormatError(path, 'P is all zeros', line=p_line)
    # Relative error of the 3x3 part and of the last column separately: the
    # translation column (pixels x length units) would otherwise hide errors
    # in the rotation part.
    residual = P - fitted * reference
    p_error = max(float(np.linalg.norm(residual[:, :3])) / max(float(np.linalg.norm(P[:, :3])),
                                                               1e-300),
                  float(np.linalg.norm(residual[:, 3])) / max(float(np.linalg.norm(P[:, 3])),
                                                              1e-300))
    if p_error > P_WARN:
        warnings.append(DatasetWarning(
            path, f'P differs from [K|0]M by a relative error of {p_error:.3g} (> {P_WARN:g})',
            line=p_line))
    return Camera(path=path, view=view, P=P, K=K, M=M, rotation=rotation, centre=centre,
                  p_error=p_error, orthonormality_error=ortho,
                  rotation_correction=float(np.max(np.abs(A - rotation))),
                  warnings=tuple(warnings))
