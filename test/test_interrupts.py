"""Stopping any command at any moment: SIGINT or SIGTERM, from the first instant to the last.

Every command that writes is interrupted at evenly spaced moments of one run -- from the
moment its signal handlers are installed (during the start-up imports) to the end of the
work -- several runs at once (a parallel load on top of the suite's own), alternating
SIGINT and SIGTERM. Each run must end in one of two ways: stopped (exit 130 for SIGINT,
143 for SIGTERM, exactly ``error: interrupted`` on stderr, nothing left of the output), or,
for a signal that came once the output was in place, finished (exit 0, a complete file).
The node's recording is different by design: it is finalised, never removed (exit 0).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.reader import make_reader

from mpi08_ros.demo.synthetic import small_options, write_demo_take

from databases import build_database

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
MOMENTS = 20
AT_ONCE = 4
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: A hung command, not a slow one: far beyond any run here.
HUNG_S = 120


def handlers_installed(pid: int) -> bool:
    """Whether the process catches SIGTERM (Python alone does not: our handlers do)."""
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    except FileNotFoundError:
        pass
    return False


def has_partial(directory: Path) -> bool:
    """Whether an output is being written in ``directory`` (a ``*.partial`` is there)."""
    try:
        return any(p.name.endswith('.partial') for p in directory.iterdir())
    except FileNotFoundError:
        return False


@dataclass
class Run:
    code: int
    stdout: str
    stderr: str
    signalled: bool  # the signal was sent (the process had not ended before the moment)
    partial_existed: bool  # the output's .partial existed when the signal was sent
    begun: float | None = None  # a timing run: seconds until its .partial appeared


def run(command: list[str], moment: float | None, signum: int, *, watch: Path | None = None,
        after_partial: bool = False, env: dict | None = None) -> tuple[Run, float]:
    """Run ``command``; ``moment`` seconds after its handlers are in place (or, with
    ``after_partial``, after its output's ``.partial`` appeared), send ``signum``
    (``moment`` None: no signal). ``watch``: the output's directory, where a ``*.partial``
    shows the output being written. Returns the run and the seconds from the handlers to
    its end."""
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env)
    deadline = time.monotonic() + HUNG_S
    while not handlers_installed(process.pid) and process.poll() is None:
        assert time.monotonic() < deadline, 'no signal handlers installed'
        time.sleep(0.0005)
    began = time.monotonic()
    signalled = existed = False
    begun = None
    if moment is None and watch is not None:  # a timing run: when is the output begun?
        while process.poll() is None and not has_partial(watch):
            time.sleep(0.0005)
        begun = time.monotonic() - began
    if moment is not None:
        start = began
        if after_partial and watch is not None:
            while process.poll() is None and not has_partial(watch):
                time.sleep(0.0005)
            start = time.monotonic()
        while time.monotonic() < start + moment and process.poll() is None:
            time.sleep(0.0005)
        existed = watch is not None and has_partial(watch)
        if process.poll() is None:
            process.send_signal(signum)
            signalled = True
    try:
        stdout, stderr = process.communicate(timeout=HUNG_S)
    except subprocess.TimeoutExpired:
        process.kill()
        stdout, stderr = process.communicate()
        pytest.fail(f'{command[0]} hung after the signal: {stderr}')
    return Run(process.returncode, stdout, stderr, signalled, existed, begun), \
        time.monotonic() - began


@dataclass
class Job:
    command: list[str]
    output: Path
    env: dict | None = None


def interrupted_at_every_moment(job_for, check, moments: int = MOMENTS, *,
                                removes_output: bool = True) -> list[Run]:
    """One uninterrupted run to time the command, then ``moments`` runs interrupted at
    evenly spaced moments of that time, ``AT_ONCE`` at a time. ``job_for(k)`` gives the
    k-th run (k < 0: the timing runs); ``check(k, run, output)`` judges one run."""
    def timed(k: int) -> tuple[float, float]:
        job = job_for(k)
        result, seconds = run(job.command, None, signal.SIGINT, watch=job.output.parent,
                              env=job.env)
        assert result.code == 0, result.stderr
        check(k, result, job.output)
        return seconds, min(seconds, result.begun or seconds)

    # Timed as the interrupted runs will run: AT_ONCE at a time.
    with ThreadPoolExecutor(AT_ONCE) as pool:
        timings = list(pool.map(timed, range(-AT_ONCE, 0)))
    seconds = max(total for total, _ in timings)
    begun = min(start for _, start in timings)
    # Half the moments before the output is begun (imports, opening the take), evenly
    # spaced from the handlers on; half while it is written and finished, evenly spaced
    # from the moment the output's .partial appears.
    half = moments // 2
    at = [begun * k / half for k in range(half)] + [
        (seconds - begun) * k / (moments - half) for k in range(moments - half)]

    def one(k: int) -> Run:
        job = job_for(k)
        result, _ = run(job.command, at[k], SIGNALS[k % 2], watch=job.output.parent,
                        after_partial=k >= half, env=job.env)
        check(k, result, job.output)
        return result

    with ThreadPoolExecutor(AT_ONCE) as pool:
        runs = list(pool.map(one, range(moments)))
    # The moments span the work: the first lands during the start-up imports, and some
    # land while the output is being written.
    assert runs[0].signalled
    if removes_output:
        assert runs[0].code in (130, 143)
        assert any(r.partial_existed and r.code in (130, 143) for r in runs), \
            (seconds, [(r.code, r.partial_existed) for r in runs])
    return runs


def expect_stopped_or_finished(k: int, result: Run, leftovers: list[Path], finished) -> None:
    """A stopped run left nothing; a finished one (a signal after the end) is complete."""
    signum = SIGNALS[k % 2]
    assert 'Traceback' not in result.stderr, result.stderr
    if result.code in (130, 143):
        assert result.signalled and result.code == 128 + signum, (k, result)
        assert result.stderr == 'error: interrupted\n', (k, result.stderr)
        assert leftovers == [], (k, leftovers)
    else:
        assert result.code == 0, (k, result)
        finished()


@pytest.fixture(scope='module')
def long_take(tmp_path_factory):
    return write_demo_take(tmp_path_factory.mktemp('long'), small_options(
        frames=400, width=320, height=240))


def readable_mcap(path: Path) -> dict[str, int]:
    """Messages per topic of a complete MCAP file (it has a summary)."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        channels = summary.channels
        counts = summary.statistics.channel_message_counts
        return {channel.topic: counts.get(channel.id, 0) for channel in channels.values()}


@pytest.mark.slow
def test_convert_stops_cleanly_at_any_moment(long_take, tmp_path):
    def job_for(k: int) -> Job:
        out = tmp_path / f'run{k}' / 'take.mcap'
        out.parent.mkdir()
        return Job([MPI08, 'convert', str(long_take), '-o', str(out), '--quiet'], out)

    def check(k: int, result: Run, out: Path) -> None:
        def finished() -> None:
            assert readable_mcap(out)['/mpi08/imu/left_shin'] == 400
            assert sorted(p.name for p in out.parent.iterdir()) == ['take.mcap']
        expect_stopped_or_finished(k, result, list(out.parent.iterdir()), finished)

    interrupted_at_every_moment(job_for, check)


@pytest.mark.slow
def test_convert_all_stops_every_worker_at_any_moment(tmp_path):
    takes = [('ab', 'walk', '01'), ('br', 'jump', '01'), ('hb', 'run', '03')]
    root = build_database(tmp_path / 'MPI08', tmp_path / 'sources', takes, frames=60,
                          width=320, height=240, write_dat=False)

    def job_for(k: int) -> Job:
        out = tmp_path / f'run{k}'
        return Job([MPI08, 'convert', str(root), '--all', '-o', str(out), '-j', '2'],
                   out / 'ab_walk_01.mcap')

    def check(k: int, result: Run, marker: Path) -> None:
        out = marker.parent
        left = sorted(out.iterdir()) if out.exists() else []
        assert not [p for p in left if p.name.endswith('.partial')], (k, left)
        # Takes finished before the stop stay, complete; nothing else is there.
        for path in left:
            assert readable_mcap(path)['/mpi08/imu/left_shin'] == 60, path
        if result.code in (130, 143):
            assert result.code == 128 + SIGNALS[k % 2] and result.signalled, (k, result)
            assert result.stderr == 'error: interrupted\n', (k, result.stderr)
        else:
            assert result.code == 0 and len(left) == 3, (k, result, left)
        assert 'Traceback' not in result.stderr

    interrupted_at_every_moment(job_for, check, moments=10)


@pytest.mark.slow
def test_preview_stops_cleanly_at_any_moment(long_take, tmp_path):
    def job_for(k: int) -> Job:
        out = tmp_path / f'run{k}' / 'preview.png'
        out.parent.mkdir()
        return Job([MPI08, 'preview', str(long_take), '-o', str(out), '--quiet'], out)

    def check(k: int, result: Run, out: Path) -> None:
        def finished() -> None:
            assert out.read_bytes().startswith(b'\x89PNG')
            assert [p.name for p in out.parent.iterdir()] == ['preview.png']
        expect_stopped_or_finished(k, result, list(out.parent.iterdir()), finished)

    interrupted_at_every_moment(job_for, check, moments=10)


@pytest.mark.slow
def test_make_demo_take_stops_cleanly_at_any_moment(tmp_path):
    def job_for(k: int) -> Job:
        parent = tmp_path / f'run{k}'
        parent.mkdir()
        out = parent / 'take'
        return Job([MPI08, 'make_demo_take', str(out), '--frames', '40', '--size', '320',
                    '240'], out)

    def check(k: int, result: Run, out: Path) -> None:
        def finished() -> None:
            assert [p.name for p in out.parent.iterdir()] == ['take']
            assert len(list((out / 'Silhouettes').glob('*.mat'))) == 4
        expect_stopped_or_finished(k, result, list(out.parent.iterdir()), finished)

    interrupted_at_every_moment(job_for, check, moments=10)


@pytest.mark.ros
@pytest.mark.slow
def test_a_recording_is_finalised_whenever_the_node_is_stopped(take_dir, tmp_path, ros_env):
    """The node's recording keeps what was published: exit 0 and a complete, readable
    MCAP whose every per-frame topic holds the same frames, 0..k-1, in order."""
    from domains import next_domain_id

    def job_for(k: int) -> Job:
        out = tmp_path / f'run{k}' / 'live.mcap'
        out.parent.mkdir()
        return Job([MPI08, 'playback', '--ros-args', '-p', f'take_dir:={take_dir}', '-p',
                    f'record:={out}'], out, dict(ros_env, ROS_DOMAIN_ID=str(next_domain_id())))

    def check(k: int, result: Run, out: Path) -> None:
        assert result.code == 0, (k, result.stderr)
        assert 'Traceback' not in result.stderr, result.stderr
        names = sorted(p.name for p in out.parent.iterdir())
        assert names in ([], ['live.mcap']), (k, names)
        if not names:  # stopped before the recording was opened
            return
        counts = readable_mcap(out)
        per_frame = {n for topic, n in counts.items()
                     if '/imu/' in topic or topic.endswith(('/camera_info', '/silhouette'))}
        assert len(per_frame) == 1, counts  # whole frames only
        frames = per_frame.pop()
        stamps = imu_stamps(out)
        assert len(stamps) == frames
        assert all(b - a == 25_000_000 for a, b in zip(stamps, stamps[1:]))  # 0..k-1, in order
        if k < 0:
            assert frames == 40

    interrupted_at_every_moment(job_for, check, moments=10, removes_output=False)


def imu_stamps(path: Path) -> list[int]:
    from mcap_ros2.decoder import DecoderFactory

    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                for _, _, _, m in reader.iter_decoded_messages(topics=['/mpi08/imu/left_shin'])]


# --- a closed stdout is the end of the reader, not an error ----------------------------------

def with_stdout_closed(command: list[str]) -> subprocess.CompletedProcess:
    """Run ``command`` with a stdout pipe whose reader has gone before it writes (as
    ``| head`` ends early)."""
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    assert process.stdout is not None
    process.stdout.close()
    stderr = process.stderr.read() if process.stderr else ''
    return subprocess.CompletedProcess(command, process.wait(HUNG_S), '', stderr)


@pytest.fixture(scope='module')
def database(tmp_path_factory):
    base = tmp_path_factory.mktemp('db')
    return build_database(base / 'MPI08', base / 'sources',
                          [('ab', 'walk', '01'), ('br', 'jump', '01')], frames=8,
                          write_dat=False)


@pytest.mark.parametrize('args', [
    ['info', '{take}', '--json'], ['info', '{db}'], ['info', '{db}', '--json'],
    ['info', '--help'], ['convert', '--help'], ['playback', '--help'],
    ['convert', '{take}', '-o', '{out}'], ['convert', '{db}', '--all', '-o', '{outdir}'],
], ids=lambda args: ' '.join(args))
def test_a_closed_stdout_ends_quietly(args, long_take, database, tmp_path):
    values = {'take': long_take, 'db': database, 'out': tmp_path / 'x.mcap',
              'outdir': tmp_path / 'all'}
    command = [MPI08, args[0]] + [a.format(**values) for a in args[1:]]
    result = with_stdout_closed(command)
    assert result.returncode in (0, 141), result.stderr
    assert 'Traceback' not in result.stderr and 'Exception' not in result.stderr, result.stderr
    if args[0] == 'convert' and '--help' not in args:  # the work was still done
        outputs = [values['out']] if '--all' not in args else sorted(
            values['outdir'].iterdir())
        assert outputs and all(readable_mcap(p) for p in outputs)


def test_info_json_is_whole_when_the_reader_stays(long_take):
    # The guard only drops writes once the reader has gone.
    result = subprocess.run([MPI08, 'info', str(long_take), '--json'], capture_output=True,
                            text=True, timeout=HUNG_S)
    assert result.returncode == 0 and json.loads(result.stdout)['takes']
    assert os.path.exists(long_take)
