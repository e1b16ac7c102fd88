"""Scoring core (mpi08_ros.scoring): orientation error against the IMUs, silhouette
masks and scores, and the report, on synthetic data whose answer is known."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mpi08_ros.errors import OptionError
from mpi08_ros.geometry.projection import PinholeCamera
from mpi08_ros.scoring import (
    IDENTITY,
    SensorScore,
    ViewScore,
    angle_deg,
    average_rotation,
    estimate_offset,
    evaluation_report,
    failure_runs,
    mask_scores,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    rasterize_triangles,
    score_sensor,
    score_view,
    splat_points,
    voxel_radius,
)
from mpi08_ros.scoring import silhouette as silhouette_module

SENSOR_KEYS = ['name', 'frame_id', 'frames', 'missing', 'mean_deg', 'median_deg', 'rms_deg',
               'p95_deg', 'max_deg', 'failures', 'offset']


# -- helpers ---------------------------------------------------------------------------------

def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 4) x, y, z, w uniformly distributed rotations (normalised 4D Gaussians)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def axis_angle(axis, degrees) -> np.ndarray:
    """(..., 4) x, y, z, w rotation by ``degrees`` about the unit ``axis`` (..., 3)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = np.radians(np.broadcast_to(degrees, axis.shape[:-1]))[..., None] / 2
    return np.concatenate([np.sin(half) * axis, np.cos(half)], axis=-1)


def rotation_noise(rng: np.random.Generator, n: int, rms_deg: float) -> np.ndarray:
    """(n, 4) random rotations with an RMS angle of ``rms_deg``: "``rms_deg`` of noise".

    Each rotation vector component is N(0, sigma^2) with sigma = rms_deg / sqrt(3), so
    the axis is uniform and the angle follows sigma * chi(3 dof) (Maxwell):
    E[angle^2] = 3 sigma^2 = rms_deg^2 and E[angle] = 2 sigma sqrt(2 / pi).
    """
    sigma = math.radians(rms_deg) / math.sqrt(3.0)
    return Rotation.from_rotvec(rng.normal(scale=sigma, size=(n, 3))).as_quat()


def noise_mean_deg(rms_deg: float) -> float:
    """E[angle] of :func:`rotation_noise`, degrees."""
    return 2.0 * (rms_deg / math.sqrt(3.0)) * math.sqrt(2.0 / math.pi)


def same_rotation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest component difference of two (4,) quaternions, up to sign."""
    return float(min(np.max(np.abs(a - b)), np.max(np.abs(a + b))))


def make_camera(width: int, height: int, f: float = 200.0, rotated: bool = True) -> PinholeCamera:
    """A camera with principal point at the image centre and (optionally) a
    non-trivial world-to-camera rotation and translation, so the tests go through
    the whole transform."""
    K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    M = np.eye(4)
    if rotated:
        M[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.1]).as_matrix()
        M[:3, 3] = [0.5, -0.25, 1.0]
    return PinholeCamera(K, M, width, height)


def backproject(cam: PinholeCamera, uv, depth) -> np.ndarray:
    """(N, 3) world points that project to the pixel coordinates (N, 2) at ``depth`` (N,)."""
    uv = np.atleast_2d(np.asarray(uv, dtype=np.float64))
    depth = np.broadcast_to(np.asarray(depth, dtype=np.float64), (len(uv),))
    rays = np.linalg.solve(cam.K, np.column_stack([uv, np.ones(len(uv))]).T).T
    in_camera = rays * depth[:, None]
    R, t = cam.M[:3, :3], cam.M[:3, 3]
    return (in_camera - t) @ R  # R^T (x - t), row-wise


def pixel_centres(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) u (= column) and v (= row) of every pixel centre."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    return u, v


def brute_disc(width: int, height: int, uv, radius_px: float) -> np.ndarray:
    """Pixel centres within ``radius_px`` of ``uv``, plus the pixel containing it."""
    u, v = pixel_centres(width, height)
    mask = np.hypot(u - uv[0], v - uv[1]) <= radius_px
    col, row = int(np.floor(uv[0] + 0.5)), int(np.floor(uv[1] + 0.5))
    if 0 <= col < width and 0 <= row < height:
        mask[row, col] = True
    return mask


def barycentric(width: int, height: int, corners) -> np.ndarray:
    """(H, W, 3) barycentric coordinates of every pixel centre in the triangle
    ``corners`` (3, 2) u, v, by solving the 3 x 3 system per pixel."""
    corners = np.asarray(corners, dtype=np.float64)
    T = np.vstack([corners.T, np.ones(3)])  # columns: (u_i, v_i, 1)
    u, v = pixel_centres(width, height)
    rhs = np.stack([u, v, np.ones_like(u)], axis=-1)  # (H, W, 3)
    return np.linalg.solve(T, rhs.reshape(-1, 3).T).T.reshape(height, width, 3)


# -- angle_deg and the quaternion helpers ----------------------------------------------------

def test_angle_of_a_rotation_with_itself_is_exactly_zero():
    rng = np.random.default_rng(1)
    q = random_quats(rng, 500)
    assert np.all(angle_deg(q, q) == 0.0)
    assert angle_deg(IDENTITY, IDENTITY) == 0.0
    # Unnormalised input is normalised first.
    assert np.all(angle_deg(3.0 * q, q) < 1e-12)


def test_angle_of_known_rotations():
    quarter = axis_angle([0.0, 0.0, 1.0], 90.0)
    assert angle_deg(IDENTITY, quarter) == pytest.approx(90.0, abs=1e-12)
    rng = np.random.default_rng(2)
    base = random_quats(rng, 200)
    axes = rng.normal(size=(200, 3))
    turned = quat_multiply(base, axis_angle(axes, 90.0))
    np.testing.assert_allclose(angle_deg(base, turned), 90.0, atol=1e-10)
    # Against scipy's rotation magnitude for arbitrary pairs.
    other = random_quats(rng, 200)
    expected = np.degrees((Rotation.from_quat(base).inv() * Rotation.from_quat(other))
                          .magnitude())
    np.testing.assert_allclose(angle_deg(base, other), expected, atol=1e-9)


def test_angle_is_sign_invariant():
    rng = np.random.default_rng(3)
    a, b = random_quats(rng, 300), random_quats(rng, 300)
    reference = angle_deg(a, b)
    np.testing.assert_array_equal(angle_deg(a, -b), reference)
    np.testing.assert_array_equal(angle_deg(-a, b), reference)
    np.testing.assert_array_equal(angle_deg(-a, -b), reference)
    assert np.all((reference >= 0) & (reference <= 180))


def test_tiny_angles_are_resolved():
    tiny = np.array([1e-6, 3e-7, 1e-8])  # degrees
    rng = np.random.default_rng(4)
    axes = rng.normal(size=(3, 3))
    delta = axis_angle(axes, tiny)
    # From the identity the rotation is exactly the small one.
    np.testing.assert_allclose(angle_deg(IDENTITY, delta), tiny, rtol=1e-9)
    # From arbitrary orientations the stored quaternions' rounding (~1e-16) limits
    # the resolution to ~1e-14 deg.
    base = random_quats(rng, 3)
    np.testing.assert_allclose(angle_deg(base, quat_multiply(base, delta)), tiny, rtol=0,
                               atol=1e-12)
    # What the atan2 form buys: 2 acos(|<a, b>|) cannot see 1e-6 deg at all.
    naive = np.degrees(2 * np.arccos(np.minimum(1.0, np.abs(np.sum(
        quat_normalize(IDENTITY) * delta, axis=-1)))))
    assert naive[0] == 0.0


def test_half_turn():
    assert angle_deg(IDENTITY, [1.0, 0.0, 0.0, 0.0]) == pytest.approx(180.0, abs=1e-12)
    rng = np.random.default_rng(5)
    base = random_quats(rng, 100)
    flipped = quat_multiply(base, axis_angle(rng.normal(size=(100, 3)), 180.0))
    np.testing.assert_allclose(angle_deg(base, flipped), 180.0, atol=1e-6)


def test_angle_broadcasts_one_quaternion_against_many():
    rng = np.random.default_rng(6)
    q = random_quats(rng, 7)
    result = angle_deg(q, IDENTITY)
    assert result.shape == (7,)
    np.testing.assert_allclose(result, angle_deg(q, np.tile(IDENTITY, (7, 1))))


def test_quaternion_helpers_match_scipy():
    rng = np.random.default_rng(7)
    a, b = random_quats(rng, 100), random_quats(rng, 100)
    product = quat_multiply(a, b)
    expected = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    assert max(same_rotation(p, e) for p, e in zip(product, expected)) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(product, axis=1), 1.0, atol=1e-12)
    identity = quat_multiply(a, quat_conjugate(a))
    np.testing.assert_allclose(identity, np.tile(IDENTITY, (100, 1)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(quat_normalize(5 * a), axis=1), 1.0)
    with pytest.raises(ValueError, match='zero quaternion'):
        quat_normalize([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='finite'):
        quat_normalize([np.nan, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match='shape'):
        quat_normalize([0.0, 0.0, 1.0])


# -- average_rotation and estimate_offset ---------------------------------------------------

def test_average_rotation_is_sign_invariant():
    rng = np.random.default_rng(8)
    centre = random_quats(rng, 1)[0]
    quats = quat_multiply(centre, rotation_noise(rng, 300, 10.0))
    mean = average_rotation(quats)
    signs = rng.choice([-1.0, 1.0], size=(300, 1))
    np.testing.assert_allclose(average_rotation(quats * signs), mean, atol=1e-12)
    np.testing.assert_allclose(average_rotation(-quats), mean, atol=1e-12)
    assert mean[3] >= 0
    assert np.linalg.norm(mean) == pytest.approx(1.0, abs=1e-12)
    assert angle_deg(mean, centre) < 1.5  # 10 deg RMS noise over 300 samples
    # One rotation is its own mean, returned with w >= 0.
    single = np.array([0.1, -0.5, 0.3, -0.8])
    single /= np.linalg.norm(single)
    np.testing.assert_allclose(average_rotation(single[None]), -single, atol=1e-12)


def test_average_rotation_of_nothing_is_an_error():
    with pytest.raises(ValueError, match='no rotation'):
        average_rotation(np.zeros((0, 4)))


def test_estimate_offset_recovers_a_constant_rotation():
    rng = np.random.default_rng(9)
    imu = random_quats(rng, 50)
    offset = random_quats(rng, 1)[0]
    tracker = quat_multiply(imu, quat_conjugate(offset))
    tracker *= rng.choice([-1.0, 1.0], size=(50, 1))
    estimated = estimate_offset(tracker, imu)
    assert same_rotation(estimated, offset) < 1e-9
    assert estimated[3] >= 0


# -- score_sensor ----------------------------------------------------------------------------

@pytest.mark.parametrize('seed', [10, 11, 12])
def test_perfect_echo_under_a_constant_offset(seed):
    """A tracker that reproduces the IMU exactly except for the strap rotation."""
    rng = np.random.default_rng(seed)
    frames = np.arange(100, 300)
    imu = random_quats(rng, len(frames))
    offset = random_quats(rng, 1)[0]
    tracker = quat_multiply(imu, quat_conjugate(offset))  # q_tracker * o == q_imu
    # Either sign is the same orientation; a tracker may hand out both.
    tracker *= rng.choice([-1.0, 1.0], size=(len(frames), 1))
    imu *= rng.choice([-1.0, 1.0], size=(len(frames), 1))
    offset_angle = float(angle_deg(IDENTITY, offset))

    raw = score_sensor('s', 'imu_s', frames, tracker, imu, expected_frames=len(frames))
    np.testing.assert_allclose(raw.errors_deg, offset_angle, atol=1e-6)
    assert raw.offset == list(IDENTITY)
    assert raw.mean_deg == pytest.approx(offset_angle, abs=1e-6)

    aligned = score_sensor('s', 'imu_s', frames, tracker, imu, expected_frames=len(frames),
                           align='offset')
    assert np.all(aligned.errors_deg < 1e-6)
    assert aligned.max_deg < 1e-6
    assert same_rotation(np.array(aligned.offset), offset) < 1e-6
    assert angle_deg(aligned.offset, offset) < 1e-6
    assert aligned.failures == [] and aligned.missing == 0 and aligned.frames == 200
    np.testing.assert_array_equal(aligned.scored_frames, frames)


def test_five_degrees_of_noise():
    """'5 deg of noise' = random rotations of RMS angle 5 deg (see rotation_noise):
    the scored mean and RMS match the Maxwell distribution's."""
    rng = np.random.default_rng(13)
    n = 4000
    frames = np.arange(n)
    imu = random_quats(rng, n)
    offset = random_quats(rng, 1)[0]
    noise = rotation_noise(rng, n, 5.0)
    tracker = quat_multiply(quat_multiply(imu, noise), quat_conjugate(offset))
    expected_mean = noise_mean_deg(5.0)  # 4.607 deg
    assert expected_mean == pytest.approx(4.6066, abs=1e-4)

    aligned = score_sensor('s', 'imu_s', frames, tracker, imu, expected_frames=n,
                           align='offset')
    assert abs(aligned.mean_deg - expected_mean) < 0.5
    assert abs(aligned.rms_deg - 5.0) < 0.5
    assert aligned.median_deg < aligned.p95_deg < aligned.max_deg
    assert angle_deg(aligned.offset, offset) < 0.3  # the noise averages out

    # Without alignment the error is the offset's angle, give or take the noise.
    raw = score_sensor('s', 'imu_s', frames, quat_multiply(tracker, offset), imu,
                       expected_frames=n)
    assert abs(raw.mean_deg - expected_mean) < 0.5
    np.testing.assert_allclose(raw.errors_deg,
                               np.degrees(Rotation.from_quat(noise).magnitude()), atol=1e-9)


@pytest.mark.parametrize('align', ['none', 'offset'])
def test_a_flipped_sensor_fails_on_exactly_its_frames(align):
    rng = np.random.default_rng(14)
    frames = np.arange(60)
    scores = {}
    for name in ('a', 'b', 'c'):
        imu = random_quats(rng, 60)
        tracker = quat_multiply(imu, rotation_noise(rng, 60, 2.0))
        if name == 'b':
            flip = axis_angle(rng.normal(size=3), 90.0)
            tracker[20:30] = quat_multiply(tracker[20:30], flip)
        scores[name] = score_sensor(name, f'imu_{name}', frames, tracker, imu,
                                    expected_frames=60, align=align)
    assert scores['b'].failures == [[20, 29]]
    assert scores['a'].failures == [] and scores['c'].failures == []
    assert scores['b'].as_dict()['failures'] == [[20, 29]]
    assert scores['b'].max_deg > 60


def test_missing_frames_are_counted_not_scored():
    rng = np.random.default_rng(15)
    every = np.arange(60)
    present = np.concatenate([every[:30], every[40:]])  # frames 30..39 missing
    imu = random_quats(rng, 50)
    errors = np.full(50, 10.0)
    errors[(present >= 25) & (present <= 45)] = 50.0  # failing 25..45, except the gap
    axes = rng.normal(size=(50, 3))
    tracker = quat_multiply(imu, axis_angle(axes, errors))
    score = score_sensor('s', 'imu_s', present, tracker, imu, expected_frames=60)
    assert score.frames == 50 and score.missing == 10
    np.testing.assert_allclose(score.errors_deg, errors, atol=1e-9)
    # The mean is over the 50 scored frames; scoring the gaps as 0 would give 5/6 of it.
    assert score.mean_deg == pytest.approx(float(np.mean(errors)), abs=1e-9)
    assert score.failures == [[25, 29], [40, 45]]


def test_statistics_of_known_errors():
    rng = np.random.default_rng(21)
    errors = np.arange(1.0, 101.0)  # 1..100 deg
    imu = random_quats(rng, 100)
    tracker = quat_multiply(imu, axis_angle(rng.normal(size=(100, 3)), errors))
    score = score_sensor('s', 'imu_s', np.arange(100), tracker, imu, expected_frames=100,
                         failure_deg=95.5)
    assert score.mean_deg == pytest.approx(50.5, abs=1e-9)
    assert score.median_deg == pytest.approx(50.5, abs=1e-9)
    assert score.rms_deg == pytest.approx(math.sqrt(101 * 201 / 6), abs=1e-9)
    assert score.p95_deg == pytest.approx(95.05, abs=1e-9)  # linear interpolation
    assert score.max_deg == pytest.approx(100.0, abs=1e-9)
    assert score.failures == [[95, 99]]  # errors 96..100


def test_failure_runs():
    frames = np.array([3, 4, 5, 6, 8, 9, 10, 12])
    errors = np.array([31, 40, 30, 35, 36, 37, 5, 90.0])
    # 30 is not over a threshold of 30; 6 -> 8 is a gap.
    assert failure_runs(frames, errors, 30.0) == [[3, 4], [6, 6], [8, 9], [12, 12]]
    assert failure_runs(frames, errors, 100.0) == []
    assert failure_runs([], [], 30.0) == []
    runs = failure_runs(np.arange(5), np.full(5, 45.0), 30.0)
    assert runs == [[0, 4]] and all(type(x) is int for x in runs[0])
    with pytest.raises(ValueError, match='ascending'):
        failure_runs([2, 1], [0.0, 0.0], 30.0)
    with pytest.raises(ValueError, match='match'):
        failure_runs([1, 2], [0.0], 30.0)


@pytest.mark.parametrize('align', ['none', 'offset'])
def test_no_scored_frame(align):
    score = score_sensor('s', 'imu_s', [], np.zeros((0, 4)), [], expected_frames=60,
                         align=align)
    assert score.frames == 0 and score.missing == 60
    assert score.mean_deg is None and score.median_deg is None and score.rms_deg is None
    assert score.p95_deg is None and score.max_deg is None
    assert score.failures == [] and score.offset == list(IDENTITY)
    assert score.errors_deg.shape == (0,) and score.scored_frames.shape == (0,)
    text = json.dumps(score.as_dict(), allow_nan=False)
    assert '"mean_deg": null' in text


def test_bad_options_and_inputs():
    q = random_quats(np.random.default_rng(16), 3)
    with pytest.raises(OptionError) as caught:
        score_sensor('s', 'f', [0, 1, 2], q, q, expected_frames=3, align='bones')
    assert caught.value.name == 'align'
    assert 'none' in caught.value.problem and 'offset' in caught.value.problem
    with pytest.raises(OptionError) as caught:
        score_sensor('s', 'f', [0, 1, 2], q, q, expected_frames=3, failure_deg=-1.0)
    assert caught.value.name == 'failure_deg'
    with pytest.raises(ValueError, match='expected_frames'):
        score_sensor('s', 'f', [0, 1, 2], q, q, expected_frames=2)
    with pytest.raises(ValueError, match='ascending'):
        score_sensor('s', 'f', [0, 2, 1], q, q, expected_frames=3)
    with pytest.raises(ValueError, match='q_imu'):
        score_sensor('s', 'f', [0, 1, 2], q, q[:2], expected_frames=3)
    with pytest.raises(ValueError, match='integer'):
        score_sensor('s', 'f', [0.0, 1.0, 2.0], q, q, expected_frames=3)


def test_sensor_score_dict():
    rng = np.random.default_rng(17)
    imu = random_quats(rng, 10)
    score = score_sensor('left_forearm', 'imu_left_forearm', np.arange(10), imu, imu,
                         expected_frames=12, align='offset')
    assert isinstance(score, SensorScore)
    data = score.as_dict()
    assert list(data) == SENSOR_KEYS
    assert data['name'] == 'left_forearm' and data['frame_id'] == 'imu_left_forearm'
    assert type(data['frames']) is int and type(data['missing']) is int
    assert all(type(data[key]) is float for key in SENSOR_KEYS[4:9])
    assert all(type(x) is float for x in data['offset']) and len(data['offset']) == 4
    assert 'errors_deg' not in data and 'scored_frames' not in data
    with pytest.raises(ValueError):
        score.errors_deg[0] = 1.0  # read-only
    with pytest.raises(AttributeError):
        score.frames = 3


# -- silhouettes: mask_scores ----------------------------------------------------------------

def test_mask_scores_on_hand_made_masks():
    truth = np.zeros((4, 5), dtype=np.uint8)
    truth[1:3, 1:4] = 255  # 6 pixels
    predicted = np.zeros((4, 5), dtype=bool)
    predicted[2, 1:5] = True  # 4 pixels, 3 of them in truth
    iou, precision, recall = mask_scores(predicted, truth)
    assert iou == pytest.approx(3 / 7)
    assert precision == pytest.approx(3 / 4)
    assert recall == pytest.approx(3 / 6)
    assert mask_scores(truth, truth) == (1.0, 1.0, 1.0)
    assert all(type(x) is float for x in mask_scores(predicted, truth))


def test_mask_scores_empty_cases():
    empty = np.zeros((3, 3), dtype=bool)
    full = np.ones((3, 3), dtype=bool)
    assert mask_scores(empty, empty) == (1.0, 1.0, 1.0)
    assert mask_scores(empty, full) == (0.0, 1.0, 0.0)  # nothing predicted: misses all
    assert mask_scores(full, empty) == (0.0, 0.0, 1.0)  # nobody there: all wrong
    with pytest.raises(ValueError, match='shape'):
        mask_scores(np.zeros((3, 4)), empty)


# -- silhouettes: splat_points ---------------------------------------------------------------

@pytest.mark.parametrize('uv', [(40.0, 30.0), (40.3, 30.2), (-1.5, 2.0), (100.4, 80.6),
                                (97.5, 40.2), (20.2, 77.5)])
def test_splat_of_one_point_is_a_disc(uv):
    cam = make_camera(101, 81, f=200.0)
    depth, radius_px = 5.0, 4.3
    radius = radius_px * depth / 200.0
    point = backproject(cam, [uv], depth)
    mask = splat_points(point, cam, radius)
    expected = brute_disc(101, 81, uv, radius_px)
    np.testing.assert_array_equal(mask, expected)
    if uv == (40.0, 30.0):
        rows, cols = np.nonzero(mask)
        # Lattice points within 4.3 of a lattice point: 61, spanning 4 pixels each way.
        assert mask.sum() == 61
        assert (cols.min(), cols.max(), rows.min(), rows.max()) == (36, 44, 26, 34)
        assert cols.mean() == pytest.approx(40.0) and rows.mean() == pytest.approx(30.0)


def test_splat_radius_scales_with_depth():
    cam = make_camera(101, 81, f=200.0)
    near = splat_points(backproject(cam, [(50.0, 40.0)], 2.0), cam, 0.05)  # 5 px
    far = splat_points(backproject(cam, [(50.0, 40.0)], 4.0), cam, 0.05)  # 2.5 px
    assert np.count_nonzero(near[40]) == 11
    assert np.count_nonzero(far[40]) == 5


def test_a_tiny_splat_draws_one_pixel():
    cam = make_camera(64, 48)
    for radius in (0.0, 1e-6):
        mask = splat_points(backproject(cam, [(10.4, 20.6)], 3.0), cam, radius)
        assert mask.sum() == 1 and mask[21, 10]


def test_points_behind_the_camera_are_ignored():
    cam = make_camera(64, 48, rotated=False)
    behind = np.array([[0.0, 0.0, -3.0], [0.1, 0.1, -0.5]])  # would "project" into the image
    assert not splat_points(behind, cam, 0.2).any()
    front = backproject(cam, [(20.0, 20.0)], 3.0)
    both = splat_points(np.vstack([behind, front]), cam, 0.05)
    np.testing.assert_array_equal(both, splat_points(front, cam, 0.05))
    assert not splat_points(np.zeros((0, 3)), cam, 0.1).any()


def test_splat_matches_brute_force(monkeypatch):
    """Many points of all sizes, some off the image; also with tiny chunks, so the
    grouping and chunking cannot change the result."""
    rng = np.random.default_rng(18)
    cam = make_camera(64, 48, f=100.0)
    n = 150
    uv = rng.uniform([-15, -15], [79, 63], size=(n, 2))
    depth = rng.uniform(0.3, 6.0, size=n)
    points = backproject(cam, uv, depth)
    radius = 0.04
    expected = np.zeros((48, 64), dtype=bool)
    for (u, v), z in zip(uv, depth):
        expected |= brute_disc(64, 48, (u, v), 100.0 * radius / z)
    np.testing.assert_array_equal(splat_points(points, cam, radius), expected)
    monkeypatch.setattr(silhouette_module, '_CHUNK_PIXELS', 50)
    np.testing.assert_array_equal(splat_points(points, cam, radius), expected)


def test_voxel_radius_and_bad_radius():
    assert voxel_radius(2.0) == pytest.approx(math.sqrt(3.0))
    cam = make_camera(16, 16)
    with pytest.raises(ValueError, match='radius'):
        splat_points(np.zeros((1, 3)), cam, -1.0)


# -- silhouettes: rasterize_triangles --------------------------------------------------------

@pytest.mark.parametrize('corners', [
    [(3.3, 2.7), (60.1, 10.4), (20.6, 45.2)],  # inside the image, one winding
    [(20.6, 45.2), (60.1, 10.4), (3.3, 2.7)],  # the other winding
    [(-20.2, 5.1), (70.7, -8.3), (35.4, 70.9)],  # clipped by every image border
    [(50.2, 5.3), (70.1, 20.2), (52.3, 40.7)],  # clipped by the right border only
])
def test_one_triangle_matches_brute_force(corners):
    cam = make_camera(64, 48, f=100.0)
    vertices = backproject(cam, corners, [2.0, 3.0, 4.5])  # lines stay lines
    mask = rasterize_triangles(vertices, np.array([[0, 1, 2]]), cam)
    weights = barycentric(64, 48, corners)
    # No pixel centre so near an edge that rounding could decide it.
    assert np.min(np.abs(weights)) > 1e-9
    np.testing.assert_array_equal(mask, np.all(weights >= 0, axis=-1))
    assert mask.any()


def exact_camera(width: int, height: int) -> PinholeCamera:
    """World = camera frame, f = 64 and a half-pixel principal point: pixel
    coordinates with few binary digits survive backproject -> project exactly."""
    K = np.array([[64.0, 0.0, 15.5], [0.0, 64.0, 11.5], [0.0, 0.0, 1.0]])
    return PinholeCamera(K, np.eye(4), width, height)


def test_a_square_of_two_triangles_covers_its_pixel_rectangle():
    corners = [(9.75, 4.75), (19.25, 4.75), (19.25, 14.25), (9.75, 14.25)]
    expected = np.zeros((24, 32), dtype=bool)
    expected[5:15, 10:20] = True
    rows, cols = np.mgrid[0:24, 0:32]
    diagonal = expected & (rows - 5 == cols - 10)  # pixel centres on the shared edge
    upper_right = expected & (cols - 10 >= rows - 5)
    faces = np.array([[0, 1, 2], [0, 2, 3]])

    # Exact coordinates: a centre on an edge is inside, so both halves hold the diagonal.
    cam = exact_camera(32, 24)
    vertices = backproject(cam, corners, 2.0)
    np.testing.assert_array_equal(rasterize_triangles(vertices, faces, cam), expected)
    np.testing.assert_array_equal(rasterize_triangles(vertices, faces[:1], cam), upper_right)

    # Through a rotated camera the diagonal's centres are decided by rounding, but
    # each lands in at least one half: no crack.
    cam = make_camera(32, 24, f=80.0)
    vertices = backproject(cam, corners, 2.5)
    np.testing.assert_array_equal(rasterize_triangles(vertices, faces, cam), expected)
    first = rasterize_triangles(vertices, faces[:1], cam)
    second = rasterize_triangles(vertices, faces[1:], cam)
    np.testing.assert_array_equal(first & ~diagonal, upper_right & ~diagonal)
    np.testing.assert_array_equal(first | second, expected)
    assert not np.any(first & second & ~diagonal)


@pytest.mark.parametrize('face', [[0, 1, 2], [0, 2, 1]])
def test_pixel_centres_on_a_triangle_edge_are_inside(face):
    cam = exact_camera(32, 24)
    vertices = backproject(cam, [(2.0, 2.0), (10.0, 2.0), (2.0, 10.0)], 2.0)
    mask = rasterize_triangles(vertices, np.array([face]), cam)
    rows, cols = np.mgrid[0:24, 0:32]
    np.testing.assert_array_equal(mask, (cols >= 2) & (rows >= 2) & (cols + rows <= 12))
    assert mask.sum() == 45


def posed_camera(width: int, height: int, f: float, seed: int) -> PinholeCamera:
    """A camera at a random pose (rotation and translation), so projected vertices
    carry rounding."""
    rng = np.random.default_rng(seed)
    K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    M = np.eye(4)
    M[:3, :3] = Rotation.from_rotvec(rng.normal(scale=0.5, size=3)).as_matrix()
    M[:3, 3] = rng.normal(size=3)
    return PinholeCamera(K, M, width, height)


@pytest.mark.parametrize('seed', range(6))
def test_a_mesh_has_no_cracks(monkeypatch, seed):
    """A polygon split into a fan of 8 triangles around a pixel centre, with spokes
    along the rows, columns and diagonals, so each shared edge runs through a row of
    pixel centres whose side only rounding decides: every pixel centre inside the
    polygon is covered (no crack), none outside, whatever the chunking."""
    cam = posed_camera(64, 48, 100.0, seed)
    centre = np.array([31.0, 23.0])
    angles = np.radians(np.arange(0, 360, 45))
    radii = np.where(np.arange(8) < 4, 20.3, 16.3)[:, None]  # pixels, no pixel centre
    ring = centre + radii * np.column_stack([np.cos(angles), np.sin(angles)])
    depths = np.random.default_rng(seed).uniform(2.0, 4.0, size=9)
    vertices = backproject(cam, np.vstack([centre, ring]), depths)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % 8] for i in range(8)])
    # The polygon's outline (which rounding may decide, too) passes no pixel centre.
    outline = [barycentric(64, 48, [centre, ring[i], ring[(i + 1) % 8]])[..., 0]
               for i in range(8)]
    assert min(np.min(np.abs(w)) for w in outline) > 1e-9
    expected = np.zeros((48, 64), dtype=bool)
    for i in range(8):
        weights = barycentric(64, 48, [centre, ring[i], ring[(i + 1) % 8]])
        expected |= np.all(weights >= -1e-9, axis=-1)
    np.testing.assert_array_equal(rasterize_triangles(vertices, faces, cam), expected)
    monkeypatch.setattr(silhouette_module, '_CHUNK_PIXELS', 16)
    np.testing.assert_array_equal(rasterize_triangles(vertices, faces, cam), expected)


def test_shared_edges_are_evaluated_exactly_antisymmetrically():
    """What makes meshes crack-free: an edge's function, evaluated for a -> b and for
    b -> a (its two triangles), differs exactly in sign, bit for bit."""
    rng = np.random.default_rng(20)
    a = rng.uniform(-50, 150, size=(200, 2))
    b = rng.uniform(-50, 150, size=(200, 2))
    b[:20, 0] = a[:20, 0]  # vertical edges: the tie-break on v
    cols = rng.integers(0, 100, size=(200, 7)).astype(np.int64)
    rows = rng.integers(0, 100, size=(200, 5)).astype(np.int64)
    forward = silhouette_module._edge(a, b, cols, rows)
    backward = silhouette_module._edge(b, a, cols, rows)
    assert forward.shape == (200, 5, 7)
    np.testing.assert_array_equal(forward, -backward)
    # And it is the edge function cross(b - a, p - a).
    a4, b4 = a[:, None, None, :], b[:, None, None, :]  # (200, 1, 1, 2)
    direct = ((b4[..., 0] - a4[..., 0]) * (rows[:, :, None] - a4[..., 1])
              - (b4[..., 1] - a4[..., 1]) * (cols[:, None, :] - a4[..., 0]))
    np.testing.assert_allclose(forward, direct, rtol=1e-12, atol=1e-9)


def test_triangles_behind_the_camera_are_skipped():
    cam = make_camera(64, 48, rotated=False)
    front = backproject(cam, [(5.5, 5.5), (50.5, 8.5), (30.5, 40.5)], 3.0)
    behind = front.copy()
    behind[2] = [0.0, 0.0, -1.0]
    assert rasterize_triangles(front, np.array([[0, 1, 2]]), cam).any()
    assert not rasterize_triangles(behind, np.array([[0, 1, 2]]), cam).any()
    assert not rasterize_triangles(front, np.zeros((0, 3), dtype=int), cam).any()
    # Zero area: no interior, even where the segment runs through pixel centres.
    exact = exact_camera(32, 24)
    segment = backproject(exact, [(2.0, 2.0), (10.0, 2.0), (6.0, 2.0)], 2.0)
    assert not rasterize_triangles(segment, np.array([[0, 1, 2]]), exact).any()
    with pytest.raises(ValueError, match='vertex indices'):
        rasterize_triangles(front, np.array([[0, 1, 3]]), cam)


# -- silhouettes: score_view -----------------------------------------------------------------

def test_score_view():
    score = score_view(3, [0.5, 0.9, 0.7], [1.0, 0.8, 0.6], [0.4, 1.0, 0.7])
    assert isinstance(score, ViewScore)
    assert score.as_dict() == pytest.approx({'view': 3, 'mean_iou': 0.7, 'min_iou': 0.5,
                                             'mean_precision': 0.8, 'mean_recall': 0.7})
    assert list(score.as_dict()) == ['view', 'mean_iou', 'min_iou', 'mean_precision',
                                     'mean_recall']
    np.testing.assert_array_equal(score.ious, [0.5, 0.9, 0.7])
    empty = score_view(1, [], [], [])
    assert empty.as_dict() == {'view': 1, 'mean_iou': None, 'min_iou': None,
                               'mean_precision': None, 'mean_recall': None}
    with pytest.raises(ValueError, match='lengths'):
        score_view(1, [0.5], [0.5, 0.5], [0.5])
    with pytest.raises(ValueError, match=r'\[0, 1\]'):
        score_view(1, [np.nan], [0.5], [0.5])


# -- report ----------------------------------------------------------------------------------

def _plain(value) -> bool:
    """Only JSON's own Python types, all the way down."""
    if isinstance(value, dict):
        return all(type(k) is str and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return value is None or type(value) in (str, int, float, bool)


def test_report():
    rng = np.random.default_rng(19)
    imu = random_quats(rng, 20)
    sensors = [score_sensor('a', 'imu_a', np.arange(20), imu, imu, expected_frames=20),
               score_sensor('b', 'imu_b', [], [], [], expected_frames=20)]
    views = [score_view(1, [0.8], [0.9], [0.85]), score_view(2, [], [], [])]
    report = evaluation_report('ab_walk_01', 20, 'none', 30.0, sensors, views)
    assert list(report) == ['take', 'frames_scored', 'align', 'failure_deg', 'sensors',
                            'views']
    assert [s['name'] for s in report['sensors']] == ['a', 'b']
    assert list(report['sensors'][0]) == SENSOR_KEYS
    assert report['views'][1]['mean_iou'] is None
    assert _plain(report)
    assert json.loads(json.dumps(report, allow_nan=False)) == report

    without = evaluation_report('ab_walk_01', np.int64(20), 'offset', np.float32(30.0),
                                sensors, None)
    assert list(without) == ['take', 'frames_scored', 'align', 'failure_deg', 'sensors']
    assert _plain(without)
    json.dumps(without, allow_nan=False)
    assert 'views' in evaluation_report('t', 0, 'none', 30.0, [], [])
    with pytest.raises(OptionError) as caught:
        evaluation_report('t', 0, 'nope', 30.0, [], None)
    assert caught.value.name == 'align'
