"""Take discovery: a take folder, the database root, selectors, ambiguity, bad trees."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from mpi08_ros.dataset import DatasetError, DiscoveryError, open_take, scan, select_take
from mpi08_ros.errors import OptionError

from databases import build_database


@pytest.fixture
def database_root(tmp_path):
    """Two actors laid out like the downloaded database: actor folders beside
    InputFiles/ (per-actor meshes, shared projection matrices) and MPI08_PriorFiles/."""
    root = tmp_path / 'MPI08'
    for take in (('ab', 'walk', '01'), ('ab', 'walk', '02'), ('br', 'jump', '01')):
        build_database(root, tmp_path / 'sources', [take], frames=6 + int(take[2]))
    return root


def test_a_take_folder_needs_no_selector(small_dir):
    files = select_take(scan(small_dir))
    assert files.take_id == 'demo_walk_01'
    assert sorted(files.silhouettes) == [0, 1, 2, 3]
    assert all(path.suffix == '.mat' for path in files.silhouettes.values())  # .mat preferred
    assert set(files.sensors) == {'calibrated', 'global', 'aligned'}


def test_database_root_lists_its_takes(database_root):
    assert scan(database_root).take_ids() == ['ab_walk_01', 'ab_walk_02', 'br_jump_01']
    with pytest.raises(DiscoveryError, match='holds 3 takes: ab_walk_01, ab_walk_02, '
                       'br_jump_01; choose one with take:='):
        open_take(database_root)


@pytest.mark.parametrize('take_id, frames', [('ab_walk_01', 7), ('ab_walk_02', 8),
                                             ('br_jump_01', 7)])
def test_selector_picks_the_files_of_that_actor_and_take(database_root, take_id, frames):
    take = open_take(database_root, take=take_id)
    actor = take_id.split('_')[0]
    assert take.files.mesh == database_root / 'InputFiles' / actor / 'MeshModel.dat'
    assert take.files.sensors['calibrated'].name == f'SensorOrisTaSa_{take_id}.dat'
    assert all(path.parent.name == 'ProjectionMatrices' for path in take.files.projections.values())
    assert take.num_frames == frames


def test_unknown_selector_lists_the_takes(database_root):
    with pytest.raises(DiscoveryError, match=r"no take 'ab_run_01' here; takes found: ab_walk_01"):
        open_take(database_root, take='ab_run_01')


def test_ambiguous_files_are_listed_and_overrides_settle_them(database_root):
    copy = database_root / 'InputFiles' / 'ab' / 'old'
    copy.mkdir()
    shutil.copy(database_root / 'InputFiles' / 'ab' / 'MeshModel.dat', copy / 'MeshModel.dat')
    with pytest.raises(DiscoveryError, match=r'several MeshModel\.dat files fit take ab_walk_01: '
                       r'.*InputFiles/ab/MeshModel\.dat, .*InputFiles/ab/old/MeshModel\.dat; '
                       r'choose one with the mesh_file override'):
        open_take(database_root, take='ab_walk_01')
    take = open_take(database_root, take='ab_walk_01', mesh_file=copy / 'MeshModel.dat')
    assert take.files.mesh == copy / 'MeshModel.dat'


def test_silhouette_and_sensor_overrides(small_dir, tmp_path):
    silhouettes = sorted((small_dir / 'Silhouettes').glob('*_0[12].dat'))
    sensor = small_dir / 'PriorFiles' / 'SensorOrisTa_demo_walk_01.dat'
    take = open_take(small_dir, silhouette_files=silhouettes, sensor_file=sensor,
                     projection_dir=small_dir / 'InputFiles' / 'ProjectionMatrices')
    assert take.views == (1, 2)
    assert take.files.sensors['calibrated'] == sensor
    assert take.files.silhouettes[1].suffix == '.dat'


def test_uncalibrated_view_is_skipped_with_a_warning(make_take):
    root = make_take(uncalibrated_view=99)
    take = open_take(root)
    assert take.views == (0, 1, 2, 3)
    assert take.files.skipped_views == {99: 'has silhouettes but no projection file (uncalibrated)'}
    assert any('view 99 has silhouettes but no proj99.dat: skipped' in str(w)
               for w in take.warnings)


def test_projection_without_silhouettes_is_skipped_with_a_warning(small_dir, copy_take):
    root = copy_take(small_dir)
    for path in (root / 'Silhouettes').glob('*_03.*'):
        path.unlink()
    take = open_take(root)
    assert take.views == (0, 1, 2)
    assert any('view 3 has a projection file but no silhouettes' in str(w) for w in take.warnings)


def test_no_view_with_both_is_an_error(small_dir, copy_take):
    root = copy_take(small_dir)
    shutil.rmtree(root / 'InputFiles' / 'ProjectionMatrices')
    with pytest.raises(DiscoveryError, match='has no view with both silhouettes and a projection'):
        open_take(root)


def test_missing_mesh_or_sensor_variant(small_dir, copy_take):
    root = copy_take(small_dir)
    (root / 'PriorFiles' / 'SensorOrisTaSaOnlyGlobal_demo_walk_01.dat').unlink()
    assert open_take(root).orientation_variant == 'calibrated'
    with pytest.raises(DiscoveryError, match=r'no SensorOrisTaSaOnlyGlobal\*\.dat file found for '
                       r'take demo_walk_01 \(orientations:=global; variants found: aligned, '
                       r'calibrated\)'):
        open_take(root, orientations='global')
    (root / 'InputFiles' / 'MeshModel.dat').unlink()
    with pytest.raises(DiscoveryError, match='no MeshModel.dat found for take demo_walk_01'):
        open_take(root)


def test_empty_directory_and_missing_directory(tmp_path):
    with pytest.raises(DiscoveryError, match='no silhouette files .* not an MPI08 take'):
        open_take(tmp_path)
    with pytest.raises(DiscoveryError, match='no such directory'):
        open_take(tmp_path / 'missing')


def test_symlink_loop_is_an_error_not_a_hang(small_dir, copy_take):
    root = copy_take(small_dir)
    os.symlink(root, root / 'InputFiles' / 'loop')
    with pytest.raises(DiscoveryError, match='symlink loop'):
        open_take(root)


def test_self_referencing_link_is_an_error(small_dir, copy_take):
    root = copy_take(small_dir)
    os.symlink(root / 'PriorFiles' / 'self', root / 'PriorFiles' / 'self')
    with pytest.raises(DiscoveryError, match='symlink loop'):
        open_take(root)


def test_a_second_link_to_a_scanned_directory_is_not_a_loop(small_dir, copy_take, tmp_path):
    root = copy_take(small_dir)
    os.symlink(root / 'InputFiles', root / 'inputs_again')
    take = open_take(root)  # scanned once, so its files are not found twice
    assert take.files.mesh == root / 'InputFiles' / 'MeshModel.dat'
    outside = copy_take(small_dir, 'outside')
    shutil.rmtree(root / 'Silhouettes')
    os.symlink(outside / 'Silhouettes', root / 'Silhouettes')
    os.unlink(root / 'inputs_again')
    assert open_take(root).num_frames == 24  # linked data directories are followed


def test_a_file_that_is_a_directory(small_dir, copy_take):
    root = copy_take(small_dir)
    (root / 'InputFiles' / 'MeshModel.dat').unlink()
    (root / 'InputFiles' / 'MeshModel.dat').mkdir()
    with pytest.raises(DatasetError, match=r'MeshModel\.dat: is a directory, expected a file'):
        open_take(root)


def test_unreadable_file(small_dir, monkeypatch):
    import builtins

    real_open = builtins.open
    mesh = small_dir / 'InputFiles' / 'MeshModel.dat'

    def guarded_open(file, *args, **kwargs):  # tests run as root, so chmod would not do
        if str(file) == str(mesh):
            raise PermissionError(13, 'Permission denied', str(file))
        return real_open(file, *args, **kwargs)
    monkeypatch.setattr(builtins, 'open', guarded_open)
    with pytest.raises(DatasetError, match=r'MeshModel\.dat: permission denied'):
        open_take(small_dir)


def test_views_selection(small_dir):
    take = open_take(small_dir, views=[2, 0])
    assert take.views == (0, 2)
    with pytest.raises(OptionError, match=r'^views: \[7\] are not usable views of take '
                       r'demo_walk_01 .*\(usable: \[0, 1, 2, 3\]\)'):
        open_take(small_dir, views=[7])


def test_frame_count_is_the_shortest_stream_with_a_warning(small_dir, copy_take):
    from mpi08_ros.dataset import read_silhouettes
    from mpi08_ros.demo import writers

    root = copy_take(small_dir)
    for path in (root / 'Silhouettes').glob('*_01.*'):
        path.unlink()
    original = read_silhouettes(small_dir / 'Silhouettes' / 'MPI_demo_walk_01_40_01.mat')
    streams = [np.asarray(original.stream(i)) for i in range(20)]
    writers.write_silhouettes_mat(root / 'Silhouettes' / 'MPI_demo_walk_01_40_01.mat', streams,
                                  original.height, original.width, 40.0)
    take = open_take(root)
    assert take.num_frames == 20
    assert any('streams differ in length' in str(w) and 'view 1: 20' in str(w)
               for w in take.warnings)
