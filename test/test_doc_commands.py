"""Every command the docs show runs: each ``mpi08 ...`` line of a ```sh block of README.md
and docs/*.md, and each ```python block of README.md, against a small database laid out
like MPI08 (``/data/MPI08`` in the text is replaced by its root).

A page's commands run in order, each with ``bash -o pipefail -c``, in a fresh working
directory per page (so ``mpi08 convert ... -o x.mcap`` and a later command reading
``x.mcap`` work), with the virtualenv's ``bin`` first on the PATH and a ROS domain id of
the test's own. Each must exit 0 within 180 s and print no traceback. A line ending in
``# not runnable here: <reason>`` is not run (the reason is required); lines that do not
start with ``mpi08 `` (``ros2 ...``, ``rviz2 ...``, ``make ...``) are never run. The
working directory holds a copy of the repository's ``config/``, so a command written for
the repository's root (``--params-file config/playback.yaml``) runs as it would there.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from databases import build_database

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PAGES = [REPO / 'README.md'] + sorted((REPO / 'docs').glob('*.md'))
#: The database path the docs use, replaced by the test database's root.
DATABASE = '/data/MPI08'
TAKES = [('ab', 'walk', '01'), ('br', 'jump', '01')]
FRAMES = 24  # 0.6 s at 40 fps: a playback ends by itself in a few seconds
TIMEOUT_S = 180
#: The fewest runnable ``mpi08`` lines the docs may hold, so that the test cannot pass by
#: finding none.
MIN_COMMANDS = 15
NOT_RUNNABLE = re.compile(r'#\s*not runnable here:(?P<reason>.*)$')
FENCE = re.compile(r'^```(?P<language>\S*)\s*$')


@dataclass(frozen=True)
class Command:
    """One line of a ```sh block that starts with ``mpi08 ``."""

    page: Path
    line: int  # 1-based line number in the page
    text: str
    not_runnable: str | None  # the reason, when the line says it is not runnable here

    @property
    def where(self) -> str:
        return f'{self.page.relative_to(REPO)}:{self.line}'


def blocks(page: Path, language: str) -> list[tuple[int, list[str]]]:
    """The fenced blocks of ``language``: (line number of the first line inside, lines)."""
    found: list[tuple[int, list[str]]] = []
    current: list[str] | None = None
    start = 0
    for number, line in enumerate(page.read_text().splitlines(), 1):
        match = FENCE.match(line.strip())
        if current is None:
            if match and match['language']:
                current, start, kind = [], number + 1, match['language']
        elif match and not match['language']:
            if kind == language:
                found.append((start, current))
            current = None
        else:
            current.append(line)
    assert current is None, f'{page.relative_to(REPO)}: a fenced block is not closed'
    return found


def commands(page: Path) -> list[Command]:
    """The ``mpi08`` lines of the page's ```sh blocks, in order."""
    found = []
    for start, lines in blocks(page, 'sh'):
        for offset, line in enumerate(lines):
            text = line.strip()
            if not text.startswith('mpi08 '):
                continue
            match = NOT_RUNNABLE.search(text)
            reason = match['reason'].strip() if match else None
            found.append(Command(page, start + offset, text, reason))
    return found


def all_commands() -> list[Command]:
    return [command for page in PAGES for command in commands(page)]


def test_the_docs_show_enough_runnable_commands_and_say_why_the_others_are_not():
    found = all_commands()
    runnable = [c for c in found if c.not_runnable is None]
    assert len(runnable) >= MIN_COMMANDS, [c.where for c in runnable]
    for command in found:
        assert command.not_runnable != '', f'{command.where}: say why it is not runnable here'
    for page in PAGES:  # one command a line: a continuation would be run in pieces
        for start, lines in blocks(page, 'sh'):
            for offset, line in enumerate(lines):
                assert not line.rstrip().endswith('\\'), \
                    f'{page.relative_to(REPO)}:{start + offset}: continuation line'


@pytest.fixture(scope='module')
def database(tmp_path_factory) -> Path:
    """A small database laid out like MPI08: two takes of 4 views, 24 frames."""
    sources = tmp_path_factory.mktemp('doc_sources')
    root = tmp_path_factory.mktemp('doc_database') / 'MPI08'
    return build_database(root, sources, TAKES, frames=FRAMES)


def run(argv: list[str], cwd: Path, env: dict[str, str]) -> tuple[int | str, str]:
    """Run ``argv`` in a process group of its own; (exit code or 'timeout', output)."""
    process = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    try:
        output, _ = process.communicate(timeout=TIMEOUT_S)
        return process.returncode, output
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)  # the command's children too (a node)
        output, _ = process.communicate()
        return 'timeout', output


def failure(where: str, text: str, code: int | str, output: str) -> str | None:
    if code == 0 and 'Traceback' not in output:
        return None
    return f'{where}: {text}\n  exit {code}\n  ' + '\n  '.join(output[-3000:].splitlines())


@pytest.fixture
def page_env(ros_env, tmp_path) -> dict[str, str]:
    env = dict(ros_env)
    env['PATH'] = str(BIN) + os.pathsep + env.get('PATH', '')
    env['XDG_CACHE_HOME'] = str(tmp_path / 'cache')  # the built-in demo take goes here
    env.pop('PYTHONPATH', None)
    return env


@pytest.mark.slow
@pytest.mark.ros
def _runnable(page: Path) -> bool:
    return any(c.not_runnable is None for c in commands(page)) or (
        page.name == 'README.md' and bool(blocks(page, 'python')))


#: The pages that show something to run (the others hold no command of ours).
RUNNABLE_PAGES = [page for page in PAGES if _runnable(page)]


@pytest.mark.parametrize('page', RUNNABLE_PAGES,
                         ids=[str(p.relative_to(REPO)) for p in RUNNABLE_PAGES])
def test_the_commands_of_a_page_run(page, database, page_env, tmp_path):
    work = tmp_path / 'work'
    work.mkdir()
    shutil.copytree(REPO / 'config', work / 'config')
    failures = []
    ran = 0
    for command in commands(page):
        if command.not_runnable is not None:
            continue
        text = command.text.replace(DATABASE, str(database))
        code, output = run(['bash', '-o', 'pipefail', '-c', text], work, page_env)
        ran += 1
        problem = failure(command.where, command.text, code, output)
        if problem:
            failures.append(problem)
    scripts = blocks(page, 'python') if page.name == 'README.md' else []
    for start, lines in scripts:
        script = work / f'block_{start}.py'
        script.write_text('\n'.join(lines).replace(DATABASE, str(database)) + '\n')
        code, output = run([sys.executable, str(script)], work, page_env)
        ran += 1
        problem = failure(f'{page.relative_to(REPO)}:{start}', '```python block', code, output)
        if problem:
            failures.append(problem)
    assert ran and not failures, '\n'.join(failures)
