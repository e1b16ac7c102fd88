"""``info``: text and JSON summaries, exit codes, and no tracebacks on bad takes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mpi08_ros import open_take
from mpi08_ros.cli import info

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')


def test_json_keys_and_values(small_dir, capsys):
    assert info.run(info.parser().parse_args([str(small_dir), '--json'])) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['frames'] == 24 and out['fps'] == 40.0
    assert out['views'] == [0, 1, 2, 3]
    assert out['image_size'] == [160, 120]
    assert out['sensors'][0] == {'name': 'left_shin', 'joint_id': 10, 'label': 'lknee lankle',
                                 'topic': '/mpi08/imu/left_shin',
                                 'frame_id': 'mpi08_imu_left_shin'}
    assert out['mesh'] == {'vertices': 1710, 'faces': 3360, 'joints': 14, 'skinning_weights': 2,
                           'face_index_base': 1, 'height_m': pytest.approx(1.761, abs=1e-3)}
    assert out['length_unit']['unit'] == 'mm'
    assert set(out['files']) >= {'mesh', 'sensors', 'projections', 'silhouettes'}
    calibration = out['calibration']['00']
    assert calibration['p_relative_error'] < 1e-6
    assert calibration['rotation_orthonormality_error'] < 1e-9
    assert calibration['frame_id'] == 'mpi08_cam00_optical'
    take = open_take(small_dir)
    # Camera centres in the ROS world (z-up by default): the cameras are 1.4-1.7 m up.
    assert calibration['centre_m'] == pytest.approx(take.world.points(take.cameras[0].centre))
    assert 1.3 < calibration['centre_m'][2] < 1.7
    assert out['up_axis'] == 'z_up' and out['world_frame'] == 'mpi08_world'


def test_text_summary(small_dir, capsys):
    assert info.run(info.parser().parse_args([str(small_dir)])) == 0
    out = capsys.readouterr().out
    assert 'take demo_walk_01' in out and 'frames: 24 at 40 fps' in out
    assert '/mpi08/imu/upper_back' in out and "label 'chest neck'" in out
    assert 'height 1.761 m' in out


def test_root_with_several_takes_lists_them(make_take, tmp_path, capsys):
    root = tmp_path / 'root'
    make_take(actor='ab').rename(root)
    second = make_take(actor='br')
    (second / 'Silhouettes').rename(root / 'br_silhouettes')
    # br's silhouettes came without br's sensor files: listed with the error, exit 1.
    assert info.run(info.parser().parse_args([str(root)])) == 1
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert lines[0] == f'2 takes under {root}:'
    assert lines[1].startswith('  ab_walk_01      24 frames at 40 fps')
    assert lines[2].startswith(f'  br_walk_01  error: {root}: no SensorOrisTaSa*.dat file found '
                               f'for take br_walk_01')
    assert captured.err == (f'error: {root} holds 2 takes: ab_walk_01, br_walk_01; 1 cannot be '
                            f'read: br_walk_01\n')
    assert info.run(info.parser().parse_args([str(root), '--take', 'ab_walk_01'])) == 0


def run_info(*args):
    return subprocess.run([MPI08, 'info', *args], capture_output=True, text=True, timeout=60)


def test_invalid_take_exits_1_with_one_clear_line(small_dir, copy_take):
    root = copy_take(small_dir)
    mesh = root / 'InputFiles' / 'MeshModel.dat'
    lines = mesh.read_text().splitlines()
    mesh.write_text('\n'.join(lines[:100]) + '\n')
    result = run_info(str(root))
    assert result.returncode == 1
    assert 'Traceback' not in result.stderr
    assert result.stderr.startswith(f'error: {mesh}:100: truncated')
    assert result.stdout == ''


def test_usage_error_exits_2():
    result = run_info('--json')
    assert result.returncode == 2 and 'usage:' in result.stderr


def test_warnings_go_to_stderr(make_take):
    result = run_info(str(make_take(uncalibrated_view=99)))
    assert result.returncode == 0
    assert 'warning: ' in result.stderr and 'view 99' in result.stderr


def test_geometry_check_is_reported_and_high_on_a_consistent_take(small_dir, capsys):
    assert info.run(info.parser().parse_args([str(small_dir), '--json'])) == 0
    captured = capsys.readouterr()
    geometry = json.loads(captured.out)['geometry']
    assert geometry['verdict'] == 'consistent' and len(geometry['frames']) == 5
    assert geometry['voxel_size_m'] == 0.02
    assert set(geometry['views']) == {'00', '01', '02', '03'}
    for figures in geometry['views'].values():
        assert figures['iou'] > 0.8 and figures['mesh_in_image'] == 1.0
    assert 'warning: geometry' not in captured.err
    order = json.loads(captured.out)['rle_order']
    assert order['chosen_by'] == 'auto' and order['order'] == 'column'
    assert order['iou']['column'] > order['iou']['row'] + 0.05


def test_no_geometry_skips_the_check(small_dir, capsys):
    assert info.run(info.parser().parse_args([str(small_dir), '--json', '--no-geometry'])) == 0
    assert 'geometry' not in json.loads(capsys.readouterr().out)


def swap_calibrations(root):
    folder = root / 'InputFiles' / 'ProjectionMatrices'
    first, second = folder / 'proj01.dat', folder / 'proj02.dat'
    text = first.read_text()
    first.write_text(second.read_text())
    second.write_text(text)


def calibration_in_metres(root):
    """Rewrite every proj??.dat with M's translation in metres; the mesh stays in mm."""
    from mpi08_ros.dataset import read_camera
    from mpi08_ros.demo import writers

    for path in (root / 'InputFiles' / 'ProjectionMatrices').glob('proj*.dat'):
        camera = read_camera(path)
        M = camera.M.copy()
        M[:3, 3] *= 0.001
        writers.write_projection(path, np.hstack([camera.K, np.zeros((3, 1))]) @ M, camera.K, M)


@pytest.mark.parametrize('break_take, args, cause', [
    (None, ['--rle-order', 'column'], 'RLE pixel order'),  # a row-major take read as column
    (swap_calibrations, [], 'calibration'),
    (calibration_in_metres, [], 'length unit'),
])
def test_an_inconsistent_take_warns_naming_the_likely_causes(make_take, capsys, break_take,
                                                             args, cause):
    root = make_take(rle_order='row' if break_take is None else 'column')
    if break_take is not None:
        break_take(root)
    assert info.run(info.parser().parse_args([str(root), '--json', *args])) == 0
    captured = capsys.readouterr()
    geometry = json.loads(captured.out)['geometry']
    assert geometry['verdict'] != 'consistent'
    assert min(v['iou'] or 0.0 for v in geometry['views'].values()) < 0.5 or \
        min(v['coverage'] or 0.0 for v in geometry['views'].values()) < 0.9
    warnings = [line for line in captured.err.splitlines() if line.startswith('warning: geometry')]
    assert warnings and any(cause in line for line in warnings), captured.err


@pytest.mark.parametrize('written, size', [('row', (160, 120)), ('column', (160, 120)),
                                           ('row', (128, 128)), ('column', (128, 128))])
def test_auto_rle_order_picks_the_order_the_take_was_written_in(make_take, written, size):
    width, height = size
    take = open_take(make_take(rle_order=written, width=width, height=height))
    assert take.rle_order_decision is not None and take.rle_order_decision.order == written
    assert {s.order for s in take.silhouettes.values()} == {written}
    other = 'row' if written == 'column' else 'column'
    iou = take.rle_order_decision.iou
    assert iou[written] > 0.8 and iou[written] >= iou[other] + 0.05
    assert open_take(take.files.root, rle_order=other).silhouettes[0].order == other  # forced
