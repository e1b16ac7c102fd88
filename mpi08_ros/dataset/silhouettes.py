"""Silhouette files: ``MPI_<actor>_<seq>_<take>_<frameRate>_<view>.mat`` and ``.dat``.

A file holds one camera view of a whole take: ``frameHeight``, ``frameWidth``,
``nframes``, ``samplingRate`` and ``frameRLE``, a 1 x nframes cell array of
run-length encoded masks (format description, section 1.4). MATLAB v5/v7 files
are read and checked by :mod:`.matv5`, v7.3 (HDF5) files with h5py, and the ``.dat``
text twin (header values, then one line of runs per frame) with our text reader.

Only the runs are kept in memory (a few bytes per run); masks are decoded one
frame at a time, on request. Frames are checked and their layouts detected in
batches, with numpy operations over a whole batch rather than a Python step per
frame (a take's open cost counts in every conversion).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mpi08_ros.dataset import matv5, rle
from mpi08_ros.dataset._text import (
    decode_bytes,
    describe_os_error,
    header_pairs,
    is_word,
    line_tokens,
    parse_ints,
    read_source_bytes,
)
from mpi08_ros.dataset.errors import DatasetWarning, SilhouetteError
from mpi08_ros.dataset.runstore import RunStore
from mpi08_ros.options import RLE_LAYOUT, RLE_ORDER

#: Images larger than this many pixels are refused (MPI08's are 1004 x 1004).
MAX_PIXELS = 1 << 26
#: A .mat or .dat silhouette file larger than this is refused.
MAX_FILE_BYTES = 1 << 30
#: Compressed .mat variables may not inflate beyond this many bytes in total
#: (a long real take's frameRLE is about 16 MB).
MAX_INFLATED_BYTES = 1 << 27
#: Variables of a silhouette file, with the spellings accepted in .dat headers.
_FIELDS = ('frameHeight', 'frameWidth', 'nframes', 'samplingRate')
_DAT_KEYS = {
    'frameheight': 'frameHeight', 'height': 'frameHeight',
    'framewidth': 'frameWidth', 'width': 'frameWidth',
    'nframes': 'nframes', 'numframes': 'nframes', 'frames': 'nframes',
    'samplingrate': 'samplingRate', 'framerate': 'samplingRate', 'fps': 'samplingRate',
}
_NAME_RE = re.compile(r'^MPI_([^_]+)_(.+)_([^_]+)_(\d+)_(\d+)\.(mat|dat)$', re.IGNORECASE)


@dataclass(frozen=True)
class SilhouetteName:
    """The components of ``MPI_<actor>_<seq>_<take>_<frameRate>_<view>.<ext>``."""

    actor: str
    sequence: str
    take: str
    frame_rate: int
    view: int
    extension: str

    @property
    def take_id(self) -> str:
        """``<actor>_<seq>_<take>``, the take selector."""
        return f'{self.actor}_{self.sequence}_{self.take}'


def parse_silhouette_name(filename: str) -> SilhouetteName | None:
    """Split a silhouette file name into its components, or None if it is not one."""
    match = _NAME_RE.match(filename)
    if not match:
        return None
    actor, sequence, take, rate, view, ext = match.groups()
    return SilhouetteName(actor, sequence, take, int(rate), int(view), ext.lower())


@dataclass(frozen=True)
class Silhouettes:
    """One view's silhouettes: header values and every frame's runs.

    Attributes:
        path: the file read.
        view: the view number from the file name (None if not an MPI name).
        height, width: image size in pixels.
        sampling_rate: frames per second as stored (``samplingRate``).
        order: pixel visiting order of the runs, ``column`` or ``row``.
        layouts: (N,) layout letter per frame (all equal unless detection fell
            back to per-frame).
        layout: the file's layout letter, or ``per-frame``.
        runs: every frame's run-length stream (bounded memory, see RunStore).
        warnings: problems that did not stop reading.
    """

    path: Path
    view: int | None
    height: int
    width: int
    sampling_rate: float
    order: str
    layout: str
    layouts: tuple[str, ...]
    runs: RunStore
    warnings: tuple[DatasetWarning, ...] = field(default=())

    @property
    def num_frames(self) -> int:
        """N, the number of frames."""
        return len(self.runs)

    def stream(self, frame: int) -> np.ndarray:
        """The raw RLE stream of one frame (int32)."""
        self._check(frame)
        return self.runs.get(frame)

    def foreground_runs(self, frame: int) -> rle.Runs:
        """Foreground intervals of one frame in visiting order."""
        return rle.foreground_runs(self.stream(frame), self.layouts[frame])

    def mask(self, frame: int, out: np.ndarray | None = None) -> np.ndarray:
        """Decode one frame: (H, W) uint8 row-major, 255 = person.

        Args:
            frame: 0-based frame index.
            out: optional (H, W) uint8 array to decode into.
        """
        return rle.decode(self.stream(frame), self.layouts[frame], self.height, self.width,
                          self.order, out)

    def _check(self, frame: int) -> None:
        if not 0 <= frame < self.num_frames:
            raise IndexError(f'{self.path}: frame {frame} out of range 0..{self.num_frames - 1}')


@dataclass(frozen=True)
class SilhouetteHeader:
    """A silhouette file's header values, read without its runs.

    Attributes:
        path: the file read.
        height, width: image size in pixels.
        num_frames: frames the header declares (``nframes``; :func:`read_silhouettes`
            checks it against the runs, this does not).
        sampling_rate: frames per second as stored (``samplingRate``).
    """

    path: Path
    height: int
    width: int
    num_frames: int
    sampling_rate: float


# --- reading the variables --------------------------------------------------------------

def _scalar(value, name: str, path: Path, positive_int: bool) -> float:
    array = np.asarray(value)
    if array.dtype == object or array.size != 1:
        raise SilhouetteError(path, f'{name} must be a single number, got an array of shape '
                              f'{array.shape}')
    try:
        number = float(array.reshape(-1)[0])
    except (TypeError, ValueError):
        raise SilhouetteError(path, f'{name} is not a number') from None
    if not np.isfinite(number) or number <= 0:
        raise SilhouetteError(path, f'{name} must be a positive number, got {number:g}')
    if positive_int and number != int(number):
        raise SilhouetteError(path, f'{name} must be an integer, got {number:g}')
    return number


def _as_stream(cell, frame: int, path: Path, limit: int) -> np.ndarray:
    array = np.asarray(cell)
    if array.dtype == object:
        raise SilhouetteError(path, 'frameRLE cell holds a nested cell, expected a numeric '
                              'vector', frame=frame)
    if array.dtype.kind not in 'biuf':
        raise SilhouetteError(path, f'frameRLE cell holds {array.dtype} data, expected numbers',
                              frame=frame)
    if array.size > limit:
        raise SilhouetteError(path, f'frameRLE cell holds {array.size} values, more than an '
                              f'image of this size can need ({limit})', frame=frame)
    flat = array.reshape(-1)
    if flat.dtype.kind == 'f':
        with np.errstate(invalid='ignore'):  # NaN/inf are reported below, not warned about
            whole = flat.astype(np.int64)
        if not np.array_equal(whole, flat):  # NaN, infinities and fractions all differ
            problem = 'not finite' if not np.all(np.isfinite(flat)) else 'not integers'
            raise SilhouetteError(path, f'run lengths are {problem}', frame=frame)
        return whole
    return flat.astype(np.int64)


def _read_mat_v5(data: bytes, path: Path) -> dict:
    return matv5.read_variables(data, path, set(_FIELDS) | {'frameRLE'}, MAX_INFLATED_BYTES)


def _read_mat_v5_header(path: Path) -> dict:
    return matv5.read_header_variables(path, set(_FIELDS), MAX_INFLATED_BYTES)


def _hdf5_errors(path: Path, frame: int | None = None):
    """Translate whatever h5py raises on a damaged file into a SilhouetteError."""
    import contextlib

    @contextlib.contextmanager
    def guard():
        try:
            yield
        except SilhouetteError:
            raise
        except Exception as exc:  # h5py raises OSError, RuntimeError, KeyError, ValueError...
            raise SilhouetteError(path, f'not a readable MATLAB v7.3 (HDF5) file: '
                                  f'{type(exc).__name__}: {exc}', frame=frame) from None
    return guard()


def _read_mat_v73(path: Path) -> dict:
    with _hdf5_errors(path):
        return _read_mat_v73_unguarded(path)


def _read_mat_v73_unguarded(path: Path) -> dict:
    import h5py

    handle = h5py.File(path, 'r')
    with handle:
        out: dict = {}
        for name in list(_FIELDS) + ['frameRLE']:
            link = handle.get(name, getlink=True)
            if link is None:
                continue
            if not isinstance(link, h5py.HardLink):
                raise SilhouetteError(path, f'{name} is a link ({type(link).__name__}); links '
                                      f'are not followed')
            node = handle[name]
            if not isinstance(node, h5py.Dataset):
                raise SilhouetteError(path, f'{name} is not a dataset')
            _check_dataset(node, name, path)
            if name != 'frameRLE':
                if node.size > 16:
                    raise SilhouetteError(path, f'{name} must be a single number')
                out[name] = node[()]
                continue
            if node.dtype != h5py.ref_dtype:
                raise SilhouetteError(path, 'frameRLE must be a cell array (object references)')
            if node.size > MAX_PIXELS:
                raise SilhouetteError(path, f'frameRLE has {node.size} cells (refused)')
            out[name] = _V73Cells(path)
        return out


class _V73Cells:
    """frameRLE of a v7.3 file, read one referenced cell at a time."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __iter__(self):
        with _hdf5_errors(self.path):
            yield from self._cells()

    def _cells(self):
        import h5py

        path = self.path
        with h5py.File(path, 'r') as handle:
            refs = handle['frameRLE'][()].reshape(-1)
            total = 0
            for frame, ref in enumerate(refs):
                if not ref:
                    raise SilhouetteError(path, 'frameRLE cell holds a null reference',
                                          frame=frame)
                try:
                    target = handle[ref]
                except (KeyError, ValueError, OSError, RuntimeError) as exc:
                    raise SilhouetteError(path, f'frameRLE cell holds a dangling reference '
                                          f'({exc})', frame=frame) from None
                if not isinstance(target, h5py.Dataset):
                    raise SilhouetteError(path, 'frameRLE cell does not reference a dataset',
                                          frame=frame)
                _check_dataset(target, f'frameRLE cell {frame}', path)
                total += target.size * max(target.dtype.itemsize, 1)
                if total > MAX_INFLATED_BYTES:
                    raise SilhouetteError(path, f'frameRLE cells hold more than '
                                          f'{MAX_INFLATED_BYTES} bytes (refused)')
                if target.attrs.get('MATLAB_empty', 0):
                    yield np.zeros(0)
                else:
                    yield target[()]


def _check_dataset(node, name: str, path: Path) -> None:
    if node.external:
        raise SilhouetteError(path, f'{name} stores its data in an external file (refused)')
    if getattr(node, 'is_virtual', False):
        raise SilhouetteError(path, f'{name} is a virtual dataset mapping other files (refused)')


#: Frames checked together (bounds the temporary arrays to a few MB).
BATCH_FRAMES = 512


class _Batch(NamedTuple):
    """Consecutive frames' streams: frame k's is ``values[offsets[k]:offsets[k + 1]]``.

    ``lines`` are their line numbers in a .dat file (None elsewhere).
    """

    values: np.ndarray
    offsets: np.ndarray
    lines: list[int | None]


def _pack(streams: list[np.ndarray], lines: list[int | None]) -> _Batch:
    offsets = np.zeros(len(streams) + 1, dtype=np.int64)
    np.cumsum([stream.size for stream in streams], out=offsets[1:])
    values = (np.concatenate(streams).astype(np.int64, copy=False) if offsets[-1]
              else np.zeros(0, dtype=np.int64))
    return _Batch(values, offsets, lines)


def _batched(frames) -> Iterator[_Batch]:
    """Batches of (line, stream) pairs.

    A frame that fails to parse is raised only once the frames before it were handed on,
    so the first bad frame is the one reported.
    """
    streams: list[np.ndarray] = []
    lines: list[int | None] = []
    iterator = iter(frames)
    while True:
        try:
            line, stream = next(iterator)
        except StopIteration:
            break
        except SilhouetteError:
            if streams:
                yield _pack(streams, lines)
            raise
        streams.append(stream)
        lines.append(line)
        if len(streams) == BATCH_FRAMES:
            yield _pack(streams, lines)
            streams, lines = [], []
    if streams:
        yield _pack(streams, lines)


def _cell_batches(raw: dict, path: Path, height: int, width: int) -> Iterator[_Batch]:
    """Batches of a frameRLE cell array's frames.

    Cells already in memory (v5) are released as they are converted.
    """
    cells = raw.pop('frameRLE')
    limit = 2 * height * width + 2
    if isinstance(cells, _V73Cells):
        yield from _batched((None, _as_stream(cell, frame, path, limit))
                            for frame, cell in enumerate(cells))
        return
    array = np.asarray(cells)
    del cells
    if array.dtype != object:
        raise SilhouetteError(path, f'frameRLE must be a cell array, got {array.dtype} data of '
                              f'shape {array.shape}')
    if array.ndim > 2 or (array.ndim == 2 and min(array.shape) > 1):
        raise SilhouetteError(path, f'frameRLE must be a 1 x nframes cell array, got shape '
                              f'{array.shape}')
    flat = array.reshape(-1)
    for begin in range(0, flat.shape[0], BATCH_FRAMES):
        end = min(begin + BATCH_FRAMES, flat.shape[0])
        batch = _numeric_cells(list(flat[begin:end]), limit)
        if batch is None:  # something to refuse: find and name the first bad frame
            yield from _batched((None, _as_stream(flat[frame], frame, path, limit))
                                for frame in range(begin, end))
        else:
            yield batch
        flat[begin:end] = None  # the loaded cells are no longer needed


def _numeric_cells(cells: list, limit: int) -> _Batch | None:
    """The batch of cells that :func:`_as_stream` would all accept, at once.

    None if one of them would be refused.
    """
    kinds = set()
    for cell in cells:
        if not isinstance(cell, np.ndarray) or cell.size > limit:
            return None
        kinds.add(cell.dtype.kind)
    if not kinds <= set('biuf') or ('f' in kinds and len(kinds) > 1):
        return None  # refused cells, or ints beside floats: converted one by one
    streams = [cell.reshape(-1) for cell in cells]
    if 'f' not in kinds:
        return _pack(streams, [None] * len(cells))
    floats = np.concatenate(streams).astype(np.float64, copy=False) if streams else \
        np.zeros(0)
    with np.errstate(invalid='ignore'):  # NaN/inf are refused below, not warned about
        whole = floats.astype(np.int64)
    if not np.array_equal(whole, floats):  # NaN, infinities and fractions all differ
        return None
    offsets = np.zeros(len(cells) + 1, dtype=np.int64)
    np.cumsum([stream.size for stream in streams], out=offsets[1:])
    return _Batch(whole, offsets, [None] * len(cells))


def _dat_lines(path: Path):
    """(line number, tokens) of a .dat file's non-blank, non-comment lines.

    The lines are read and decoded (UTF-8, else Latin-1) one at a time: the file is never
    read whole.
    """
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise SilhouetteError(path, 'is a directory, expected a file')
        if size > MAX_FILE_BYTES:
            raise SilhouetteError(path, f'is {size} bytes, over the {MAX_FILE_BYTES} byte limit')
        stream = open(path, 'rb')
    except OSError as exc:
        raise SilhouetteError(path, describe_os_error(exc)) from None
    with stream:
        for number, raw in enumerate(stream, 1):
            if b'\x00' in raw:
                raise SilhouetteError(path, 'is not a text file (binary data)', line=number)
            tokens = line_tokens(decode_bytes(raw))
            if tokens:
                yield number, tokens


def _parse_dat_header(lines, path: Path) -> tuple[dict, tuple[int, list[str]] | None]:
    """Header key/value lines up to the first line of runs (which is returned).

    Lenient (see ``_text.header_pairs``): ``key value``, ``key: value``,
    ``key = value;``, several pairs on a line, keys of several words (``sampling
    Rate``). A file without keys whose first line holds four numbers takes them as
    frameHeight frameWidth nframes samplingRate, in the order of the format
    description.
    """
    header: dict = {}
    for number, tokens in lines:
        if not is_word(tokens[0]):
            if not header and len(tokens) == 4:
                return _keyless_header(tokens, path, number)
            return header, (number, tokens)
        header.update(_dat_header_line(tokens, path, number))
    return header, None


def _dat_header_line(tokens: list[str], path: Path, number: int) -> dict[str, float]:
    """One header line's values by field name; every word must be part of a known key."""
    values: dict[str, float] = {}
    for pair in header_pairs(tokens, _DAT_KEYS):
        if pair.value is None:
            raise SilhouetteError(path, f'header key {pair.written!r} has no value', line=number)
        if not pair.exact or pair.key is None:
            raise SilhouetteError(path, f'unknown header key {pair.written!r} (expected '
                                  f'frameHeight, frameWidth, nframes, samplingRate)', line=number)
        try:
            if is_word(pair.value):
                raise ValueError(pair.value)  # 'inf' and 'nan' are words here, as before
            values[pair.key] = float(pair.value)
        except ValueError:
            raise SilhouetteError(path, f'header value {pair.value!r} is not a number',
                                  line=number) from None
    return values


def _keyless_header(tokens: list[str], path: Path, number: int):
    try:
        values = [float(token.strip(';,')) for token in tokens]
    except ValueError:
        raise SilhouetteError(path, 'the first line is neither a header nor a frame of runs',
                              line=number) from None
    return dict(zip(_FIELDS, values)), None


def _dat_streams(lines, first, path: Path, limit: int):
    if first is not None:
        lines = _chain_first(first, lines)
    for number, tokens in lines:
        if len(tokens) > limit:
            raise SilhouetteError(path, f'{len(tokens)} run values, more than an image of this '
                                  f'size can need ({limit})', line=number)
        yield number, parse_ints(tokens, path, number, SilhouetteError, 'run lengths')


def _chain_first(first, rest):
    yield first
    yield from rest


def read_silhouettes(path: Path | str, *, layout: str = 'auto', order: str = 'column',
                     view: int | None = None) -> Silhouettes:
    """Read a silhouette ``.mat`` (v5/v7/v7.3) or ``.dat`` file and detect its layout.

    Args:
        path: the file.
        layout: ``auto`` (detect once per file from all frames), or ``A``/``B``/``C``.
        order: ``column`` (MATLAB ``img(:)``, default) or ``row``.
        view: view number; taken from the MPI file name when omitted.

    Raises:
        SilhouetteError: naming the file and, where it applies, the frame (0-based)
            or line.
    """
    path = Path(path)
    layout = RLE_LAYOUT.check(layout)
    order = RLE_ORDER.check(order)
    if view is None:
        name = parse_silhouette_name(path.name)
        view = name.view if name else None
    is_dat = path.suffix.lower() == '.dat'
    if is_dat:
        lines = _dat_lines(path)
        raw, first = _parse_dat_header(lines, path)
    else:
        data = read_source_bytes(path, SilhouetteError, MAX_FILE_BYTES)
        kind = _mat_kind(data, path)
        if kind == '7.3':
            del data
            raw = _read_mat_v73(path)
        else:
            raw = _read_mat_v5(data, path)
            del data
    header = _header(raw, path, () if is_dat else ('frameRLE',))
    height, width, declared = header.height, header.width, header.num_frames
    rate = header.sampling_rate
    if is_dat:
        batches = _batched(_dat_streams(lines, first, path, 2 * height * width + 2))
        count_what, count_unit = 'the file has', 'frame lines'
    else:
        batches = _cell_batches(raw, path, height, width)
        count_what, count_unit = 'frameRLE has', 'cells'
    result = _detect(path, view, height, width, rate, order, layout, batches)
    if result.num_frames != declared:
        raise SilhouetteError(path, f'nframes is {declared} but {count_what} {result.num_frames} '
                              f'{count_unit}')
    return result


def _mat_kind(head: bytes, path: Path) -> str:
    """``5`` (MATLAB v5/v7) or ``7.3`` (HDF5) from a .mat file's first 520 bytes."""
    if head[:8] == b'\x89HDF\r\n\x1a\n' or head[512:520] == b'\x89HDF\r\n\x1a\n':
        return '7.3'
    if len(head) >= 128 and head[124:126] in (b'\x00\x01', b'\x01\x00'):
        return '5'
    if len(head) >= 128 and head[124:126] in (b'\x00\x02', b'\x02\x00'):
        return '7.3'
    raise SilhouetteError(path, 'not a MATLAB v5/v7/v7.3 .mat file (unrecognised header)')


def _header(raw: dict, path: Path, also: tuple[str, ...] = ()) -> SilhouetteHeader:
    """The checked header values of a file's variables (``also``: further required ones)."""
    missing = [name for name in _FIELDS + also if name not in raw]
    if missing:
        raise SilhouetteError(path, f'missing {", ".join(missing)} (found: '
                              f'{", ".join(sorted(raw)) or "nothing"})')
    height = int(_scalar(raw['frameHeight'], 'frameHeight', path, True))
    width = int(_scalar(raw['frameWidth'], 'frameWidth', path, True))
    declared = int(_scalar(raw['nframes'], 'nframes', path, True))
    rate = _scalar(raw['samplingRate'], 'samplingRate', path, False)
    if height * width > MAX_PIXELS:
        raise SilhouetteError(path, f'frameHeight x frameWidth = {height}x{width} exceeds the '
                              f'{MAX_PIXELS} pixel limit')
    return SilhouetteHeader(path, height, width, declared, rate)


def read_silhouette_header(path: Path | str) -> SilhouetteHeader:
    """Read only a silhouette file's header values (size, ``nframes``, ``samplingRate``).

    What is read is a ``.dat`` file up to its first line of runs, a v5/v7 ``.mat`` file's
    small variables (the first bytes of ``frameRLE`` name it and it is skipped), or a v7.3
    file's scalar datasets. ``nframes`` is taken as written.

    Raises:
        SilhouetteError: naming the file.
    """
    path = Path(path)
    if path.suffix.lower() == '.dat':
        raw, _ = _parse_dat_header(_dat_lines(path), path)
        return _header(raw, path)
    try:
        if path.is_dir():
            raise SilhouetteError(path, 'is a directory, expected a file')
        size = path.stat().st_size
        with open(path, 'rb') as stream:
            head = stream.read(520)
    except OSError as exc:
        raise SilhouetteError(path, describe_os_error(exc)) from None
    if size > MAX_FILE_BYTES:
        raise SilhouetteError(path, f'is {size} bytes, over the {MAX_FILE_BYTES} byte limit for '
                              f'this file type')
    raw = _read_mat_v73(path) if _mat_kind(head, path) == '7.3' else _read_mat_v5_header(path)
    return _header(raw, path)


#: Layout bits (rle.LAYOUT_BITS) -> the preferred layout among them.
_CHOICE = {bits: rle.choose_layout({name for name, bit in rle.LAYOUT_BITS.items() if bits & bit})
           for bits in range(1, 8)}


def _detect(path: Path, view: int | None, height: int, width: int, rate: float, order: str,
            forced: str, batches: Iterator[_Batch]) -> Silhouettes:
    """Store each frame's runs and decide the layout from all of them."""
    total = height * width
    warnings: list[DatasetWarning] = []
    fits: list[np.ndarray] = []
    store = RunStore()
    done = 0
    for batch in batches:
        candidates = rle.fitting_layouts_batch(batch.values, batch.offsets, total)
        if forced != 'auto':
            refused = np.flatnonzero((candidates & rle.LAYOUT_BITS[forced]) == 0)
            problem = f'runs do not fit RLE layout {forced}'
            candidates = np.full_like(candidates, rle.LAYOUT_BITS[forced])
        else:
            refused = np.flatnonzero(candidates == 0)
            problem = 'no RLE layout fits'
        if refused.size:
            k = int(refused[0])
            stream = batch.values[batch.offsets[k]:batch.offsets[k + 1]]
            raise SilhouetteError(path, f'{problem}: '
                                  f'{rle.describe_sums(stream, total, height, width)}',
                                  line=batch.lines[k], frame=done + k)
        store.extend(batch.values, batch.offsets)
        fits.append(candidates)
        done += candidates.size
    store.finish()
    every = np.concatenate(fits) if fits else np.zeros(0, dtype=np.uint8)
    common = int(np.bitwise_and.reduce(every)) if every.size else rle.LAYOUT_BITS['A']
    if common:
        layout = _CHOICE[common]
        layouts = (layout,) * every.size
    else:
        layouts = tuple(_CHOICE[bits] for bits in every.tolist())
        counts = {name: layouts.count(name) for name in rle.LAYOUTS if name in layouts}
        layout = 'per-frame'
        warnings.append(DatasetWarning(
            path, 'frames fit no single RLE layout; detected per frame (' +
            ', '.join(f'{name}: {count} frames' for name, count in counts.items()) + ')'))
    return Silhouettes(path=path, view=view, height=height, width=width, sampling_rate=rate,
                       order=order, layout=layout, layouts=layouts, runs=store,
                       warnings=tuple(warnings))


__all__ = ['SilhouetteHeader', 'SilhouetteName', 'Silhouettes', 'parse_silhouette_name',
           'read_silhouette_header', 'read_silhouettes']
