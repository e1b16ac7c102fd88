"""Output paths: every command refuses to overwrite a file of the take, and every OS
problem with an output is one line naming the path, exit 1, nothing left behind."""

from __future__ import annotations

import errno
import subprocess
import sys
from pathlib import Path

import pytest

from mpi08_ros import outputs
from mpi08_ros.cli import convert
from mpi08_ros.errors import OutputError

BIN = Path(sys.executable).parent


def run(*args, timeout=120):
    return subprocess.run([str(x) for x in args], capture_output=True, text=True,
                          timeout=timeout)


def one_error_line(result) -> str:
    lines = result.stderr.strip().splitlines()
    assert 'Traceback' not in result.stderr, result.stderr
    assert lines and lines[-1].startswith('error: '), result.stderr
    assert sum(line.startswith('error: ') for line in lines) == 1
    return lines[-1]


@pytest.mark.parametrize('victim', ['InputFiles/MeshModel.dat',
                                    'Silhouettes/MPI_demo_walk_01_40_01.mat',
                                    'Silhouettes/MPI_demo_walk_01_40_01.dat',
                                    'PriorFiles/SensorOrisTa_demo_walk_01.dat'])
def test_convert_refuses_to_overwrite_a_file_of_the_take(small_dir, copy_take, tmp_path,
                                                         victim):
    root = copy_take(small_dir)
    target = root / victim
    before = target.read_bytes()
    link = tmp_path / 'link.mcap'
    link.symlink_to(target)
    hard = tmp_path / 'hard.mcap'
    hard.hardlink_to(target)
    for out in (target, link, hard):
        result = run(BIN / 'mpi08', 'convert', root, '-o', out)
        assert result.returncode == 1
        line = one_error_line(result)
        assert f'refusing to write {out}' in line and str(target) in line, line
    assert target.read_bytes() == before
    assert not list(root.rglob('*.partial'))


def test_convert_reports_output_os_problems_in_one_line(small_dir, tmp_path):
    (tmp_path / 'a_dir').mkdir()
    cases = {tmp_path / 'missing' / 'x.mcap': 'the directory',
             tmp_path / 'a_dir': 'it is a directory'}
    for out, words in cases.items():
        result = run(BIN / 'mpi08', 'convert', small_dir, '-o', out)
        assert result.returncode == 1
        line = one_error_line(result)
        assert f'cannot write {out}: ' in line and words in line, line


def test_a_read_only_directory_is_one_line_naming_the_path(tmp_path, monkeypatch):
    out = tmp_path / 'x.mcap'

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, 'Permission denied')
    monkeypatch.setattr('builtins.open', refuse)
    with pytest.raises(OutputError) as caught:
        outputs.open_partial(out)
    assert str(caught.value) == (f'cannot write {out}: Permission denied (no permission to '
                                 f'write there, or a read-only file system)')


def test_atomic_output_leaves_nothing_on_failure(tmp_path):
    out = tmp_path / 'picture.png'
    with pytest.raises(RuntimeError):
        with outputs.atomic_output(out) as partial:
            partial.write_bytes(b'half')
            raise RuntimeError('stop')
    assert list(tmp_path.iterdir()) == []
    with outputs.atomic_output(out) as partial:
        partial.write_bytes(b'whole')
    assert out.read_bytes() == b'whole' and list(tmp_path.iterdir()) == [out]


def test_a_bug_keeps_its_traceback(small_dir, tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError('a bug, not a bad input')
    monkeypatch.setattr('mpi08_ros.recording.convert.convert_take', broken)
    with pytest.raises(ZeroDivisionError):
        convert.main([str(small_dir), '-o', str(tmp_path / 'x.mcap'), '--quiet'])


def test_make_demo_take_usage_errors_exit_2(tmp_path):
    for args in (['--frames', '0'], ['--views', ''], ['--size', '8', '8'],
                 ['--rle-layout', 'Z']):
        result = run(BIN / 'mpi08', 'make_demo_take', tmp_path / 'd', *args)
        assert result.returncode == 2 and 'usage:' in result.stderr, (args, result.stderr)
    assert not (tmp_path / 'd').exists()


def test_make_demo_take_never_overwrites_a_real_take(small_dir, copy_take, tmp_path):
    root = copy_take(small_dir)
    before = {p: p.read_bytes() for p in root.rglob('*') if p.is_file()}
    result = run(BIN / 'mpi08', 'make_demo_take', root, '--frames', '2', '--size', '32', '32')
    assert result.returncode == 1
    assert 'refusing to write the demo take into' in one_error_line(result)
    assert {p: p.read_bytes() for p in root.rglob('*') if p.is_file()} == before
    demo = tmp_path / 'new' / 'deep' / 'demo'
    for _ in range(2):  # a missing parent is created; a demo take of its own is replaced
        result = run(BIN / 'mpi08', 'make_demo_take', demo, '--frames', '2', '--size', '32', '32')
        assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in demo.parent.iterdir()) == ['demo']
    file = tmp_path / 'file'
    file.write_text('x')
    result = run(BIN / 'mpi08', 'make_demo_take', file, '--frames', '2', '--size', '32', '32')
    assert result.returncode == 1 and 'not a directory' in one_error_line(result)
