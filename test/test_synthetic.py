"""The demo generator's rasteriser: a pixel is set exactly when its centre is in the polygon."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from mpi08_ros.demo.synthetic import _fill_convex


def per_pixel(shape, points) -> np.ndarray:
    """The definition, pixel by pixel: the centre (x, y) is left of (or on) every edge
    a -> b of the counter-clockwise hull."""
    hull = points[ConvexHull(points).vertices]
    ys, xs = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    inside = np.ones(shape, dtype=bool)
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        inside &= (b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0]) >= 0
    return np.where(inside, 255, 0).astype(np.uint8)


@pytest.mark.parametrize('grid', [None, 1.0, 0.5])
def test_fill_matches_the_per_pixel_definition(grid):
    # Vertices on integer or half-integer positions put pixel centres exactly on edges
    # and make horizontal and vertical edges: the boundary cases of the row search.
    rng = np.random.default_rng(7)
    for _ in range(300):
        points = rng.normal(size=(int(rng.integers(3, 30)), 2)) * rng.choice([2, 15, 60]) + \
            rng.uniform(-10, 70, size=2)
        if grid is not None:
            points = np.round(points / grid) * grid
        if np.linalg.matrix_rank(points - points[0]) < 2:
            continue  # collinear: no hull
        mask = np.zeros((64, 72), dtype=np.uint8)
        _fill_convex(mask, points)
        assert np.array_equal(mask, per_pixel(mask.shape, points))
