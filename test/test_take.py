"""The Take object, units and the up axis."""

from __future__ import annotations

import numpy as np
import pytest

from mpi08_ros import open_take
from mpi08_ros.dataset import WorldConvention, decide_length_unit


def test_frames_iterate_lazily_with_every_view(small_dir):
    take = open_take(small_dir)
    frames = list(take.frames(3, 5))
    assert [f.index for f in frames] == [3, 4, 5]
    assert frames[0].time == pytest.approx(3 / 40)
    assert set(frames[0].masks) == {0, 1, 2, 3}
    np.testing.assert_array_equal(frames[1].masks[2], take.mask(2, 4))
    np.testing.assert_array_equal(frames[2].orientations, take.sensors.quaternions[5])
    with pytest.raises(IndexError):
        take.mask(0, take.num_frames)


def test_fps_comes_from_sampling_rate_unless_overridden(small_dir):
    assert open_take(small_dir).fps == 40.0
    assert open_take(small_dir, fps=25).fps == 25.0
    with pytest.raises(ValueError):
        open_take(small_dir, fps=0)


@pytest.mark.parametrize('extent, unit', [(1800, 'mm'), (180, 'cm'), (1.8, 'm')])
def test_auto_length_unit(extent, unit):
    decision = decide_length_unit(extent)
    assert decision.unit == unit and not decision.guessed


def test_implausible_size_is_metres_with_a_warning(make_take):
    root = make_take(scale=10.0)  # a 17.6 m tall person: no unit fits
    take = open_take(root)
    assert take.length_unit.unit == 'm' and take.length_unit.guessed
    assert any('length unit' in str(w) for w in take.warnings)


def test_metre_take_is_detected(make_take):
    take = open_take(make_take(scale=0.001))
    assert take.length_unit.unit == 'm'
    assert take.mesh.height() == pytest.approx(1.761, abs=0.01)


def test_explicit_length_unit(small_dir):
    assert open_take(small_dir, length_unit='cm').length_unit.scale == 0.01
    with pytest.raises(ValueError):
        open_take(small_dir, length_unit='inch')


def test_up_axis_z_up_rotates_y_up_to_z_up():
    world = WorldConvention(0.001, 'z_up')
    np.testing.assert_allclose(world.points([0, 1000, 0]), [0, 0, 1])
    np.testing.assert_allclose(world.points([0, 0, 1000]), [0, -1, 0])
    # An orientation that is identity in the y-up world becomes +90 deg about x.
    q = world.quaternions_wxyz(np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(q, [np.sqrt(0.5), np.sqrt(0.5), 0, 0])
    # A sensor-frame vector mapped by the converted orientation lands where the
    # original orientation put it, expressed in the z-up world.
    from scipy.spatial.transform import Rotation

    q_file = Rotation.from_euler('xyz', [0.3, -0.2, 0.5]).as_quat()  # x, y, z, w
    q_wxyz = np.roll(q_file, 1)
    converted = np.roll(world.quaternions_wxyz(q_wxyz), -1)
    v = np.array([0.2, 0.7, -0.1])
    lhs = Rotation.from_quat(converted).apply(v)
    rhs = world.rotation @ Rotation.from_quat(q_file).apply(v)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    with pytest.raises(ValueError):
        WorldConvention(1.0, 'x')


def test_source_files_carry_size_and_sha256(small_dir):
    import hashlib

    take = open_take(small_dir)
    files = take.source_files()
    roles = [f.role for f in files]
    assert roles[:2] == ['mesh', 'sensors_calibrated'] and 'silhouettes_03' in roles
    mesh = files[0]
    assert mesh.sha256 == hashlib.sha256(mesh.path.read_bytes()).hexdigest()
    assert mesh.size == mesh.path.stat().st_size
