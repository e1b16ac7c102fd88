"""Reading the database's whitespace-separated text files, once and strictly.

All text parsers go through here so that CRLF line ends, tabs, blank lines,
size limits and numeric parsing with line numbers are handled in one place.
"""

from __future__ import annotations

import errno
import io
import math
import os
import re
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import IO, NamedTuple, Union

import numpy as np

from mpi08_ros.dataset.errors import DatasetError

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
    r"""The tokens of one line, split on any run of whitespace.

    Whitespace is spaces, tabs and a trailing ``\r``. A blank line has no tokens, nor has a
    comment: a line starting with ``#`` or ``%`` (MATLAB), which hand-edited copies
    sometimes carry.
    """
    tokens = line.split()
    if tokens and tokens[0].startswith(COMMENT_MARKS):
        return []
    return tokens


def token_lines(text: str) -> list[tuple[int, list[str]]]:
    r"""The non-blank, non-comment lines of ``text`` as ``(1-based line number, tokens)``.

    Lines end at ``\n``; see :func:`line_tokens` for the rest.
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


# --- lenient "key value" headers ------------------------------------------------------

#: Punctuation ignored around header keys and values: ``key: value``, ``key = value;``,
#: ``a 1, b 2``.
HEADER_PUNCTUATION = ':=;,'
#: Keys spelled in more words than this are not looked for (bounds the work on junk lines).
MAX_KEY_WORDS = 32
_WORD_STARTS = frozenset('ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_')
_NOT_KEY_CHARACTER = re.compile(r'[^a-z0-9]')


def is_word(token: str) -> bool:
    """Whether a token starts like a key word (an ASCII letter or ``_``) rather than a value."""
    return token[:1] in _WORD_STARTS


def key_spelling(words: Iterable[str]) -> str:
    """Words as one lookup spelling: lowercase letters and digits only.

    ``sampling Rate``, ``samplingRate`` and ``sampling_rate`` are all ``samplingrate``.
    """
    return _spelling(''.join(words))


def _spelling(text: str) -> str:
    lowered = text.lower()
    if lowered.isascii() and lowered.isalnum():
        return lowered
    return _NOT_KEY_CHARACTER.sub('', lowered)


class HeaderPair(NamedTuple):
    """One ``key value`` pair of a header line, as :func:`header_pairs` found it.

    Attributes:
        key: the canonical name of the known key the words end with, or None.
        written: the words before the value as written, joined by spaces: the key,
            after any words that name no key.
        value: the value token, punctuation stripped; None if the key has none.
        exact: the words are exactly the key, with no unknown words before it.
    """

    key: str | None
    written: str
    value: str | None
    exact: bool


def header_pairs(tokens: Iterable[str], keys: Mapping[str, str]) -> Iterator[HeaderPair]:
    """The lenient ``key value`` pairs of one header line, in order; never raises.

    ``keys`` maps lookup spellings (:func:`key_spelling`) to canonical names. Accepted:
    ``key value``, ``key: value``, ``key = value;``, several pairs on a line, keys of
    several words (``sampling Rate``); ``: = ; ,`` around tokens are ignored. Words
    gather until the last of them spell a key (the longest spelling wins). The next
    token is its value, whatever it is (``Numframes: x`` is a bad value, not a bad
    key), unless it is a word the key absorbs (``_``) or a key by itself: then the
    first key has no value. Callers judge the pairs, and may stop at the first.
    """
    endings = {spelling[cut:] for spelling in keys for cut in range(len(spelling))}
    longest = max(map(len, keys), default=0)
    words: list[str] = []
    spellings: list[str] = []  # key_spelling of each word
    key, start, spelled = None, 0, ''  # the complete key, its first word, its spelling
    for token in tokens:
        bare = token.strip(HEADER_PUNCTUATION)
        if not bare:
            continue
        spelling = _spelling(bare) if is_word(bare) else None  # None: a value
        if key is not None:
            if spelling is not None and spelled + spelling in keys:  # 'frame _ height'
                words.append(bare)
                spellings.append(spelling)
                continue
            new_key = spelling in keys
            yield HeaderPair(key, ' '.join(words), None if new_key else bare, start == 0)
            words, spellings, key = [], [], None
            if not new_key:
                continue
        if spelling is None:
            yield HeaderPair(None, ' '.join(words), bare, False)
            words, spellings = [], []
        else:
            words.append(bare)
            spellings.append(spelling)
            key, start, spelled = _key_at_end(spellings, keys, endings, longest)
    if words:
        yield HeaderPair(key, ' '.join(words), None, key is not None and start == 0)


def _key_at_end(spellings: list[str], keys: Mapping[str, str], endings: set[str],
                longest: int) -> tuple[str | None, int, str]:
    """The known key the last words spell, the index of its first word, and its spelling.

    The longest spelling that is a key is taken; (None, 0, '') if the words spell none.
    """
    found: tuple[str | None, int, str] = (None, 0, '')
    if spellings[-1] and spellings[-1] not in endings:
        return found  # no key ends with this word: the quick answer on junk lines
    spelled = ''
    for start in range(len(spellings) - 1, max(len(spellings) - MAX_KEY_WORDS, 0) - 1, -1):
        spelled = spellings[start] + spelled
        if len(spelled) > longest:
            break
        if spelled in keys:
            found = (keys[spelled], start, spelled)
    return found
