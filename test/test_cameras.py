"""proj??.dat: blocks in any order, calibration checks, camera centre."""

from __future__ import annotations

import numpy as np
import pytest

from mpi08_ros.dataset import CameraFormatError, read_camera
from mpi08_ros.demo import synthetic
from mpi08_ros.demo.writers import write_projection

K = np.array([[1000.0, 0.0, 500.0], [0.0, 1001.0, 499.0], [0.0, 0.0, 1.0]])


def rotation_y(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def make_M(angle=0.4, t=(100.0, -200.0, 3000.0)):
    M = np.eye(4)
    M[:3, :3] = rotation_y(angle)
    M[:3, 3] = t
    return M


def write(tmp_path, P=None, K_=K, M=None, order='PKM', name='proj03.dat'):
    M = make_M() if M is None else M
    P = np.hstack([K_, np.zeros((3, 1))]) @ M if P is None else P
    path = tmp_path / name
    write_projection(path, P, K_, M, order=order)
    return path


def test_demo_cameras_match_the_generator(demo_dir):
    for view in range(4):
        camera = read_camera(demo_dir / 'InputFiles' / 'ProjectionMatrices' / f'proj{view:02d}.dat')
        K_, M = synthetic.camera_matrices(view, 4, 1004, 1004)
        assert camera.view == view
        np.testing.assert_allclose(camera.K, K_, rtol=1e-9)
        np.testing.assert_allclose(camera.M, M, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(camera.P, np.hstack([K_, np.zeros((3, 1))]) @ M, rtol=1e-8)
        assert camera.p_error < 1e-8


@pytest.mark.parametrize('order', ['PKM', 'KMP', 'MPK'])
def test_any_block_order_and_the_centre(tmp_path, order):
    camera = read_camera(write(tmp_path, order=order))
    M = make_M()
    np.testing.assert_allclose(camera.centre, -np.linalg.solve(M[:3, :3], M[:3, 3]))
    np.testing.assert_allclose(camera.K, K)
    assert camera.view == 3
    assert camera.warnings == ()


def test_p_is_checked_up_to_scale(tmp_path):
    P = 3.5 * np.hstack([K, np.zeros((3, 1))]) @ make_M()
    assert read_camera(write(tmp_path, P=P)).p_error < 1e-9
    P[0, 0] += 50
    camera = read_camera(write(tmp_path, P=P))
    assert camera.p_error > 1e-3
    assert 'P differs from [K|0]M' in camera.warnings[0].what


def test_missing_block(tmp_path):
    path = tmp_path / 'proj00.dat'
    path.write_text('P\n1 0 0 0\n0 1 0 0\n0 0 1 0\n\nK\n1 0 0\n0 1 0\n0 0 1\n')
    with pytest.raises(CameraFormatError, match=r'proj00\.dat: missing matrix block\(s\) M'):
        read_camera(path)


def test_wrong_shape_names_the_line(tmp_path):
    path = write(tmp_path)
    text = path.read_text().replace('1000 0 500', '1000 0', 1)
    path.write_text(text)
    with pytest.raises(CameraFormatError, match=r':7: matrix K must be 3x3, row has 2 numbers'):
        read_camera(path)


def test_too_few_rows(tmp_path):
    path = tmp_path / 'proj00.dat'
    path.write_text('K\n1 0 0\n0 1 0\n\nP\n1 0 0 0\n0 1 0 0\n0 0 1 0\n\nM\n1 0 0 0\n0 1 0 0\n'
                    '0 0 1 0\n0 0 0 1\n')
    with pytest.raises(CameraFormatError, match=r':1: matrix K must be 3x3, found 2 rows'):
        read_camera(path)


def test_singular_m(tmp_path):
    M = make_M()
    M[:3, :3] = 0
    with pytest.raises(CameraFormatError, match='M is singular'):
        read_camera(write(tmp_path, M=M, P=np.ones((3, 4))))


def test_reflection_is_not_a_rotation(tmp_path):
    M = make_M()
    M[:3, :3] = M[:3, :3] @ np.diag([1, 1, -1])
    with pytest.raises(CameraFormatError, match='a reflection, not a rotation'):
        read_camera(write(tmp_path, M=M))


def test_non_orthonormal_rotation(tmp_path):
    M = make_M()
    M[:3, :3] *= 1.1
    with pytest.raises(CameraFormatError, match='not orthonormal'):
        read_camera(write(tmp_path, M=M))


def test_non_triangular_k(tmp_path):
    bad = K.copy()
    bad[1, 0] = 3.0
    with pytest.raises(CameraFormatError, match=r':6: K is not upper triangular'):
        read_camera(write(tmp_path, K_=bad))


def test_k22_must_be_one(tmp_path):
    bad = K.copy()
    bad[2, 2] = 2.0
    with pytest.raises(CameraFormatError, match=r'K\[2,2\] must be 1'):
        read_camera(write(tmp_path, K_=bad))


def test_non_numeric_and_unknown_block(tmp_path):
    path = write(tmp_path)
    path.write_text(path.read_text().replace('1000 0 500', '1000 zero 500'))
    with pytest.raises(CameraFormatError, match=r":\d+: matrix K: token 2 'zero' is not a number"):
        read_camera(path)
    path.write_text('Q\n1 2 3\n')
    with pytest.raises(CameraFormatError, match=r":1: unknown block 'Q'"):
        read_camera(path)


def test_lenient_headers_and_crlf(tmp_path):
    path = write(tmp_path)
    text = path.read_text().replace('P\n', 'P:\n').replace('K\n', 'k\n').replace('\n', '\r\n')
    path.write_text(text, newline='')
    assert read_camera(path).view == 3
