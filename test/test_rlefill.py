"""The C silhouette decoder (mpi08_ros.dataset._rlefill) writes exactly numpy's pixels."""

from __future__ import annotations

import numpy as np
import pytest

from mpi08_ros.dataset import rle


def test_the_c_decoder_is_built():
    # setup.py builds it (optional only so that an install without a compiler works).
    assert rle._rlefill is not None


@pytest.mark.parametrize('order', rle.ORDERS)
@pytest.mark.parametrize('layout', ['A', 'B'])
def test_c_and_numpy_decode_the_same_pixels(layout, order, monkeypatch):
    rng = np.random.default_rng(7)
    cases = []
    for _ in range(400):
        height, width = int(rng.integers(1, 12)), int(rng.integers(1, 12))
        mask = (rng.random((height, width)) > rng.random()).astype(np.uint8) * 255
        if rng.random() < 0.3:  # a person touching the bottom edge: runs cross columns
            mask[:] = 0
            mask[rng.integers(0, height):, rng.integers(0, width):] = 255
        stream = rle.encode(mask, layout, order)
        if layout == 'A' and stream.size > 2 and rng.random() < 0.3:
            stream = np.insert(stream, 2, [0, 0])  # empty runs
        cases.append((stream.astype(np.int32) if rng.random() < 0.5 else stream, mask))
    fast = [rle.decode(s, layout, *m.shape, order, np.full(m.shape, 7, np.uint8))
            for s, m in cases]
    monkeypatch.setattr(rle, '_rlefill', None)
    slow = [rle.decode(s, layout, *m.shape, order) for s, m in cases]
    for (_, mask), a, b in zip(cases, fast, slow):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, mask)


@pytest.mark.parametrize('stream', [[5, 3], [-1, 70], [70, 1, 2], [2, 64], []])
def test_runs_that_do_not_fit_are_left_to_numpy(stream, monkeypatch):
    def outcome():
        try:
            return rle.decode(np.array(stream, dtype=np.int64), 'B', 9, 7)
        except Exception as exc:  # noqa: BLE001 - comparing what each path raises
            return type(exc)
    fast = outcome()
    monkeypatch.setattr(rle, '_rlefill', None)
    slow = outcome()
    if isinstance(slow, type):
        assert fast is slow
    else:
        np.testing.assert_array_equal(fast, slow)


def test_the_c_decoder_refuses_bad_buffers():
    out = np.zeros((3, 4), np.uint8)
    with pytest.raises(ValueError):
        rle._rlefill.fill(out, np.array([1, 11], np.int32), 4, 4, False, True)  # wrong size
    with pytest.raises(ValueError):
        rle._rlefill.fill(out, np.array([13], np.int32), 3, 4, False, True)  # runs overflow
    with pytest.raises(TypeError):
        rle._rlefill.fill(bytes(12), np.array([12], np.int32), 3, 4, False, True)  # read-only
