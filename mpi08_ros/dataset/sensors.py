"""``SensorOris*.dat``: per-frame IMU orientations as (w, x, y, z) quaternions.

Layout (format description, section 1.2)::

    Numframes: N NumSensors S
    <body part text> <joint id> ... (S entries; the text may be several tokens)
    q1w q1x q1y q1z ... qSw qSx qSy qSz      one line per frame, N lines

Three variants of the same stream exist, told apart by file-name prefix; the
longest matching prefix wins (``SensorOrisTaSaOnlyGlobal`` starts with
``SensorOrisTaSa``, which starts with ``SensorOrisTa``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mpi08_ros.dataset._text import (
    Source,
    describe_os_error,
    header_pairs,
    line_tokens,
    parse_floats,
    read_text,
    source_path,
    token_lines,
)
from mpi08_ros.dataset.errors import DatasetWarning, SensorFormatError
from mpi08_ros.options import ORIENTATIONS

#: Orientation variants by file-name prefix, longest first so it wins.
VARIANT_PREFIXES: tuple[tuple[str, str], ...] = (
    ('SensorOrisTaSaOnlyGlobal', 'global'),
    ('SensorOrisTaSa', 'calibrated'),
    ('SensorOrisTa', 'aligned'),
)
#: The variants, in the order the ``orientations`` option lists them.
VARIANTS = ORIENTATIONS.choices

#: Quaternions whose norm is off by more than this are renormalised (warning).
NORM_TOLERANCE = 1e-3
#: Beyond this they are an error.
NORM_ERROR_TOLERANCE = 1e-2


def variant_of(filename: str) -> str | None:
    """The orientation variant a file name's prefix selects, or None."""
    lowered = filename.lower()
    for prefix, variant in VARIANT_PREFIXES:
        if lowered.startswith(prefix.lower()):
            return variant
    return None


def sanitize_sensor_names(raw_names: list[str]) -> list[str]:
    """Topic-safe, unique sensor names from the header's body-part texts.

    Lowercase; each run of characters outside [a-z0-9] becomes one ``_``; leading
    and trailing ``_`` are trimmed. A name that is then empty or starts with a
    digit becomes ``sensor<k>`` (k is the 1-based position). Repeats get ``_2``,
    ``_3``, ... in order of appearance.
    """
    names = []
    for position, raw in enumerate(raw_names, 1):
        name = re.sub(r'[^a-z0-9]+', '_', raw.lower()).strip('_')
        if not name or name[0].isdigit():
            name = f'sensor{position}'
        names.append(name)
    seen: dict[str, int] = {}
    taken = set(names)
    unique = []
    for name in names:
        count = seen.get(name, 0) + 1
        seen[name] = count
        if count == 1:
            unique.append(name)
            continue
        candidate = f'{name}_{count}'
        while candidate in taken:  # a literal 'x_2' elsewhere in the header
            count += 1
            candidate = f'{name}_{count}'
        seen[name] = count
        taken.add(candidate)
        unique.append(candidate)
    return unique


@dataclass(frozen=True)
class SensorStream:
    """One parsed SensorOris file.

    Attributes:
        path: the file read.
        variant: ``calibrated`` | ``global`` | ``aligned`` (None if the name has no
            known prefix).
        names: S topic-safe sensor names (see :func:`sanitize_sensor_names`).
        body_parts: S body-part texts as written in the header.
        joint_ids: (S,) int64 mesh joint ids the sensors are attached to.
        quaternions: (N, S, 4) float64 unit quaternions, (w, x, y, z) order as
            stored, orientation of the sensor in the world frame (y-up).
        first_line: 1-based line number of frame 0's data line.
        warnings: problems that did not stop parsing.
    """

    path: Path
    variant: str | None
    names: tuple[str, ...]
    body_parts: tuple[str, ...]
    joint_ids: np.ndarray
    quaternions: np.ndarray
    first_line: int
    warnings: tuple[DatasetWarning, ...] = field(default=())

    @property
    def num_frames(self) -> int:
        """N, the number of frames."""
        return int(self.quaternions.shape[0])

    @property
    def num_sensors(self) -> int:
        """S, the number of sensors."""
        return int(self.quaternions.shape[1])


#: The header's keys, by lookup spelling (see _text.header_pairs).
_COUNT_KEYS = {'numframes': 'numframes', 'numsensors': 'numsensors'}


def _parse_counts(tokens: list[str], path: Path, line: int) -> tuple[int, int]:
    # Lenient about 'Numframes: 406 NumSensors 5', 'Numframes 406 NumSensors: 5', ...;
    # words that are not keys are ignored.
    values = {pair.key: pair.value for pair in header_pairs(tokens, _COUNT_KEYS)
              if pair.key is not None and pair.value is not None}
    what = 'header "Numframes: N NumSensors S"'
    if set(values) != {'numframes', 'numsensors'}:
        raise SensorFormatError(path, f'{what} expected, found {" ".join(tokens)!r}', line=line)
    counts = []
    for key in ('numframes', 'numsensors'):
        try:
            counts.append(int(values[key]))
        except ValueError:
            raise SensorFormatError(path, f'{what}: {key} {values[key]!r} is not an integer',
                                    line=line) from None
    frames, sensors = counts
    if frames < 0 or sensors <= 0:
        raise SensorFormatError(path, f'{what}: need Numframes >= 0 and NumSensors >= 1, got '
                                f'{frames} and {sensors}', line=line)
    return frames, sensors


def _is_int(token: str) -> bool:
    return re.fullmatch(r'[+-]?\d+', token) is not None


def _parse_sensor_line(tokens: list[str], count: int, path: Path,
                       line: int) -> tuple[list[str], list[int]]:
    parts: list[str] = []
    texts: list[str] = []
    ids: list[int] = []
    for token in tokens:
        if _is_int(token):
            texts.append(' '.join(parts))
            ids.append(int(token))
            parts = []
        else:
            parts.append(token)
    what = f'sensor line ({count} x "<body part> <joint id>")'
    if parts:
        raise SensorFormatError(path, f'{what}: {" ".join(parts)!r} at the end has no joint id',
                                line=line)
    if len(ids) != count:
        raise SensorFormatError(path, f'{what}: found {len(ids)} sensors, the header says '
                                f'{count}', line=line)
    return texts, ids


def read_sensor_header(path: Path | str) -> tuple[int, int]:
    """(Numframes, NumSensors) of a SensorOris*.dat file, read from its first line only.

    They are as written (:func:`read_sensor_stream` checks them against the lines that
    follow). A file whose header is not a plain ASCII line near the top is read whole.

    Raises:
        SensorFormatError: naming the file and line.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise SensorFormatError(path, 'is a directory, expected a file')
        with open(path, 'rb') as stream:
            for number, raw in enumerate(stream, 1):
                if number > 10_000 or len(raw) > 1 << 20 or not raw.isascii():
                    # No plain header in a sane place (or its decoding depends on the rest
                    # of the file): the full reader decides.
                    break
                tokens = line_tokens(raw.decode('ascii'))
                if tokens:
                    return _parse_counts(tokens, path, number)
    except OSError as exc:
        raise SensorFormatError(path, describe_os_error(exc)) from None
    parsed = read_sensor_stream(path)
    return parsed.num_frames, parsed.num_sensors


def read_sensor_stream(source: Source) -> SensorStream:
    """Parse a SensorOris*.dat file (path or stream).

    Quaternion norms off by more than 1e-3 (at most 1e-2) are renormalised with
    one warning; larger errors, zero and non-finite values raise.

    Raises:
        SensorFormatError: naming file, line and (for quaternions) the sensor.
    """
    path = source_path(source)
    lines = token_lines(read_text(source, SensorFormatError))
    if not lines:
        raise SensorFormatError(path, 'file is empty (expected "Numframes: N NumSensors S")')
    # The header's counts are only compared with the lines that exist; arrays are
    # sized from those lines, never from the header.
    frames, sensors = _parse_counts(lines[0][1], path, lines[0][0])
    if len(lines) < 2:
        raise SensorFormatError(path, 'missing the sensor line after the header',
                                line=lines[0][0])
    texts, ids = _parse_sensor_line(lines[1][1], sensors, path, lines[1][0])
    names = sanitize_sensor_names(texts)

    data = lines[2:]
    if len(data) < frames:
        last = data[-1][0] if data else lines[1][0]
        raise SensorFormatError(path, f'Numframes is {frames} but only {len(data)} frame lines '
                                f'follow (file truncated?)', line=last)
    if len(data) > frames:
        raise SensorFormatError(path, f'Numframes is {frames} but more frame lines follow: '
                                f'extra data', line=data[frames][0])

    width = 4 * sensors
    for number, tokens in data:
        if len(tokens) != width:
            raise SensorFormatError(path, f'frame line: expected {width} numbers '
                                    f'({sensors} quaternions w x y z), found {len(tokens)}',
                                    line=number)
    quaternions = np.empty((frames, sensors, 4), dtype=np.float64)
    for row, (number, tokens) in enumerate(data):
        quaternions[row] = parse_floats(tokens, path, number, SensorFormatError,
                                        'frame line').reshape(sensors, 4)

    warnings: list[DatasetWarning] = []
    if frames:
        norms = np.linalg.norm(quaternions, axis=2)
        off = np.abs(norms - 1.0)
        bad = (norms == 0) | (off > NORM_ERROR_TOLERANCE)
        if np.any(bad):
            row, sensor = (int(x[0]) for x in np.nonzero(bad))
            problem = 'is zero' if norms[row, sensor] == 0 else \
                f'has norm {norms[row, sensor]:.6g} (a unit quaternion is expected)'
            raise SensorFormatError(
                path, f'sensor {sensor + 1} ({names[sensor]}): quaternion '
                f'{quaternions[row, sensor].tolist()} {problem}', line=data[row][0], frame=row)
        fix = off > NORM_TOLERANCE
        if np.any(fix):
            warnings.append(DatasetWarning(
                path, f'{int(np.count_nonzero(fix))} quaternions had norms off by more than '
                f'{NORM_TOLERANCE:g} (up to {float(off.max()):.3g}); normalised'))
            quaternions[fix] /= norms[fix][:, None]

    return SensorStream(
        path=path,
        variant=variant_of(path.name),
        names=tuple(names),
        body_parts=tuple(texts),
        joint_ids=np.array(ids, dtype=np.int64),
        quaternions=quaternions,
        first_line=data[0][0] if data else lines[1][0] + 1,
        warnings=tuple(warnings),
    )
