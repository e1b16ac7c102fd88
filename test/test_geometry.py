"""Geometry: projection, the voxel visual hull, silhouette consistency and the RLE
pixel-order decision, on synthetic takes whose ground truth is known."""

from __future__ import annotations

import ast
import dataclasses
import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from mpi08_ros import open_take
from mpi08_ros.dataset import read_camera, take_cameras, take_consistency, take_rle_order
from mpi08_ros.demo import synthetic, writers
from mpi08_ros.geometry import (
    IOU_WARN,
    GridTooLarge,
    camera,
    carve,
    check_consistency,
    common_view_centre,
    default_grid,
    hull_bounds,
    in_image,
    pixel_indices,
    plan_grid,
    project,
    reproject,
    sample_frames,
    silhouette_iou,
    silhouette_overlap,
)

GEOMETRY = Path(__file__).resolve().parents[1] / 'mpi08_ros' / 'geometry'
#: The synthetic cameras all aim at this point (mm), see synthetic.camera_matrices.
TARGET = np.array([0.0, 950.0, 0.0])


@pytest.fixture(scope='module')
def takes(tmp_path_factory):
    """Small take variants, written once for this module (6 frames each)."""
    root = tmp_path_factory.mktemp('geometry')
    cache: dict[str, Path] = {}

    def get(name: str, **changes) -> Path:
        if name not in cache:
            cache[name] = synthetic.write_demo_take(root / name,
                                                    synthetic.small_options(frames=6, **changes))
        return cache[name]
    return get


def _cams(take):
    cams = take_cameras(take)
    return [cams[v] for v in take.views]


def _warnings(report) -> str:
    return '\n'.join(report.warnings)


# --- projection ---------------------------------------------------------------------------

def test_projection_equals_P_applied_to_points(small_dir):
    take = open_take(small_dir)
    rng = np.random.default_rng(1)
    points = rng.uniform([-1500, -200, -1500], [1500, 2200, 1500], (500, 3))
    for view in take.views:
        cam = take.cameras[view]
        seen = project(points, cam.K, cam.M, take.image_size(view))
        hom = np.hstack([points, np.ones((len(points), 1))]) @ cam.P.T  # P as stored in the file
        np.testing.assert_allclose(seen.uv, hom[:, :2] / hom[:, 2:], rtol=0, atol=1e-6)
        np.testing.assert_allclose(seen.depth, (points @ cam.M[:3, :3].T + cam.M[:3, 3])[:, 2])
        width, height = take.image_size(view)
        u, v = seen.uv.T
        expected = (seen.depth > 0) & (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (
            v < height - 0.5)
        np.testing.assert_array_equal(seen.inside, expected)
        assert 0 < seen.inside.sum() < len(points)  # the test points straddle the image


def test_pixel_convention_centre_of_top_left_pixel_is_zero():
    uv = np.array([[0.0, 0.0], [-0.5, -0.5], [-0.51, 0.0], [0.49, 0.0], [0.5, 0.0],
                   [9.49, 5.49], [9.5, 0.0], [0.0, 5.5]])
    np.testing.assert_array_equal(pixel_indices(uv)[:, 0], [0, 0, -1, 0, 1, 9, 10, 0])
    # A 10 x 6 image holds u in [-0.5, 9.5) and v in [-0.5, 5.5).
    np.testing.assert_array_equal(in_image(uv, (10, 6)),
                                  [True, True, False, True, True, True, False, False])
    # The principal point is where the optical axis lands.
    K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])
    seen = project(np.array([[0.0, 0.0, 1000.0], [0.0, 0.0, -1000.0]]), K, np.eye(4), (640, 480))
    np.testing.assert_allclose(seen.uv[0], [319.5, 239.5])
    np.testing.assert_array_equal(seen.pixels[0], [320, 240])  # 319.5 rounds half up
    assert seen.inside.tolist() == [True, False]  # behind the camera is never inside


def test_posed_mesh_projects_onto_its_silhouette(small_dir):
    """The pixel convention agrees with the renderer: vertices deep inside the posed
    body land on person pixels."""
    take = open_take(small_dir)
    body = synthetic.build_humanoid()
    inner = _shrunk(body, 0.5)
    frame = 7
    points = synthetic.posed_vertices(inner, synthetic.pose(frame / take.fps))
    for view in take.views:
        cam = take.cameras[view]
        seen = project(points, cam.K, cam.M, take.image_size(view))
        assert seen.inside.all()
        col, row = seen.pixels.T
        assert np.all(take.mask(view, frame)[row, col] == 255)


def test_common_view_centre_is_where_the_cameras_aim(small_dir):
    take = open_take(small_dir)
    centre, rms = common_view_centre(_cams(take))
    np.testing.assert_allclose(centre, TARGET, atol=1e-6)
    assert rms < 1e-6


# --- the hull ---------------------------------------------------------------------------

def _dense_reference(masks, cams, grid):
    """Centre-sampled carving of every fine voxel, straight from the definition."""
    axis = np.arange(grid.side)
    idx = np.stack(np.meshgrid(axis, axis, axis, indexing='ij'), -1).reshape(-1, 3)
    centres = grid.origin + (idx + 0.5) * grid.voxel_size
    keep = np.ones(len(idx), bool)
    for mask, cam in zip(masks, cams):
        seen = project(centres, cam.K, cam.M, cam.size)
        col, row = pixel_indices(seen.uv[seen.inside]).T
        hit = np.zeros(len(idx), bool)
        hit[np.flatnonzero(seen.inside)] = mask[row, col] != 0
        keep &= hit
    return idx[keep]


@pytest.mark.parametrize('size, voxel_mm, pool', [((160, 120), 30.0, 4), ((160, 120), 40.0, 1),
                                                   ((157, 118), 40.0, 4)])
def test_coarse_to_fine_equals_dense_carving(takes, size, voxel_mm, pool):
    """Exactly the dense centre-sampled hull (pool 1: no pooling slack hides a coarse
    test that is not conservative; 157 x 118: blocks cut by the image border)."""
    take = open_take(takes(f'column{size}', rle_order='column', width=size[0], height=size[1]))
    cams = _cams(take)
    grid = plan_grid(hull_bounds(cams, take.mesh.vertices, box_scale=0.6), voxel_mm)
    assert grid.levels >= 2  # the coarse levels are exercised
    for frame in (0, 5)[:1 if voxel_mm < 35 else 2]:
        masks = [take.mask(v, frame) for v in take.views]
        hull = carve(masks, cams, grid, pool=pool)
        expected = _dense_reference(masks, cams, grid)
        assert hull.count > 1000
        assert {tuple(i) for i in hull.indices} == {tuple(i) for i in expected}


def _shrunk(body, factor):
    """The body with every part's vertices pulled towards the part's centroid."""
    centres = np.stack([body.vertices[body.part_of_vertex == p].mean(axis=0)
                        for p in range(len(synthetic.PARTS))])[body.part_of_vertex]
    return dataclasses.replace(body, vertices=centres + factor * (body.vertices - centres))


def _voxel_of(points, grid):
    """Index tuple (for a dense (side,) * 3 array) of the fine voxel holding each point."""
    return tuple(np.floor((points - grid.origin) / grid.voxel_size).astype(int).T)


def test_hull_lies_within_and_covers_the_posed_mesh(takes):
    """8 views, 2 cm voxels. Measured: voxel centres at most 0.8 voxels outside the
    posed mesh's bounding box; every point at half a part's radius inside the hull
    and 97-98 % at 0.7 of it; every vertex within one voxel of the hull."""
    take = open_take(takes('eight', views=tuple(range(8))))
    cams = _cams(take)
    grid = default_grid(cams, take.mesh.vertices, take.length_unit.scale)
    assert grid.voxel_size == pytest.approx(20.0)
    body = synthetic.build_humanoid()
    for frame in (0, 5):
        hull = carve([take.mask(v, frame) for v in take.views], cams, grid)
        transforms = synthetic.pose(frame / take.fps)
        vertices = synthetic.posed_vertices(body, transforms)
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        half = grid.voxel_size / 2
        assert np.all(hull.centres - half >= low - 2 * grid.voxel_size)
        assert np.all(hull.centres + half <= high + 2 * grid.voxel_size)
        kept = np.zeros((grid.side,) * 3, dtype=bool)
        kept[tuple(hull.indices.T)] = True
        inner = synthetic.posed_vertices(_shrunk(body, 0.5), transforms)
        assert kept[_voxel_of(inner, grid)].all()
        inner = synthetic.posed_vertices(_shrunk(body, 0.7), transforms)
        assert kept[_voxel_of(inner, grid)].mean() >= 0.95
        near = kept
        for axis in range(3):  # dilate by one voxel (26-neighbourhood, separably)
            near = near | np.roll(near, 1, axis) | np.roll(near, -1, axis)
        idx = _voxel_of(vertices, grid)
        assert near[idx].mean() >= 0.99


def test_hull_reprojects_onto_the_silhouettes(small_dir):
    take = open_take(small_dir)
    cams = _cams(take)
    grid = default_grid(cams, take.mesh.vertices, take.length_unit.scale)
    masks = [take.mask(v, 3) for v in take.views]
    hull = carve(masks, cams, grid)
    drawn = reproject(hull, cams[0], step=1)
    assert drawn.shape == masks[0].shape
    overlap = silhouette_overlap(hull, masks, cams, step=1)
    np.testing.assert_allclose(overlap.iou, silhouette_iou(hull, masks, cams, step=1))
    assert np.all(overlap.coverage > 0.97)  # the hull explains the silhouettes
    inter = np.count_nonzero(drawn & (masks[0] != 0))
    assert inter / np.count_nonzero(drawn | (masks[0] != 0)) == pytest.approx(overlap.iou[0])


def test_sampled_iou_is_close_to_full_resolution(tmp_path):
    """At 1004 x 1004 (where the sampling matters) step 4 is within 0.02 of step 1."""
    take = open_take(synthetic.write_demo_take(tmp_path, synthetic.DemoOptions(frames=1)))
    cams = _cams(take)
    grid = default_grid(cams, take.mesh.vertices, take.length_unit.scale)
    masks = [take.mask(v, 0) for v in take.views]
    hull = carve(masks, cams, grid)
    full = silhouette_iou(hull, masks, cams, step=1)
    assert np.all(full > 0.85)
    np.testing.assert_allclose(silhouette_iou(hull, masks, cams, step=4), full, atol=0.02)


def test_grid_cap_refuses_before_allocating():
    bounds = dataclasses.replace(hull_bounds([_ring_camera()], np.array([[0, 0, 0], [1761, 0, 0]])),
                                 centre=TARGET)
    tracemalloc.start()
    try:
        with pytest.raises(GridTooLarge) as caught:
            plan_grid(bounds, 0.02)  # a 2 cm voxel in metres on a mm-sized box
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert caught.value.what == 'grid' and caught.value.voxels > 1e15
    assert peak < 1 << 20
    assert plan_grid(bounds, 20.0).count <= caught.value.limit


def _ring_camera():
    K, M = synthetic.camera_matrices(0, 4, 160, 120)
    return camera(K, M, (160, 120))


def test_all_foreground_masks_are_flagged_with_bounded_memory(small_dir):
    """Masks that are all person agree on everything the cameras see: the hull
    fills their common view, within the caps, and the report names the RLE layout."""
    take = open_take(small_dir)
    full = np.full((120, 160), 255, np.uint8)
    tracemalloc.start()
    try:
        report = check_consistency(take_cameras(take), lambda view, frame: full, [0],
                                   take.mesh.vertices, take.length_unit.scale,
                                   voxel_size_m=0.04)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert report.verdict == 'inconsistent'
    assert 'RLE layout' in _warnings(report)
    assert report.hull_voxels[0] > 100_000  # the whole common view
    assert peak < 100 << 20


def test_report_when_a_carve_is_refused(small_dir):
    take = open_take(small_dir)
    full = np.full((120, 160), 255, np.uint8)
    report = check_consistency(take_cameras(take), lambda view, frame: full, [0, 1],
                               take.mesh.vertices, take.length_unit.scale,
                               max_candidates=10_000)
    assert report.verdict == 'failed'
    assert report.frames == [] and report.hull_voxels == []
    assert 'check failed at frame 0' in _warnings(report)
    assert 'RLE layout' in _warnings(report)
    assert [v.foreground for v in report.views] == [1.0] * 4
    json.dumps(report.to_dict())


def test_candidate_cap(small_dir):
    take = open_take(small_dir)
    cams = _cams(take)
    grid = default_grid(cams, take.mesh.vertices, take.length_unit.scale)
    masks = [take.mask(v, 0) for v in take.views]
    needed = carve(masks, cams, grid).candidates
    with pytest.raises(GridTooLarge) as caught:
        carve(masks, cams, grid, max_candidates=max(needed) - 1)
    assert caught.value.what == 'candidates'
    assert carve(masks, cams, grid, max_candidates=max(needed)).count > 0


# --- the consistency report -------------------------------------------------------------

def test_report_on_a_correct_take(small_dir):
    take = open_take(small_dir)
    report = take_consistency(take)
    assert report.verdict == 'consistent' and report.ok, report.warnings
    assert report.warnings == []
    assert report.frames == sample_frames(take.num_frames, 5) == [0, 6, 12, 17, 23]
    assert report.voxel_size_m == 0.02 and report.voxel_size == pytest.approx(20.0)
    assert [v.view for v in report.views] == list(take.views)
    for view in report.views:
        assert view.iou_mean >= 0.85  # measured 0.92-0.95
        assert len(view.iou_per_frame) == 5 and min(view.iou_per_frame) >= 0.85
        assert view.coverage_mean >= 0.95
        assert view.mesh_in_front == 1.0 and view.mesh_in_image == 1.0
    assert report.other_order_iou_mean < 0.5  # the other order was checked, and is wrong
    assert len(report.hull_voxels) == 5 and min(report.hull_voxels) > 5000
    json.dumps(report.to_dict())


@pytest.mark.parametrize('size', [(160, 120), (120, 120)], ids=['non-square', 'square'])
def test_row_major_take_read_column_major(takes, small_dir, size):
    good = take_consistency(open_take(takes(f'column{size}', rle_order='column', width=size[0],
                                            height=size[1])))
    take = open_take(takes(f'row{size}', rle_order='row', width=size[0], height=size[1]),
                     rle_order='column')  # forced: auto would pick row
    assert take.silhouettes[0].order == 'column'
    report = take_consistency(take)
    assert report.verdict == 'inconsistent'
    assert report.iou_mean < good.iou_mean - 0.1
    assert 'pixel order' in _warnings(report)
    assert report.other_order_iou_mean == pytest.approx(good.iou_mean, abs=0.01)
    if size[0] != size[1]:  # scrambled, not just transposed: every view breaks
        assert all(v.iou_mean < IOU_WARN for v in report.views)


def _rewrite_projections(root: Path, change) -> None:
    """Rewrite every proj??.dat as ``change(K, M) -> (K, M)``, with P = [K|0]M."""
    for path in sorted(root.rglob('proj*.dat')):
        cam = read_camera(path)
        K, M = change(cam.K.copy(), cam.M.copy())
        writers.write_projection(path, np.hstack([K, np.zeros((3, 1))]) @ M, K, M)


def _translation_in_metres(K, M):
    M[:3, 3] *= 0.001
    return K, M


def test_translation_in_metres_with_the_mesh_in_mm(small_dir, copy_take):
    root = copy_take(small_dir)
    _rewrite_projections(root, _translation_in_metres)
    take = open_take(root)
    assert take.length_unit.unit == 'mm'
    report = take_consistency(take)
    assert report.verdict == 'inconsistent'
    assert report.iou_mean is None or report.iou_mean < IOU_WARN
    assert 'length unit' in _warnings(report)
    assert all(v.mesh_in_image < 0.5 for v in report.views)


def test_forced_metres_on_a_mm_take_allocates_nothing_big(small_dir):
    take = open_take(small_dir, length_unit='m')
    tracemalloc.start()
    try:
        report = take_consistency(take)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 32 << 20  # the grid was refused, never allocated
    assert report.verdict == 'failed' and not report.ok
    text = _warnings(report)
    assert 'check failed' in text and 'voxel' in text and 'length unit' in text
    assert report.hull_voxels == [] and report.frames == []
    json.dumps(report.to_dict())


def test_swapped_calibration(small_dir, copy_take):
    """Swapping two neighbouring cameras of the ring: a person seen from another side
    is still a person, so IoU stays above 0.5 (measured 0.68-0.82 vs 0.95-0.96),
    but the hull no longer explains the silhouettes (coverage 0.70-0.83 vs > 0.99)."""
    good = take_consistency(open_take(small_dir))
    root = copy_take(small_dir)
    first, second = sorted(root.rglob('proj0[01].dat'))
    text = first.read_bytes()
    first.write_bytes(second.read_bytes())
    second.write_bytes(text)
    report = take_consistency(open_take(root))
    assert report.verdict == 'inconsistent'
    assert report.iou_mean < good.iou_mean - 0.1
    assert all(v.coverage_mean < 0.9 for v in report.views)
    text = _warnings(report)
    assert 'calibration' in text
    assert 'pixel order (rle_order)' not in text  # not blamed on the other order


# --- the pixel-order decision -----------------------------------------------------------

@pytest.mark.parametrize('size', [(160, 120), (120, 120)], ids=['non-square', 'square'])
@pytest.mark.parametrize('order', ['column', 'row'])
def test_order_decision_picks_the_written_order(takes, order, size):
    take = open_take(takes(f'{order}{size}', rle_order=order, width=size[0], height=size[1]))
    decision = take_rle_order(take)
    assert decision.order == order, decision.reason
    other = 'row' if order == 'column' else 'column'
    assert decision.iou[order] >= 0.85
    assert decision.iou[order] >= decision.iou[other] + decision.margin
    assert decision.frames == [0, 2, 5]
    json.dumps(decision.to_dict())


def test_order_decision_undecided_when_nothing_agrees(small_dir, copy_take):
    root = copy_take(small_dir)
    _rewrite_projections(root, _translation_in_metres)
    decision = take_rle_order(open_take(root))
    assert decision.order is None
    assert 'undecided' in decision.reason


def test_order_decision_needs_three_views(takes):
    take = open_take(takes('two', views=(0, 1)))
    decision = take_rle_order(take)
    assert decision.order is None
    assert 'views' in decision.reason


# --- the layering -----------------------------------------------------------------------

def test_geometry_does_not_import_the_dataset_layer_at_import_time():
    for path in sorted(GEOMETRY.glob('*.py')):
        tree = ast.parse(path.read_text())
        for node in tree.body:  # module level only
            if isinstance(node, ast.ImportFrom):
                name = '.' * node.level + (node.module or '')
                assert 'dataset' not in name and 'ros' not in name.replace('mpi08_ros', ''), (
                    path.name, name)
            elif isinstance(node, ast.Import):
                assert not any('dataset' in a.name or 'rclpy' in a.name for a in node.names)
