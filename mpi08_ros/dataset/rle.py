"""Run-length encoded silhouette masks: layouts, detection, decoding and encoding.

The MPI08 demo code's exact run-length layout is not documented, so three
layouts are supported (and detected):

* ``A``: alternating run lengths starting with a background run (which may be
  0), summing to H*W.
* ``B``: the first pixel's value (0 or 1), then alternating run lengths summing
  to H*W.
* ``C``: (value, count) pairs, values 0/1 or 0/255, counts summing to H*W.

Pixels are visited column-major (MATLAB ``img(:)``) by default, or row-major.
Masks are always returned row-major, ``uint8`` H x W, 255 = person, 0 = background.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpi08_ros.options import RLE_LAYOUTS, RLE_ORDERS

try:  # our C decoder (optional, built by setup.py): faster than numpy's path (bench/README.md)
    from mpi08_ros.dataset import _rlefill
except ImportError:  # pragma: no cover - a pure-Python install decodes with numpy
    _rlefill = None  # type: ignore[assignment]

LAYOUTS = RLE_LAYOUTS
ORDERS = RLE_ORDERS
#: When several layouts fit every frame of a file, the first of these is taken:
#: B over A (A would put the person on the image corner in every frame), and C
#: over A (A would make every frame all-person).
PREFERENCE = ('B', 'C', 'A')

FOREGROUND = 255


@dataclass(frozen=True)
class Runs:
    """One frame's decoded run structure: foreground intervals in visiting order.

    Attributes:
        starts: (R,) int64 flat start index of each foreground run.
        ends: (R,) int64 flat end index (exclusive).
    """

    starts: np.ndarray
    ends: np.ndarray


def _sums(stream: np.ndarray) -> dict[str, int | None]:
    """What each layout's runs sum to for this stream (None: layout impossible)."""
    n = stream.shape[0]
    if n == 0:
        return {'A': 0, 'B': None, 'C': None}
    total = int(stream.sum())
    first = int(stream[0])
    out: dict[str, int | None] = {'A': total, 'B': total - first if first in (0, 1) else None,
                                  'C': None}
    if n % 2 == 0:
        values = stream[0::2]
        low, high = int(values.min()), int(values.max())
        if low >= 0 and (high <= 1 or (high == 255 and not np.any((values != 0) &
                                                                   (values != 255)))):
            out['C'] = int(stream[1::2].sum())
    return out


def fitting_layouts(stream: np.ndarray, total: int) -> list[str]:
    """The layouts whose runs sum to ``total`` = H*W for this frame's stream."""
    if stream.shape[0] == 0 or int(stream.min()) < 0:
        return []
    return [layout for layout, value in _sums(stream).items() if value == total]


#: Bits of :func:`fitting_layouts_batch`'s result, one per layout.
LAYOUT_BITS: dict[str, int] = {'A': 1, 'B': 2, 'C': 4}


def fitting_layouts_batch(values: np.ndarray, offsets: np.ndarray, total: int) -> np.ndarray:
    """:func:`fitting_layouts` of many frames at once, without a Python step per frame.

    Args:
        values: (V,) int64, the frames' streams one after the other.
        offsets: (F + 1,) int64, frame f's stream is ``values[offsets[f]:offsets[f + 1]]``.
        total: H*W.

    Returns:
        (F,) uint8, per frame the OR of :data:`LAYOUT_BITS` of the layouts that fit.
    """
    counts = np.diff(offsets)
    fits = np.zeros(counts.size, dtype=np.uint8)
    nonempty = np.flatnonzero(counts > 0)
    if nonempty.size == 0:
        return fits
    starts = offsets[nonempty]
    # reduceat over the starts of the non-empty frames reduces exactly each one's values.
    valid = (np.ones(nonempty.size, dtype=bool) if values.min() >= 0 else
             ~np.logical_or.reduceat(values < 0, starts))
    sums = np.add.reduceat(values, starts)
    first = values[starts]
    bits = np.where(valid & (sums == total), LAYOUT_BITS['A'], 0).astype(np.uint8)
    bits |= np.where(valid & ((first == 0) | (first == 1)) & (sums - first == total),
                     LAYOUT_BITS['B'], 0).astype(np.uint8)
    # Layout C needs an even count and only 0/1 or 0/255 values at even positions: test
    # the frames that pass on their first and third values, rarely those of A or B files.
    third = np.where(counts[nonempty] > 2, values[np.minimum(starts + 2, values.size - 1)], 0)
    maybe = np.flatnonzero(valid & (counts[nonempty] % 2 == 0) & np.isin(first, (0, 1, 255)) &
                           np.isin(third, (0, 1, 255)))
    if maybe.size:
        frames = nonempty[maybe]
        sub_counts = counts[frames]
        sub_offsets = np.zeros(frames.size + 1, dtype=np.int64)
        np.cumsum(sub_counts, out=sub_offsets[1:])
        picked = np.repeat(offsets[frames] - sub_offsets[:-1], sub_counts) + \
            np.arange(sub_offsets[-1])
        sub = values[picked]
        sub_starts = sub_offsets[:-1]
        odd = ((np.arange(sub.size) - np.repeat(sub_starts, sub_counts)) & 1).astype(bool)
        c_sums = np.add.reduceat(np.where(odd, sub, 0), sub_starts)
        even = ~odd
        not_01 = np.logical_or.reduceat(even & (sub > 1), sub_starts)
        not_0_255 = np.logical_or.reduceat(even & (sub != 0) & (sub != 255), sub_starts)
        bits[maybe] |= np.where(~(not_01 & not_0_255) & (c_sums == total),
                                LAYOUT_BITS['C'], 0).astype(np.uint8)
    fits[nonempty] = bits
    return fits


def describe_sums(stream: np.ndarray, total: int, height: int, width: int) -> str:
    """Why no layout fits, in words, for error messages."""
    if stream.shape[0] == 0:
        return f'the frame has no runs; H*W is {height}x{width} = {total}'
    negative = np.nonzero(stream < 0)[0]
    if negative.size:
        k = int(negative[0])
        return f'negative run length {int(stream[k])} at position {k + 1}'
    sums = _sums(stream)
    parts = [f'runs sum to {sums["A"]} (layout A)']
    if sums['B'] is not None:
        parts.append(f'{sums["B"]} after the first value (B)')
    if sums['C'] is not None:
        parts.append(f'counts sum to {sums["C"]} (C)')
    return ', '.join(parts) + f'; H*W is {height}x{width} = {total}'


def choose_layout(candidates: set[str]) -> str:
    """The preferred layout among those that fit (see :data:`PREFERENCE`)."""
    for layout in PREFERENCE:
        if layout in candidates:
            return layout
    raise ValueError('no candidate layout')


def foreground_runs(stream: np.ndarray, layout: str) -> Runs:
    """Foreground intervals (flat, visiting order) of a stream in a given layout.

    The stream must fit the layout (see :func:`fitting_layouts`).
    """
    stream = np.asarray(stream)
    if stream.dtype.kind not in 'iu':
        stream = stream.astype(np.int64)
    if layout == 'A':
        lengths = stream
        first_foreground = 1  # odd runs are the person
    elif layout == 'B':
        lengths = stream[1:]
        first_foreground = 0 if stream[0] == 1 else 1
    elif layout == 'C':
        lengths = stream[1::2].astype(np.int64)
        ends = np.cumsum(lengths)
        fg = stream[0::2] != 0
        return Runs(starts=(ends - lengths)[fg & (lengths > 0)], ends=ends[fg & (lengths > 0)])
    else:
        raise ValueError(f'unknown RLE layout {layout!r}')
    ends = np.cumsum(lengths, dtype=np.int64)
    pick = slice(first_foreground, None, 2)
    picked = lengths[pick]
    ends = ends[pick]
    starts = ends - picked
    if picked.all():  # no empty foreground run to drop (the usual case)
        return Runs(starts=starts, ends=ends)
    keep = picked > 0
    return Runs(starts=starts[keep], ends=ends[keep])


#: 0, 255, 0, 255, ...: the values np.repeat expands (sliced, not rebuilt per mask).
_ALTERNATING = np.tile(np.array([0, FOREGROUND], dtype=np.uint8), 1 << 12)


def _alternating(starts: np.ndarray, ends: np.ndarray, span: int) -> np.ndarray:
    """(span,) uint8: 0, then 255 on each [start, end), 0 between; one np.repeat."""
    bounds = np.empty(2 * starts.size + 2, dtype=np.int64)
    bounds[0] = 0
    bounds[1:-1:2] = starts
    bounds[2:-1:2] = ends
    bounds[-1] = span
    if bounds.size - 1 <= _ALTERNATING.size:
        values = _ALTERNATING[:bounds.size - 1]
    else:
        values = np.zeros(bounds.size - 1, dtype=np.uint8)
        values[1::2] = FOREGROUND
    return np.repeat(values, np.diff(bounds))


def fill_mask(runs: Runs, height: int, width: int, order: str = 'column',
              out: np.ndarray | None = None) -> np.ndarray:
    """Write foreground runs into a row-major H x W uint8 mask (255 = person).

    The pixels between the first and the last run are expanded with one
    ``np.repeat``; for column-major runs only the box they span (the columns, and
    the rows from the highest to the lowest run when no run crosses a column's end)
    is expanded and transposed into place, so the cost follows the person, not the
    image.

    Args:
        runs: foreground intervals in visiting order (sorted, disjoint).
        height: image height in pixels.
        width: image width in pixels.
        order: ``column`` (MATLAB ``img(:)``) or ``row``.
        out: optional (H, W) uint8 array to fill (e.g. a view into a message
            buffer); it is cleared first.
    """
    if order not in ORDERS:
        raise ValueError(f'unknown RLE pixel order {order!r}')
    if out is None:
        out = np.zeros((height, width), dtype=np.uint8)
    else:
        out.fill(0)
    if runs.starts.size == 0:
        return out
    first, last = int(runs.starts[0]), int(runs.ends[-1])
    if order == 'row':
        out.reshape(-1)[first:last] = _alternating(runs.starts - first, runs.ends - first,
                                                   last - first)
        return out
    first_col, last_col = first // height, (last - 1) // height + 1
    columns = last_col - first_col
    starts, ends = runs.starts, runs.ends
    start_cols, start_rows = np.divmod(starts, height)
    last_cols, last_rows = np.divmod(ends - 1, height)
    if (start_cols == last_cols).all():
        # Every run lies within one column: expand and transpose only the rows between
        # the highest and the lowest run (a person's box, not whole columns).
        top, bottom = int(start_rows.min()), int(last_rows.max()) + 1
        rows = bottom - top
        local = (start_cols - first_col) * rows + (start_rows - top)
        box = _alternating(local, local + (ends - starts), columns * rows)
        out[top:bottom, first_col:last_col] = box.reshape(columns, rows).T
        return out
    base = first_col * height
    box = _alternating(starts - base, ends - base, columns * height)
    out[:, first_col:last_col] = box.reshape(columns, height).T
    return out


def decode(stream: np.ndarray, layout: str, height: int, width: int,
           order: str = 'column', out: np.ndarray | None = None) -> np.ndarray:
    """Decode one frame's RLE stream into a row-major H x W uint8 mask.

    Layouts A and B of a stream that fits the image are decoded by the C extension
    where it is built (clear the mask, write the person's pixels; much faster than
    numpy's np.repeat and transpose for column-major runs, figures in bench/README.md),
    else by numpy (:func:`fill_mask`); the pixels are the same.
    """
    if out is None:
        out = np.empty((height, width), dtype=np.uint8)
    if _rlefill is not None and layout in ('A', 'B') and order in ORDERS and \
            out.flags.c_contiguous and out.shape == (height, width) and out.dtype == np.uint8:
        runs = np.asarray(stream)
        if runs.dtype != np.int32 and runs.ndim == 1 and runs.dtype.kind in 'iu' and \
                runs.size and 0 <= runs.min() and runs.max() <= height * width:
            runs = runs.astype(np.int32)  # every value fits: no wrap-around
        if runs.dtype == np.int32 and runs.ndim == 1:
            runs = np.ascontiguousarray(runs)
            try:
                _rlefill.fill(out, runs, height, width, layout == 'B', order == 'column')
                return out
            except ValueError:
                pass  # runs that do not fit the image: numpy's decoder handles them as ever
    return fill_mask(foreground_runs(stream, layout), height, width, order, out)


def encode(mask: np.ndarray, layout: str, order: str = 'column',
           c_values: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Encode a mask (nonzero = person) in a layout; the inverse of :func:`decode`.

    Args:
        mask: (H, W) array, row-major.
        layout: ``A``, ``B`` or ``C``.
        order: ``column`` or ``row`` pixel visiting order.
        c_values: the (background, person) values written by layout C.

    Returns:
        (R,) int64 stream.
    """
    pixels = (np.asarray(mask) != 0)
    flat = pixels.T.reshape(-1) if order == 'column' else pixels.reshape(-1)
    flat = flat.astype(np.int8)
    change = np.nonzero(np.diff(flat))[0] + 1
    bounds = np.concatenate([[0], change, [flat.size]])
    lengths = np.diff(bounds).astype(np.int64)
    first = int(flat[0]) if flat.size else 0
    if layout == 'A':
        return np.concatenate([[0], lengths]) if first else lengths
    if layout == 'B':
        return np.concatenate([[first], lengths])
    if layout == 'C':
        values = (np.arange(lengths.size) + first) % 2
        mapped = np.where(values == 1, c_values[1], c_values[0])
        return np.stack([mapped, lengths], axis=1).reshape(-1).astype(np.int64)
    raise ValueError(f'unknown RLE layout {layout!r}')
