"""MATLAB v5/v7 files, read here: numeric arrays and cell arrays, every size checked.

scipy's reader trusts the sizes written in the file: fuzzing found a 477-byte
crafted file that crashes it (segmentation fault), and dimensions or
compressed data can make it allocate gigabytes. So every top-level variable is
inflated here once (with a bound on the output), and the element structure of
the variables we read is walked and checked against the MAT-file format (array
flags, dimensions, name, then numeric data of exactly the declared size, or
cells that are themselves well-formed matrices). The same walk yields the
values -- numpy views of the inflated bytes, as ``scipy.io.loadmat(...,
squeeze_me=False)`` returns them (the array class's dtype, the declared
dimensions, cells as object arrays) -- so scipy is not needed at all: importing
scipy.io alone costs more than reading a take's eight silhouette files.
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from pathlib import Path
from typing import BinaryIO

import numpy as np

from mpi08_ros.dataset._text import describe_os_error
from mpi08_ros.dataset.errors import SilhouetteError

try:  # ISA-L inflates 3-4x faster than zlib
    from isal.isal_zlib import decompressobj as _inflater
    from isal.isal_zlib import error as _InflateError
except ImportError:  # pragma: no cover - isal is in requirements.txt
    _inflater = zlib.decompressobj  # type: ignore[assignment]
    _InflateError = zlib.error  # type: ignore[assignment]

MI_INT8, MI_INT32, MI_UINT32, MI_MATRIX, MI_COMPRESSED = 1, 5, 6, 14, 15
#: Numeric data types and their sizes in bytes.
_NUMERIC_TYPES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8}
#: Storage types (the data element's type) as numpy dtypes, without byte order.
_STORAGE = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 9: 'f8', 12: 'i8',
            13: 'u8'}
MX_CELL = 1
#: Array classes (double, single, int8 .. uint64) as the numpy dtypes scipy returns them in.
_CLASSES: dict[int, np.dtype] = {
    number: np.dtype(name) for number, name in
    ((6, 'f8'), (7, 'f4'), (8, 'i1'), (9, 'u1'), (10, 'i2'), (11, 'u2'), (12, 'i4'), (13, 'u4'),
     (14, 'i8'), (15, 'u8'))}
_NUMERIC_CLASSES = set(_CLASSES)
_COMPLEX = 0x800
_MAX_DEPTH = 8
_HEADER = 128


class _Malformed(Exception):
    """The element structure is not what the MAT-file format allows."""


def _element(buffer: bytes, position: int, end: int, endian: str):
    """(data type, data start, data end, next position) of the element at position."""
    if end - position < 8:
        raise _Malformed(f'truncated element at byte {position}')
    first, second = struct.unpack_from(endian + 'II', buffer, position)
    if first >> 16:  # small data element: type and size packed in 4 bytes
        size = first >> 16
        if size > 4:
            raise _Malformed(f'small element of {size} bytes at byte {position}')
        return first & 0xFFFF, position + 4, position + 4 + size, position + 8
    start = position + 8
    stop = start + second
    if stop > end:
        raise _Malformed(f'element at byte {position} declares {second} bytes, '
                         f'{end - start} remain')
    return first, start, stop, min(stop + (-second % 8), end)


def _matrix(buffer: bytes, start: int, end: int, endian: str, depth: int = 0) -> np.ndarray:
    """Check one miMATRIX element's contents (numeric arrays and cells only); return its value.

    The value is a numeric array of the class's dtype (complex if complex), or an object
    array of cells, both of the declared dimensions.
    """
    if depth > _MAX_DEPTH:
        raise _Malformed('cells nested too deep')
    kind, data, data_end, position = _element(buffer, start, end, endian)
    if kind != MI_UINT32 or data_end - data < 8:
        raise _Malformed('array flags missing')
    flags = struct.unpack_from(endian + 'I', buffer, data)[0]
    matlab_class = flags & 0xFF
    kind, data, data_end, position = _element(buffer, position, end, endian)
    if kind != MI_INT32 or (data_end - data) % 4 or data_end - data < 8:
        raise _Malformed('dimensions missing')
    dims = struct.unpack_from(f'{endian}{(data_end - data) // 4}i', buffer, data)
    if min(dims) < 0:
        raise _Malformed('negative dimension')
    count = math.prod(dims)
    kind, data, data_end, position = _element(buffer, position, end, endian)
    if kind != MI_INT8:
        raise _Malformed('array name missing')
    if matlab_class == MX_CELL:
        if count > (end - position) // 8:
            raise _Malformed(f'{count} cells declared in {end - position} bytes')
        cells = np.empty(count, dtype=object)
        header = struct.Struct(endian + '6I2i4I')
        for index in range(count):
            kind, data, data_end, position = _element(buffer, position, end, endian)
            if kind != MI_MATRIX:
                raise _Malformed('a cell is not a matrix')
            # An empty matrix element is an empty cell (scipy: a 0 x 0 double array).
            value = _plain_vector(buffer, data, data_end, endian, header)
            if value is None:
                value = (_matrix(buffer, data, data_end, endian, depth + 1)
                         if data_end > data else np.empty((0, 0)))
            cells[index] = value
        return cells.reshape(dims, order='F')
    if matlab_class not in _NUMERIC_CLASSES:
        raise _Malformed(f'MATLAB class {matlab_class} (only numbers and cells are read)')
    parts = []
    for _ in range(2 if flags & _COMPLEX else 1):  # real part, and imaginary if complex
        kind, data, data_end, position = _element(buffer, position, end, endian)
        size = _NUMERIC_TYPES.get(kind)
        if size is None or (data_end - data) != count * size:
            raise _Malformed(f'numeric data of {data_end - data} bytes for {count} elements')
        parts.append(np.frombuffer(buffer, dtype=endian + _STORAGE[kind], count=count,
                                   offset=data))
    dtype = _CLASSES[matlab_class]  # logical arrays too: uint8, as scipy returns them
    values = parts[0] if parts[0].dtype == dtype else parts[0].astype(dtype)
    if len(parts) == 2:
        values = values + 1j * parts[1].astype(dtype)
    return values.reshape(dims, order='F')


def _plain_vector(buffer: bytes, start: int, end: int, endian: str,
                  header: struct.Struct) -> np.ndarray | None:
    """A cell's value read with one unpack where it has the common layout, else None.

    The common layout is real numbers, two dimensions, no name, data in a full element;
    it is checked as :func:`_matrix` checks it. Anything else gives None (and is read by
    :func:`_matrix`). Saves most of the Python work of a take's thousands of cells.
    """
    if end - start < header.size:
        return None
    (flags_kind, flags_size, flags, _, dims_kind, dims_size, rows, columns, name_kind,
     name_size, kind, size) = header.unpack_from(buffer, start)
    if (flags_kind, flags_size, dims_kind, dims_size, name_kind, name_size) != \
            (MI_UINT32, 8, MI_INT32, 8, MI_INT8, 0) or flags & _COMPLEX:
        return None
    dtype: np.dtype | None = _CLASSES.get(flags & 0xFF)
    item = _NUMERIC_TYPES.get(kind)
    if dtype is None or item is None or rows < 0 or columns < 0 or \
            size != rows * columns * item or start + header.size + size > end:
        return None
    values = np.frombuffer(buffer, dtype=endian + _STORAGE[kind], count=rows * columns,
                           offset=start + header.size)
    if values.dtype != dtype:
        values = values.astype(dtype)
    return values.reshape((rows, columns), order='F')


def _variable_name(buffer: bytes, start: int, end: int, endian: str) -> str:
    _, _, _, position = _element(buffer, start, end, endian)  # flags
    _, _, _, position = _element(buffer, position, end, endian)  # dimensions
    kind, data, data_end, _ = _element(buffer, position, end, endian)
    if kind != MI_INT8:
        raise _Malformed('array name missing')
    return buffer[data:data_end].decode('latin-1')


def _inflate(data: memoryview, budget: int, limit: int, path: Path, position: int) -> bytes:
    inflater = _inflater()
    pieces = []
    total = 0
    pending: bytes | memoryview = data
    try:
        while True:
            # As much as the budget allows in one call (one buffer, no join of pieces);
            # one byte more tells an oversized variable.
            piece = inflater.decompress(pending, budget - total + 1)
            total += len(piece)
            if total > budget:
                raise SilhouetteError(path, f'compressed variables inflate to more than '
                                      f'{limit} bytes (refused)')
            pieces.append(piece)
            pending = inflater.unconsumed_tail
            if inflater.eof or (not pending and not piece):
                break
    except (zlib.error, _InflateError) as exc:  # type: ignore[misc]
        raise SilhouetteError(path, f'corrupt compressed data at byte {position}: {exc}') \
            from None
    return b''.join(pieces)


def _endian(header: bytes | memoryview, path: Path) -> str:
    if len(header) < _HEADER:
        raise SilhouetteError(path, 'not a MATLAB file (shorter than the 128-byte header)')
    endian = {b'IM': '<', b'MI': '>'}.get(bytes(header[126:128]))
    if endian is None:
        raise SilhouetteError(path, 'not a MATLAB v5 file (bad endian indicator)')
    return endian


def _checked_variable(element: bytes, endian: str, wanted: set[str],
                      variables: dict[str, np.ndarray], path: Path) -> None:
    """Read one top-level element into ``variables`` if it is a wanted variable."""
    try:
        inner_kind, inner_start, inner_end, _ = _element(element, 0, len(element), endian)
        if inner_kind != MI_MATRIX:
            return  # not a variable (scipy would refuse it too)
        name = _variable_name(element, inner_start, inner_end, endian)
        if name not in wanted:
            return
        if name in variables:
            raise _Malformed(f'variable {name} appears twice')
        variables[name] = _matrix(element, inner_start, inner_end, endian)
    except _Malformed as exc:
        raise SilhouetteError(path, f'malformed MATLAB data ({exc})') from None
    except (struct.error, ValueError) as exc:
        raise SilhouetteError(path, f'malformed MATLAB data ({exc})') from None


def _element_at(tag: bytes, position: int, total: int, endian: str,
                path: Path) -> tuple[int, int, int] | None:
    """(kind, size, next position) of a top-level element, from its 8-byte tag.

    The tag is at ``position`` of a ``total``-byte file; None for a small (tag-packed)
    element.
    """
    if len(tag) < 8:
        raise SilhouetteError(path, f'truncated .mat: a partial element header at byte '
                              f'{position}')
    kind, size = struct.unpack_from(endian + 'II', tag, 0)
    start = position + 8
    if kind >> 16:
        return None
    if size > total - start:
        raise SilhouetteError(path, f'truncated .mat: element at byte {position} declares '
                              f'{size} bytes, only {total - start} follow')
    return kind, size, start + size if kind == MI_COMPRESSED else start + size + (-size % 8)


def read_variables(data: bytes, path: Path, wanted: set[str],
                   max_inflated: int) -> dict[str, np.ndarray]:
    """The checked variables of ``wanted`` found in a MAT v5 file's bytes, by name.

    They are as ``scipy.io.loadmat(..., squeeze_me=False)`` returns them; numeric arrays
    are read-only views of the file's inflated bytes.

    Raises:
        SilhouetteError: truncated, oversized or malformed content.
    """
    endian = _endian(data, path)
    view = memoryview(data)
    position = _HEADER
    budget = max_inflated
    variables: dict[str, np.ndarray] = {}
    while position < len(data):
        found = _element_at(data[position:position + 8], position, len(data), endian, path)
        if found is None:
            position += 8
            continue
        kind, size, next_position = found
        start = position + 8
        if kind == MI_COMPRESSED:
            element: bytes = _inflate(view[start:start + size], budget, max_inflated, path,
                                      position)
            budget -= len(element)
        else:
            element = bytes(view[position:start + size])
        position = next_position
        _checked_variable(element, endian, wanted, variables, path)
    return variables


#: Bytes of a variable's start that hold its array flags, dimensions and name (a
#: name is at most 63 characters; more dimensions than fit are read in full).
_PEEK_BYTES = 512


def _peek_name(stream: BinaryIO, position: int, size: int, compressed: bool,
               endian: str) -> str | None:
    """The name of the variable in the top-level element at ``position``, from its first bytes.

    Only those bytes are read; None when they do not tell (the element is then read whole).
    """
    start = position + 8
    if compressed:
        stream.seek(start)
        try:  # a few KB of deflate hold far more than _PEEK_BYTES of output
            head = _inflater().decompress(stream.read(min(size, 4096)), _PEEK_BYTES)
        except (zlib.error, _InflateError):  # type: ignore[misc]
            return None  # reported when the element is read whole
    else:
        stream.seek(position)
        head = stream.read(min(size + 8, _PEEK_BYTES))
    try:
        kind, length = struct.unpack_from(endian + 'II', head, 0)
        if kind != MI_MATRIX:
            return None
        return _variable_name(head, 8, min(8 + length, len(head)), endian)
    except (_Malformed, struct.error):
        return None


def read_header_variables(path: Path, wanted: set[str],
                          max_inflated: int) -> dict[str, np.ndarray]:
    """Like :func:`read_variables` for a few small variables of a file on disk.

    Only the first bytes of every other variable are read (a silhouette file's header
    without its ``frameRLE``). The file is refused beyond ``max_inflated`` inflated bytes.

    Raises:
        SilhouetteError: truncated, oversized or malformed content, or an OS error.
    """
    try:
        stream = open(path, 'rb')
    except OSError as exc:
        raise SilhouetteError(path, describe_os_error(exc)) from None
    with stream:
        try:
            return _read_header_variables(stream, path, wanted, max_inflated)
        except OSError as exc:
            raise SilhouetteError(path, describe_os_error(exc)) from None


def _read_header_variables(stream: BinaryIO, path: Path, wanted: set[str],
                           max_inflated: int) -> dict[str, np.ndarray]:
    total = os.fstat(stream.fileno()).st_size
    endian = _endian(stream.read(_HEADER), path)
    position = _HEADER
    budget = max_inflated
    variables: dict[str, np.ndarray] = {}
    while position < total:
        stream.seek(position)
        tag = stream.read(8)
        found = _element_at(tag, position, total, endian, path)
        if found is None:
            position += 8
            continue
        kind, size, next_position = found
        compressed = kind == MI_COMPRESSED
        name = _peek_name(stream, position, size, compressed, endian)
        if name is not None and name not in wanted:
            position = next_position
            continue
        stream.seek(position + 8)
        data = stream.read(size)
        if compressed:
            element = _inflate(memoryview(data), budget, max_inflated, path, position)
            budget -= len(element)
        else:
            element = tag + data
        position = next_position
        _checked_variable(element, endian, wanted, variables, path)
    return variables
