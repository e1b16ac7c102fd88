"""``convert`` as a user runs it: summary, progress bar, exit codes, nothing half-written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from terminal import run_on_a_terminal

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')


def convert(*args, timeout=120):
    return subprocess.run([MPI08, 'convert', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def test_convert_prints_a_one_line_summary(small_dir, tmp_path):
    out = tmp_path / 'out.mcap'
    result = convert(small_dir, '-o', out)
    assert result.returncode == 0, result.stderr
    # 24 frames x (5 IMUs, /tf, 4 x (camera_info, silhouette)) + 9 latched messages.
    assert re.fullmatch(r'wrote .*out\.mcap: 24 frames, 345 messages, \d+ bytes in [\d.]+ s '
                        r'\(\d+ frames/s, [\d.]+x real time\)\n', result.stdout), result.stdout
    with open(out, 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.message_count == 345


def test_quiet_prints_nothing(small_dir, tmp_path):
    result = convert(small_dir, '-o', tmp_path / 'q.mcap', '--quiet')
    assert result.returncode == 0 and result.stdout == '' and result.stderr == ''


def test_options_reach_the_file(small_dir, tmp_path):
    out = tmp_path / 'opts.mcap'
    result = convert(small_dir, '-o', out, '--views', '0,2', '--start-frame', '3',
                     '--end-frame', '6', '--compression', 'lz4', '--stamp-origin', '1000.5',
                     '--orientations', 'aligned', '--up-axis', 'y_up', '--quiet')
    assert result.returncode == 0, result.stderr
    with open(out, 'rb') as stream:
        reader = make_reader(stream)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        times = sorted({m.log_time for _, _, m in reader.iter_messages()})
        metadata = {r.name: r.metadata for r in reader.iter_metadata()}
    assert '/mpi08/cam01/silhouette' not in topics and '/mpi08/cam02/silhouette' in topics
    # The stamp rule: frame f is origin + f / fps, whatever the first converted frame.
    assert times == [1_000_500_000_000 + k * 25_000_000 for k in range(3, 7)]
    assert metadata['mpi08']['orientations'] == 'aligned'
    assert metadata['mpi08']['up_axis'] == 'y_up'


def test_progress_bar_on_a_terminal(small_dir, tmp_path):
    code, text, _ = run_on_a_terminal([MPI08, 'convert', str(small_dir), '-o',
                                       str(tmp_path / 'tty.mcap')], timeout=60)
    assert code == 0
    assert '24/24' in text and 'frame/s' in text, text


@pytest.mark.parametrize('args, code', [
    (['--start-frame', '30'], 1),
    (['--end-frame', '2', '--start-frame', '5'], 1),
    (['--views', '7'], 1),
    (['--compression', 'bzip2'], 2),
    (['--views', 'x'], 2),
])
def test_bad_options(small_dir, tmp_path, args, code):
    out = tmp_path / 'bad.mcap'
    result = convert(small_dir, '-o', out, *args)
    assert result.returncode == code, result.stderr
    assert 'Traceback' not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_invalid_take_exits_1_and_writes_nothing(small_dir, copy_take, tmp_path):
    root = copy_take(small_dir)
    (root / 'InputFiles' / 'ProjectionMatrices' / 'proj02.dat').write_text('P\n1 2 3 4\n')
    out = tmp_path / 'out' / 'x.mcap'
    out.parent.mkdir()
    result = convert(root, '-o', out)
    assert result.returncode == 1
    assert result.stderr.startswith('error: ') and 'proj02.dat' in result.stderr
    assert 'Traceback' not in result.stderr
    assert list(out.parent.iterdir()) == []
