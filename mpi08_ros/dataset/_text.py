"""Reading the database's whitespace-separated text files, once and strictly.

All text parsers go through here so that CRLF line ends, tabs, blank lines,
size limits and numeric parsing with line numbers are handled in one place.
"""

from __future__ import annotations

import errno
import io
import math
import os
from pathlib import Path
from typing import IO, Union

import numpy as np

from .errors import DatasetError

#: A parser input: a file path or an already opened text/binary stream.
Source = Union[str, os.PathLike, IO[str], IO[bytes]]

#: Text files larger than this are refused before reading (MPI08's largest
#: text files, the silhouette ``.dat`` twins, are tens of MB).
MAX_TEXT_BYTES = 512 * 1024 * 1024


def source_path(source: Source) -> Path:
    """The path a source names, or its stream's ``name``, for messages."""
    if isinstance(source, (str, os.PathLike)):
        return Path(source)
    return Path(str(getattr(source, 'name', '<stream>')))


def read_source_bytes(
    source: Source,
    error: type[DatasetError],
    limit: int = MAX_TEXT_BYTES,
) -> bytes:
    """Read a whole file (or stream) as bytes, refusing more than ``limit``.

    Raises ``error`` (a DatasetError subclass) naming the path for missing,
    unreadable, directory or oversize inputs.
    """
    path = source_path(source)
    if not isinstance(source, (str, os.PathLike)):
        data = source.read(limit + 1)
        if isinstance(data, str):
            data = data.encode('utf-8')
        if len(data) > limit:
            raise error(path, f'larger than the {limit} byte limit for this file type')
        return data
    try:
        if os.path.isdir(path):
            raise error(path, 'is a directory, expected a file')
        with open(path, 'rb') as stream:
            size = os.fstat(stream.fileno()).st_size
            if size > limit:
                raise error(path, f'is {size} bytes, over the {limit} byte limit for this '
                            f'file type')
            return stream.read(limit + 1)
    except OSError as exc:
        raise error(path, describe_os_error(exc)) from None


def describe_os_error(exc: OSError) -> str:
    """Plain words for the OSErrors a user can meet opening a take's files."""
    if exc.errno == errno.ENOENT:
        return 'file not found'
    if exc.errno == errno.EACCES:
        return 'permission denied (file not readable)'
    if exc.errno == errno.ELOOP:
        return 'symlink loop (the link points back to itself)'
    if exc.errno == errno.EISDIR:
        return 'is a directory, expected a file'
    return f'cannot be read: {exc.strerror or exc}'


def decode_bytes(data: bytes) -> str:
    """Bytes to text: UTF-8, else Latin-1 (which decodes any bytes).

    The one decoding rule for every text file, whether read whole or line by line.
    """
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError:
        return data.decode('latin-1')


def decode_text(data: bytes, path: Path, error: type[DatasetError]) -> str:
    """Bytes to text (see :func:`decode_bytes`); binary data (NUL bytes) is refused."""
    nul = data.find(b'\x00')
    if nul >= 0:
        raise error(path, f'is not a text file (binary data at byte {nul})')
    return decode_bytes(data)


def read_text(source: Source, error: type[DatasetError], limit: int = MAX_TEXT_BYTES) -> str:
    """Read a text file or stream whole, with the checks above."""
    if not isinstance(source, (str, os.PathLike)) and isinstance(source, io.TextIOBase):
        text = source.read(limit + 1)
        if len(text) > limit:
            raise error(source_path(source), f'larger than the {limit} byte limit')
        if '\x00' in text:
            raise error(source_path(source), 'is not a text file (binary data)')
        return text
    return decode_text(read_source_bytes(source, error, limit), source_path(source), error)


COMMENT_MARKS = ('#', '%')


def line_tokens(line: str) -> list[str]:
    """The tokens of one line: split on any run of whitespace (spaces, tabs, a
    trailing ``\\r``); none for a blank line or a comment, a line starting with
    ``#`` or ``%`` (MATLAB), which hand-edited copies sometimes carry."""
    tokens = line.split()
    if tokens and tokens[0].startswith(COMMENT_MARKS):
        return []
    return tokens


def token_lines(text: str) -> list[tuple[int, list[str]]]:
    """The non-blank, non-comment lines of ``text`` as ``(1-based line number, tokens)``.

    Lines end at ``\\n``; see :func:`line_tokens` for the rest.
    """
    out = []
    for number, line in enumerate(text.split('\n'), 1):
        tokens = line_tokens(line)
        if tokens:
            out.append((number, tokens))
    return out


def _bad_number(
    tokens: list[str], kind: str, path: Path, line: int, error: type[DatasetError], what: str
) -> DatasetError:
    for position, token in enumerate(tokens, 1):
        try:
            value = float(token)
        except ValueError:
            return error(path, f'{what}: token {position} {token!r} is not a number', line=line)
        if kind == 'int' and not (math.isfinite(value) and value == int(value)):
            return error(path, f'{what}: token {position} {token!r} is not an integer', line=line)
        if kind == 'float' and not math.isfinite(value):
            return error(path, f'{what}: token {position} {token!r} is not a finite number',
                         line=line)
    return error(path, f'{what}: cannot parse the numbers', line=line)


def parse_floats(
    tokens: list[str], path: Path, line: int, error: type[DatasetError], what: str
) -> np.ndarray:
    """Tokens to a float64 array; a bad or non-finite token is an error naming it."""
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        raise _bad_number(tokens, 'float', path, line, error, what) from None
    if not np.all(np.isfinite(values)):
        raise _bad_number(tokens, 'float', path, line, error, what)
    return values


def parse_ints(
    tokens: list[str], path: Path, line: int, error: type[DatasetError], what: str
) -> np.ndarray:
    """Tokens to an int64 array; integral floats such as ``12.0`` are accepted."""
    try:
        return np.array(tokens, dtype=np.int64)
    except (ValueError, OverflowError):
        pass
    floats = parse_floats(tokens, path, line, error, what)
    if np.any(floats != np.round(floats)) or np.any(np.abs(floats) > 2.0**62):
        raise _bad_number(tokens, 'int', path, line, error, what)
    return floats.astype(np.int64)


def expect_count(
    tokens: list[str], count: int, path: Path, line: int, error: type[DatasetError], what: str
) -> None:
    """Raise unless the line has exactly ``count`` tokens."""
    if len(tokens) != count:
        raise error(path, f'{what}: expected {count} numbers, found {len(tokens)}', line=line)
