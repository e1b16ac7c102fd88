"""MATLAB v5/v7 files, checked before scipy.io reads them.

scipy's reader trusts the sizes written in the file: fuzzing found a 477-byte
crafted file that crashes it (segmentation fault), and dimensions or
compressed data can make it allocate gigabytes. So every top-level variable is
inflated here once (with a bound on the output), the element structure of the
variables we read is walked and checked against the MAT-file format (array
flags, dimensions, name, then numeric data of exactly the declared size, or
cells that are themselves well-formed matrices), and scipy is handed an
uncompressed copy holding only those variables.
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from pathlib import Path
from typing import BinaryIO

from ._text import describe_os_error
from .errors import SilhouetteError

try:  # ISA-L inflates 3-4x faster than zlib
    from isal.isal_zlib import decompressobj as _inflater
    from isal.isal_zlib import error as _InflateError
except ImportError:  # pragma: no cover - isal is in requirements.txt
    _inflater = zlib.decompressobj
    _InflateError = zlib.error

#: What a failed inflate raises (zlib's or ISA-L's error).
_INFLATE_ERRORS: tuple[type[BaseException], ...] = (zlib.error, _InflateError)  # type: ignore[assignment]
MI_INT8, MI_INT32, MI_UINT32, MI_MATRIX, MI_COMPRESSED = 1, 5, 6, 14, 15
#: Numeric data types and their sizes in bytes.
_NUMERIC_TYPES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8}
MX_CELL = 1
_NUMERIC_CLASSES = set(range(6, 16))  # double, single, int8 .. uint64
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


def _matrix(buffer: bytes, start: int, end: int, endian: str, depth: int = 0) -> None:
    """Check one miMATRIX element's contents (numeric arrays and cells only)."""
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
        for _ in range(count):
            kind, data, data_end, position = _element(buffer, position, end, endian)
            if kind != MI_MATRIX:
                raise _Malformed('a cell is not a matrix')
            if data_end > data:  # an empty matrix element is an empty cell
                _matrix(buffer, data, data_end, endian, depth + 1)
        return
    if matlab_class not in _NUMERIC_CLASSES:
        raise _Malformed(f'MATLAB class {matlab_class} (only numbers and cells are read)')
    for _ in range(2 if flags & 0x800 else 1):  # real part, and imaginary if complex
        kind, data, data_end, position = _element(buffer, position, end, endian)
        size = _NUMERIC_TYPES.get(kind)
        if size is None or (data_end - data) != count * size:
            raise _Malformed(f'numeric data of {data_end - data} bytes for {count} elements')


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
    pending = data
    try:
        while True:
            piece = inflater.decompress(pending, 1 << 20)
            total += len(piece)
            if total > budget:
                raise SilhouetteError(path, f'compressed variables inflate to more than '
                                      f'{limit} bytes (refused)')
            pieces.append(piece)
            pending = inflater.unconsumed_tail
            if inflater.eof or (not pending and not piece):
                break
    except _INFLATE_ERRORS as exc:
        raise SilhouetteError(path, f'corrupt compressed data at byte {position}: {exc}') \
            from None
    return b''.join(pieces)


def _checked_variable(element: bytes, endian: str, wanted: set[str], seen: set[str],
                      path: Path) -> list | None:
    """The pieces of an uncompressed copy of one top-level element holding a wanted,
    well-formed variable, or None for an element that is not one of ``wanted``."""
    try:
        inner_kind, inner_start, inner_end, _ = _element(element, 0, len(element), endian)
        if inner_kind != MI_MATRIX:
            return None  # not a variable (scipy would refuse it too)
        name = _variable_name(element, inner_start, inner_end, endian)
        if name not in wanted:
            return None
        if name in seen:
            raise _Malformed(f'variable {name} appears twice')
        seen.add(name)
        _matrix(element, inner_start, inner_end, endian)
    except _Malformed as exc:
        raise SilhouetteError(path, f'malformed MATLAB data ({exc})') from None
    except (struct.error, ValueError) as exc:
        raise SilhouetteError(path, f'malformed MATLAB data ({exc})') from None
    length = inner_end - inner_start
    return [struct.pack(endian + 'II', MI_MATRIX, length),
            memoryview(element)[inner_start:inner_end], bytes(-length % 8)]


def _endian(header: bytes, path: Path) -> str:
    if len(header) < _HEADER:
        raise SilhouetteError(path, 'not a MATLAB file (shorter than the 128-byte header)')
    endian = {b'IM': '<', b'MI': '>'}.get(bytes(header[126:128]))
    if endian is None:
        raise SilhouetteError(path, 'not a MATLAB v5 file (bad endian indicator)')
    return endian


def prepare(data: bytes, path: Path, wanted: set[str], max_inflated: int) -> bytes:
    """An uncompressed MAT v5 file holding the checked variables of ``wanted``.

    Raises:
        SilhouetteError: truncated, oversized or malformed content.
    """
    endian = _endian(data, path)
    view = memoryview(data)
    out = [bytes(data[:_HEADER])]
    position = _HEADER
    budget = max_inflated
    seen: set[str] = set()
    while position < len(data):
        if len(data) - position < 8:
            raise SilhouetteError(path, f'truncated .mat: a partial element header at byte '
                                  f'{position}')
        kind, size = struct.unpack_from(endian + 'II', data, position)
        start = position + 8
        if kind >> 16:
            position += 8
            continue
        if size > len(data) - start:
            raise SilhouetteError(path, f'truncated .mat: element at byte {position} declares '
                                  f'{size} bytes, only {len(data) - start} follow')
        if kind == MI_COMPRESSED:
            element = _inflate(view[start:start + size], budget, max_inflated, path, position)
            budget -= len(element)
            next_position = start + size
        else:
            element = bytes(view[position:start + size])
            next_position = start + size + (-size % 8)
        position = next_position
        pieces = _checked_variable(element, endian, wanted, seen, path)
        if pieces is not None:
            out += pieces
    return b''.join(out)


#: Bytes of a variable's start that hold its array flags, dimensions and name (a
#: name is at most 63 characters; more dimensions than fit are read in full).
_PEEK_BYTES = 512


def _peek_name(stream: BinaryIO, position: int, size: int, compressed: bool,
               endian: str) -> str | None:
    """The name of the variable in the top-level element at ``position`` from its
    first bytes only, or None when they do not tell (the element is then read whole)."""
    start = position + 8
    if compressed:
        stream.seek(start)
        try:  # a few KB of deflate hold far more than _PEEK_BYTES of output
            head = _inflater().decompress(stream.read(min(size, 4096)), _PEEK_BYTES)
        except _INFLATE_ERRORS:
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


def prepare_header(path: Path, wanted: set[str], max_inflated: int) -> bytes:
    """Like :func:`prepare` for a few small variables of a file on disk, reading only
    the first bytes of every other variable (a silhouette file's header without its
    ``frameRLE``). The file is refused beyond ``max_inflated`` inflated bytes.

    Raises:
        SilhouetteError: truncated, oversized or malformed content, or an OS error.
    """
    try:
        stream = open(path, 'rb')
    except OSError as exc:
        raise SilhouetteError(path, describe_os_error(exc)) from None
    with stream:
        try:
            return _prepare_header(stream, path, wanted, max_inflated)
        except OSError as exc:
            raise SilhouetteError(path, describe_os_error(exc)) from None


def _prepare_header(stream: BinaryIO, path: Path, wanted: set[str], max_inflated: int) -> bytes:
    total = os.fstat(stream.fileno()).st_size
    header = stream.read(_HEADER)
    endian = _endian(header, path)
    out = [header]
    position = _HEADER
    budget = max_inflated
    seen: set[str] = set()
    while position < total:
        stream.seek(position)
        tag = stream.read(8)
        if len(tag) < 8:
            raise SilhouetteError(path, f'truncated .mat: a partial element header at byte '
                                  f'{position}')
        kind, size = struct.unpack_from(endian + 'II', tag, 0)
        start = position + 8
        if kind >> 16:
            position += 8
            continue
        if size > total - start:
            raise SilhouetteError(path, f'truncated .mat: element at byte {position} declares '
                                  f'{size} bytes, only {total - start} follow')
        compressed = kind == MI_COMPRESSED
        next_position = start + size if compressed else start + size + (-size % 8)
        name = _peek_name(stream, position, size, compressed, endian)
        if name is not None and name not in wanted:
            position = next_position
            continue
        stream.seek(start)
        data = stream.read(size)
        if compressed:
            element = _inflate(memoryview(data), budget, max_inflated, path, position)
            budget -= len(element)
        else:
            element = tag + data
        position = next_position
        pieces = _checked_variable(element, endian, wanted, seen, path)
        if pieces is not None:
            out += pieces
    return b''.join(out)
