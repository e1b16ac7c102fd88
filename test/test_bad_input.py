"""Hostile and broken input: one clear line naming the file, exit 1, nothing left behind.

Each case of the corpus (test/bad_inputs.py) runs ``info`` and ``convert`` as
a user would, in a child process whose peak memory and run time are measured.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bad_inputs import CASES, Case

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
MAX_RSS_MB = 1024
MAX_SECONDS = 30


def run(args: list[str], cwd: Path, env=None) -> tuple[int, str, str, int, float]:
    """(exit code, stdout, stderr, peak RSS MB, seconds) of a child process."""
    import tempfile

    began = time.monotonic()
    with tempfile.TemporaryFile('w+') as out, tempfile.TemporaryFile('w+') as err:
        process = subprocess.Popen(args, cwd=cwd, stdout=out, stderr=err, text=True, env=env)
        while True:
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - began > MAX_SECONDS:
                process.kill()
                os.wait4(process.pid, 0)
                raise AssertionError(f'{args[0]} did not finish within {MAX_SECONDS} s')
            time.sleep(0.01)
        process.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return (process.returncode, out.read(), err.read(), usage.ru_maxrss // 1024,
                time.monotonic() - began)


@pytest.fixture
def broken(small_dir, tmp_path):
    def build(case: Case) -> Path:
        root = tmp_path / 'take'
        shutil.copytree(small_dir, root, symlinks=True)
        case.make(root)
        return root
    return build


def test_the_corpus_is_large_enough():
    assert len(CASES) >= 25
    assert len({case.name for case in CASES}) == len(CASES)


@pytest.mark.parametrize('case', CASES, ids=[case.name for case in CASES])
def test_info_and_convert_report_the_problem(case, broken, tmp_path):
    root = broken(case)
    out_dir = tmp_path / 'out'
    out_dir.mkdir()
    out = out_dir / 'take.mcap'
    for args in ([MPI08, 'info', str(root)], [MPI08, 'convert', str(root), '-o', str(out)]):
        code, stdout, stderr, peak, seconds = run(args, tmp_path)
        assert 'Traceback' not in stderr, stderr
        assert re.search(case.names, stderr), (case.name, stderr)
        assert peak < MAX_RSS_MB, f'{case.name}: peak RSS {peak} MB'
        assert seconds < MAX_SECONDS
        if case.error:
            assert code == 1, (case.name, args[0], stderr)
            assert stderr.count('error: ') == 1 and stderr.rstrip().splitlines()[-1].startswith(
                'error: ')
        else:
            assert code == 0, (case.name, args[0], stderr)
            assert 'warning: ' in stderr
    if case.error:
        assert list(out_dir.iterdir()) == []  # no output, no temporary file
    else:
        assert sorted(p.name for p in out_dir.iterdir()) == ['take.mcap']


PLAYBACK_CASES = [case for case in CASES if case.name in (
    'truncated_mesh', 'sensor_nan', 'corrupt_mat', 'no_view_with_both', 'symlink_loop')]


@pytest.mark.ros
@pytest.mark.parametrize('case', PLAYBACK_CASES, ids=[case.name for case in PLAYBACK_CASES])
def test_playback_refuses_a_broken_take(case, broken, tmp_path, ros_env):
    root = broken(case)
    code, stdout, stderr, peak, _ = run([MPI08, 'playback', '--ros-args', '-p',
                                         f'take_dir:={root}'], tmp_path, env=ros_env)
    assert code == 1
    assert re.search(case.names, stdout + stderr), stdout + stderr
    assert 'Traceback' not in stdout + stderr
