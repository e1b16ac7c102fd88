"""``convert ROOT --all`` and ``info ROOT``: the whole database, as a user runs them.

The roots are laid out like the downloaded database (actor folders for the
silhouettes, per-actor meshes under InputFiles/, shared projection matrices,
sensor files under MPI08_PriorFiles/<actor>/), built from small generated takes.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from mpi08_ros import open_take
from mpi08_ros.dataset import (
    SilhouetteError,
    list_takes,
    read_sensor_stream,
    read_silhouette_header,
    read_silhouettes,
)
from mpi08_ros.demo import writers

from databases import build_database
from terminal import run_on_a_terminal

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
TAKES = (('ab', 'walk', '01'), ('ab', 'walk', '02'), ('br', 'jump', '01'), ('hb', 'run', '03'))
TAKE_IDS = ['ab_walk_01', 'ab_walk_02', 'br_jump_01', 'hb_run_03']
#: 24 frames x (5 IMUs, /tf, 4 x (camera_info, silhouette)) + 9 latched messages.
MESSAGES = 345


def lengthen(root: Path, frames: int) -> None:
    """Repeat every take's frames up to ``frames`` (cheaper than rendering them)."""
    for path in root.rglob('MPI_*.mat'):
        silhouettes = read_silhouettes(path)
        streams = [silhouettes.stream(k % silhouettes.num_frames) for k in range(frames)]
        writers.write_silhouettes_mat(path, streams, silhouettes.height, silhouettes.width,
                                      silhouettes.sampling_rate)
    for path in root.rglob('SensorOris*.dat'):
        stream = read_sensor_stream(path)
        quaternions = stream.quaternions[np.arange(frames) % stream.num_frames]
        writers.write_sensors(path, list(zip(stream.body_parts, stream.joint_ids.tolist())),
                              quaternions)


@pytest.fixture(scope='module')
def database_template(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp('database')
    return build_database(base / 'MPI08', base / 'sources', TAKES)


@pytest.fixture
def database(database_template, tmp_path) -> Path:
    """A writable copy of the four-take root."""
    return Path(shutil.copytree(database_template, tmp_path / 'MPI08'))


def convert(*args, timeout=180):
    return subprocess.run([MPI08, 'convert', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def info(*args, timeout=60):
    return subprocess.run([MPI08, 'info', *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def identities(out: Path) -> dict[str, tuple[int, int]]:
    """Per output file: (inode, mtime in ns); a conversion replaces both."""
    return {path.name: (path.stat().st_ino, path.stat().st_mtime_ns)
            for path in sorted(out.iterdir())}


def metadata(path: Path) -> dict[str, str]:
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_summary().statistics.message_count == MESSAGES
        return next(r.metadata for r in reader.iter_metadata() if r.name == 'mpi08')


def test_every_take_is_converted_and_a_broken_one_is_reported(database, tmp_path):
    broken = database / 'br' / 'jump' / 'Silhouettes' / 'MPI_br_jump_01_40_01.mat'
    broken.write_bytes(broken.read_bytes()[:300])
    out = tmp_path / 'out'  # created by convert
    result = convert(database, '--all', '-o', out, '-j', '2')
    assert result.returncode == 1, result.stderr
    assert 'Traceback' not in result.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        'ab_walk_01.mcap', 'ab_walk_02.mcap', 'hb_run_03.mcap']  # and no .partial
    for take_id in ('ab_walk_01', 'ab_walk_02', 'hb_run_03'):
        recorded = metadata(out / f'{take_id}.mcap')
        assert recorded['take'] == take_id
        assert json.loads(recorded['options'])['compression'] == 'zstd'
    errors = result.stderr.strip().splitlines()
    assert re.fullmatch(r'error: take br_jump_01: .*MPI_br_jump_01_40_01\.mat: truncated .*',
                        errors[0]), errors
    assert errors[-1] == 'error: 1 of 4 takes failed: br_jump_01'
    lines = result.stdout.splitlines()
    assert sorted(re.match(r'wrote .*/(\w+)\.mcap: 24 frames, 345 messages, \d+ bytes in ', line)
                  .group(1) for line in lines[:-1]) == ['ab_walk_01', 'ab_walk_02', 'hb_run_03']
    assert re.fullmatch(r'4 takes in [\d.]+ s \([\d.]+ takes/min, -j 2\): 3 converted \(72 '
                        r'frames, \d+ frames/s\), 0 up to date, 1 failed', lines[-1]), lines[-1]


def test_a_rerun_skips_what_is_up_to_date_and_force_converts_again(database, tmp_path):
    out = tmp_path / 'out'
    assert convert(database, '--all', '-o', out).returncode == 0
    first = identities(out)
    contents = {name: (out / name).read_bytes() for name in first}
    result = convert(database, '--all', '-o', out)
    assert result.returncode == 0, result.stderr
    assert identities(out) == first  # not even rewritten
    assert sorted(re.findall(r'^up to date: .*/(\w+)\.mcap \(same source files and options',
                             result.stdout, re.M)) == TAKE_IDS
    assert result.stdout.splitlines()[-1].endswith(
        ': 0 converted (0 frames, 0 frames/s), 4 up to date, 0 failed')
    result = convert(database, '--all', '-o', out, '--force')
    assert result.returncode == 0, result.stderr
    assert result.stdout.count('wrote ') == 4
    again = identities(out)
    assert all(again[name][0] != first[name][0] for name in first)  # new files...
    assert {name: (out / name).read_bytes() for name in first} == contents  # ...same bytes


def test_a_changed_source_file_or_option_converts_again(database, tmp_path):
    out = tmp_path / 'out'
    assert convert(database, '--all', '-o', out).returncode == 0
    before = identities(out)
    # One byte of hb_run_03's IMU stream (the last digit of a quaternion component).
    sensors = database / 'MPI08_PriorFiles' / 'hb' / 'SensorOrisTaSa_hb_run_03.dat'
    text = sensors.read_text().split('\n')
    last = text[2].split(' ')[0]
    text[2] = text[2].replace(last, last[:-1] + ('1' if last[-1] != '1' else '2'), 1)
    sensors.write_text('\n'.join(text))
    # One byte of actor ab's mesh: both of ab's takes read it.
    mesh = database / 'InputFiles' / 'ab' / 'MeshModel.dat'
    mesh.write_bytes(mesh.read_bytes() + b'\n')
    result = convert(database, '--all', '-o', out)
    assert result.returncode == 0, result.stderr
    after = identities(out)
    assert [name for name in before if after[name] != before[name]] == [
        'ab_walk_01.mcap', 'ab_walk_02.mcap', 'hb_run_03.mcap']
    assert 'up to date: ' in result.stdout and 'br_jump_01' in result.stdout
    # An option that changes the output converts every take; the same option again skips.
    result = convert(database, '--all', '-o', out, '--frame-prefix', 'b_')
    assert result.returncode == 0 and result.stdout.count('wrote ') == 4, result.stdout
    assert json.loads(metadata(out / 'br_jump_01.mcap')['options'])['frame_prefix'] == 'b_'
    result = convert(database, '--all', '-o', out, '--frame-prefix', 'b_')
    assert result.stdout.count('up to date: ') == 4, result.stdout


def test_jobs_1_and_2_and_one_take_at_a_time_write_the_same_bytes(database, tmp_path):
    one, two = tmp_path / 'j1', tmp_path / 'j2'
    assert convert(database, '--all', '-o', one, '-j', '1', '--quiet').returncode == 0
    result = convert(database, '--all', '-o', two, '-j', '2', '--quiet')
    assert result.returncode == 0 and result.stdout == '' and result.stderr == ''
    assert sorted(p.name for p in one.iterdir()) == [f'{t}.mcap' for t in TAKE_IDS]
    for name in (p.name for p in one.iterdir()):
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
    # The per-job recipe (convert --take, as GNU parallel or SLURM run it) writes the same
    # file, so --all then finds it up to date.
    single = tmp_path / 'single'
    single.mkdir()
    assert convert(database, '--take', 'br_jump_01', '-o', single / 'br_jump_01.mcap',
                   '--quiet').returncode == 0
    assert (single / 'br_jump_01.mcap').read_bytes() == (one / 'br_jump_01.mcap').read_bytes()
    result = convert(database, '--all', '-o', single)
    assert 'up to date: ' in result.stdout and result.stdout.count('wrote ') == 3


@pytest.mark.parametrize('interrupt', ['ctrl_c', 'sigterm'])
def test_ctrl_c_stops_every_worker_and_leaves_no_partial_file(tmp_path, interrupt):
    root = build_database(tmp_path / 'MPI08', tmp_path / 'sources', TAKES[:3], frames=8,
                          write_dat=False)
    lengthen(root, 3000)
    out = tmp_path / 'out'
    process = subprocess.Popen([MPI08, 'convert', str(root), '--all', '-o', str(out), '-j',
                                '2'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    deadline = time.monotonic() + 60
    while not (out.is_dir() and any(p.name.endswith('.partial') and p.stat().st_size > 10_000
                                    for p in out.iterdir())):
        assert time.monotonic() < deadline and process.poll() is None, process.poll()
        time.sleep(0.01)
    if interrupt == 'ctrl_c':
        os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    else:
        process.terminate()  # a scheduler's cancel: SIGTERM to convert alone
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == (130 if interrupt == 'ctrl_c' else 143), stderr
    assert stderr == 'error: interrupted\n'
    # The takes in progress (3000 frames each, just begun) were abandoned, not finished,
    # and neither they nor the take not yet started left anything.
    assert list(out.iterdir()) == []
    with pytest.raises(ProcessLookupError):
        os.killpg(process.pid, 0)  # no worker is left running


def test_one_progress_bar_for_the_whole_database(database, tmp_path):
    code, text, stdout = run_on_a_terminal([MPI08, 'convert', str(database), '--all', '-o',
                                            str(tmp_path / 'out'), '-j', '2'], columns=120)
    assert code == 0
    assert '4/4 takes' in text and '96/96' in text and 'frame/s' in text, text
    assert stdout.count('wrote ') == 4  # one summary line per take, on stdout


@pytest.mark.parametrize('args, problem', [
    (['--take', 'ab_walk_01'], '--take cannot be used with it'),
    (['--mesh-file', 'x.dat'], '--mesh-file cannot be used with it'),
    (['-j', '0'], 'must be >= 1'),
])
def test_usage_errors_exit_2(database, tmp_path, args, problem):
    result = convert(database, '--all', '-o', tmp_path / 'out', *args)
    assert result.returncode == 2 and problem in result.stderr, result.stderr
    assert not (tmp_path / 'out').exists()


def test_force_and_jobs_need_all(database, tmp_path):
    result = convert(database, '--take', 'ab_walk_01', '-o', tmp_path / 'x.mcap', '--force')
    assert result.returncode == 2 and '--force: only with --all' in result.stderr


def test_output_must_be_a_directory(database, tmp_path):
    (tmp_path / 'file').write_text('x')
    result = convert(database, '--all', '-o', tmp_path / 'file')
    assert result.returncode == 1 and 'Traceback' not in result.stderr
    assert result.stderr == f'error: cannot write to {tmp_path / "file"}: with --all, -o names ' \
        f'a directory\n'
    result = convert(database, '--all', '-o', tmp_path / 'missing' / 'out')
    assert result.returncode == 1 and 'does not exist' in result.stderr


# --- info ROOT ----------------------------------------------------------------------------

def test_info_lists_every_take_with_frames_views_and_fps(tmp_path):
    root = build_database(tmp_path / 'MPI08', tmp_path / 'sources', TAKES[:3])
    # hb's take: two views, 30 frames at 50 fps.
    build_database(root, tmp_path / 'more', [('hb', 'run', '03')], frames=30, fps=50.0,
                   views=(0, 1))
    result = info(root, '--json')
    assert result.returncode == 0, result.stderr
    listed = json.loads(result.stdout)
    assert listed['root'] == str(root)
    assert [t['take'] for t in listed['takes']] == TAKE_IDS
    for entry in listed['takes']:
        take = open_take(root, take=entry['take'])  # the listing agrees with a full read
        assert entry == {'take': take.take_id, 'actor': take.files.actor,
                         'sequence': take.files.sequence, 'take_number': take.files.take,
                         'frames': take.num_frames, 'fps': take.fps,
                         'duration_s': take.num_frames / take.fps, 'views': list(take.views),
                         'image_size': list(take.image_size())}
    assert listed['takes'][3]['frames'] == 30 and listed['takes'][3]['views'] == [0, 1]
    assert listed['takes'][3]['fps'] == 50.0
    text = info(root)
    assert text.returncode == 0 and text.stderr == ''
    assert text.stdout.splitlines()[0] == f'4 takes under {root}:'
    assert re.search(r'^  hb_run_03 +30 frames at 50 fps \( +0\.600 s\), 2 views: 00 01 '
                     r'\(image 160x120\)$', text.stdout, re.M), text.stdout
    # A single take (or --take) keeps the full summary, with the same "takes" entry.
    single = json.loads(info(root, '--take', 'hb_run_03', '--json').stdout)
    assert single['takes'] == [listed['takes'][3]] and 'calibration' in single


def test_info_lists_a_broken_take_with_its_error(database):
    sensors = database / 'MPI08_PriorFiles' / 'br' / 'SensorOrisTaSa_br_jump_01.dat'
    sensors.write_text('Numframes: lots NumSensors 5\n')
    result = info(database, '--json')
    assert result.returncode == 1
    assert 'Traceback' not in result.stderr
    takes = {t['take']: t for t in json.loads(result.stdout)['takes']}
    assert takes['br_jump_01']['error'].startswith(f'{sensors}:1: header')
    assert 'frames' not in takes['br_jump_01'] and takes['ab_walk_01']['frames'] == 24
    assert result.stderr == (f'error: {database} holds 4 takes: ab_walk_01, ab_walk_02, '
                             f'br_jump_01, hb_run_03; 1 cannot be read: br_jump_01\n')
    text = info(database)
    assert re.search(r'^  br_jump_01  error: .*SensorOrisTaSa_br_jump_01\.dat:1: ', text.stdout,
                     re.M), text.stdout


# --- headers without the runs ------------------------------------------------------------

@pytest.mark.parametrize('changes, suffix', [({}, '.mat'), ({'mat_version': '7.3'}, '.mat'),
                                             ({}, '.dat')])
def test_a_silhouette_header_equals_the_full_read(make_take, changes, suffix):
    root = make_take(frames=7, fps=25.0, **changes)
    path = next((root / 'Silhouettes').glob(f'*_01{suffix}'))
    header = read_silhouette_header(path)
    full = read_silhouettes(path)
    assert (header.height, header.width, header.num_frames, header.sampling_rate) == (
        full.height, full.width, full.num_frames, full.sampling_rate) == (120, 160, 7, 25.0)


def test_the_listing_does_not_read_the_runs(database):
    # The .mat file's last bytes are frameRLE's zlib checksum: only a full read sees them.
    path = database / 'hb' / 'run' / 'Silhouettes' / 'MPI_hb_run_03_40_00.mat'
    data = bytearray(path.read_bytes())
    data[-1] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(SilhouetteError, match='corrupt compressed data'):
        read_silhouettes(path)
    assert read_silhouette_header(path).num_frames == 24
    assert [t.frames for t in list_takes(database)] == [24, 24, 24, 24]
