"""Run-length layouts: exact round trips, detection rules and failure messages."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mpi08_ros.dataset import rle

masks = st.tuples(st.integers(1, 12), st.integers(1, 12)).flatmap(
    lambda shape: arrays(np.uint8, shape, elements=st.sampled_from([0, 255])))


@settings(max_examples=300, deadline=None)
@given(mask=masks, layout=st.sampled_from(rle.LAYOUTS), order=st.sampled_from(rle.ORDERS))
def test_encode_decode_round_trip(mask, layout, order):
    stream = rle.encode(mask, layout, order)
    height, width = mask.shape
    assert layout in rle.fitting_layouts(stream, height * width)
    decoded = rle.decode(stream, layout, height, width, order)
    assert decoded.dtype == np.uint8 and decoded.shape == mask.shape
    np.testing.assert_array_equal(decoded, mask)


@settings(max_examples=100, deadline=None)
@given(mask=masks)
def test_layout_c_with_0_255_values(mask):
    stream = rle.encode(mask, 'C', 'column', c_values=(0, 255))
    np.testing.assert_array_equal(rle.decode(stream, 'C', *mask.shape), mask)


def test_column_major_is_matlab_order():
    # MATLAB img(:) walks down the first column first.
    mask = np.array([[0, 255, 0], [255, 0, 0]], dtype=np.uint8)
    assert rle.encode(mask, 'A', 'column').tolist() == [1, 2, 3]
    assert rle.encode(mask, 'A', 'row').tolist() == [1, 1, 1, 1, 2]
    mask = np.array([[255, 255, 255], [0, 0, 0]], dtype=np.uint8)
    assert rle.encode(mask, 'A', 'column').tolist() == [0, 1, 1, 1, 1, 1, 1]
    assert rle.encode(mask, 'A', 'row').tolist() == [0, 3, 3]


def test_runs_crossing_columns_decode_straight_into_row_major():
    height, width = 5, 4
    mask = np.zeros((height, width), np.uint8)
    mask.T.reshape(-1)[3:14] = 255  # column-major run over three columns
    mask_copy = mask.copy()
    stream = rle.encode(mask_copy, 'A', 'column')
    out = np.full((height, width), 7, np.uint8)
    rle.decode(stream, 'A', height, width, 'column', out=out)
    np.testing.assert_array_equal(out, mask)


def test_a_and_b_both_fit_a_stream_starting_with_zero():
    # [0, 3, 1]: A = 0 background, 3 person, 1 background; B = value 0 then runs 3, 1.
    assert set(rle.fitting_layouts(np.array([0, 3, 1]), 4)) == {'A', 'B'}
    assert rle.choose_layout({'A', 'B'}) == 'B'
    assert rle.choose_layout({'A', 'C'}) == 'C'


def test_describe_sums_explains_each_layout():
    text = rle.describe_sums(np.array([1, 5, 3]), 12, 3, 4)
    assert 'runs sum to 9 (layout A)' in text and '8 after the first value (B)' in text
    assert 'H*W is 3x4 = 12' in text
    assert 'negative run length -2 at position 2' in rle.describe_sums(np.array([3, -2]), 1, 1, 1)


def test_unknown_layout_and_order_are_value_errors():
    with pytest.raises(ValueError):
        rle.foreground_runs(np.array([1]), 'D')
    with pytest.raises(ValueError):
        rle.fill_mask(rle.Runs(np.array([0]), np.array([1])), 1, 1, 'diagonal')
