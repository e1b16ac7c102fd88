"""Live playback measurements shared by ``make bench`` (sections 3 and 4) and ``make soak``.

:func:`play` runs the ``playback`` node as a process (and optionally one
``bench/subscriber.py`` process), samples the node's CPU time per thread and its
RSS from ``/proc`` while it plays, and returns the node's own timing summary,
what the subscriber received and those samples. Linux only (``/proc``).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
SUMMARY = re.compile(r'played (\d+) frames: ([\d.]+) fps achieved .*lateness p50 ([\d.]+) ms, '
                     r'p99 ([\d.]+) ms, max ([\d.]+) ms')
#: A looping node's line per pass, after the log's wall-clock stamp.
PASS = re.compile(r'\[(\d+\.\d+)\] \[[^]]*\]: pass (\d+): (\d+) frames, ([\d.]+) fps, '
                  r'lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms')
#: The node's last line: thread CPU per frame by phase.
CPU_LINE = re.compile(r'CPU per frame: (.*?) \(')
_TICK = os.sysconf('SC_CLK_TCK')
_PAGE = os.sysconf('SC_PAGE_SIZE')
#: How the node's threads are grouped in the CPU breakdown (by OS thread name).
THREAD_GROUPS = (('mpi08-playback', 'playback (decode, serialise, publish)'),
                 ('mpi08-record', 'record (MCAP pack, compress, write)'),
                 ('mpi08-executor', 'executor (services, parameters)'),
                 ('dds.', 'Fast DDS threads (receive, events, discovery)'))


def ros_env(domain: int | None = None) -> dict:
    """The environment of a private, local-only DDS domain (and no Fast DDS shared-memory
    file of a dead process left to hang it: test/shm.py)."""
    sys.path.insert(0, str(ROOT / 'test'))
    from shm import clean_stale_fastdds_files

    clean_stale_fastdds_files()
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain if domain is not None else os.getpid() % 80 + 10)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    return env


def thread_times(pid: int) -> dict[int, tuple[str, float]]:
    """tid -> (OS thread name, CPU seconds) of every thread of ``pid``."""
    out: dict[int, tuple[str, float]] = {}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return out
    for tid in tids:
        try:
            stat = Path(f'/proc/{pid}/task/{tid}/stat').read_text()
        except OSError:
            continue
        name = stat[stat.index('(') + 1:stat.rindex(')')]
        fields = stat[stat.rindex(')') + 2:].split()
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / _TICK)
    return out


def rss_mb(pid: int) -> float:
    """Resident set size of ``pid`` in MB (anonymous + file + shared memory)."""
    try:
        return int(Path(f'/proc/{pid}/statm').read_text().split()[1]) * _PAGE / 1e6
    except OSError:
        return 0.0


def group_of(name: str, tid: int, pid: int) -> str:
    if tid == pid:
        return 'main'
    for prefix, label in THREAD_GROUPS:
        if name.startswith(prefix):
            return label
    return 'other threads'


@dataclass
class Sample:
    """One look at the node: wall time (time.time()), RSS and per-thread CPU."""

    time: float
    rss_mb: float
    threads: dict[int, tuple[str, float]]

    @property
    def cpu(self) -> float:
        return sum(seconds for _, seconds in self.threads.values())


@dataclass
class Run:
    """What one playback showed."""

    log: str
    summary: dict
    passes: list[dict] = field(default_factory=list)
    samples: list[Sample] = field(default_factory=list)
    subscriber: dict | None = None
    rss_peak_mb: float = 0.0
    window: tuple[float, float] | None = None
    subscriber_samples: list[tuple[float, float]] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.summary['fps']

    @property
    def p99(self) -> float:
        return self.summary['p99']

    @property
    def lost(self) -> int | None:
        if self.subscriber is None:
            return None
        return sum(self.subscriber['lost'].values())

    def _inside(self) -> list[Sample]:
        if self.window is None:
            return self.samples
        first, last = self.window
        return [s for s in self.samples if first <= s.time <= last]

    def cpu_percent(self) -> float:
        """The node's CPU (all threads) in % of one core while frames flowed."""
        return sum(self.cpu_by_thread().values()) if len(self._inside()) >= 2 else float('nan')

    def cpu_by_thread(self) -> dict[str, float]:
        """% of one core per thread group while frames flowed (a thread that ended
        inside the window counts up to its last sample)."""
        inside = self._inside()
        if len(inside) < 2:
            return {}
        seconds = inside[-1].time - inside[0].time
        start = inside[0].threads
        last: dict[int, tuple[str, float]] = {}
        for sample in inside:
            last.update(sample.threads)
        out: dict[str, float] = defaultdict(float)
        pid = self.summary.get('pid', 0)
        for tid, (name, cpu) in last.items():
            out[group_of(name, tid, pid)] += 100 * (cpu - start.get(tid, (name, 0.0))[1]) / seconds
        return dict(sorted(out.items(), key=lambda item: -item[1]))

    def subscriber_cpu_percent(self) -> float:
        """The subscriber process's CPU in % of one core while frames flowed."""
        inside = [(t, c) for t, c in self.subscriber_samples
                  if self.window is None or self.window[0] <= t <= self.window[1]]
        if len(inside) < 2:
            return float('nan')
        return 100 * (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])

    def sub_fps(self) -> float:
        arrivals = (self.subscriber or {}).get('arrivals', [])
        if len(arrivals) < 3:
            return 0.0
        return (len(arrivals) - 1) / (arrivals[-1] - arrivals[0])


class Subscriber:
    """``bench/subscriber.py`` as a process; ``subscriptions`` it holds once ready."""

    def __init__(self, env: dict, take_dir: Path, expected: int, topics: list[str],
                 slow: float = 0.0, options: tuple[str, ...] = (),
                 prefix: tuple[str, ...] = ()) -> None:
        args = [*prefix, sys.executable, str(ROOT / 'bench' / 'subscriber.py'), str(take_dir),
                str(expected), *topics, *options]
        if slow:
            args += ['--slow', str(slow), '--depth', '20']  # bounds the subscriber's memory
        self.process = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, env=env, text=True)
        assert self.process.stdin and self.process.stdout and self.process.stderr
        self._stdin, self._stdout, self._stderr = (self.process.stdin, self.process.stdout,
                                                   self.process.stderr)
        # Fast DDS logs its errors on stdout (e.g. a shared-memory port a killed process left
        # locked: it then uses another); they are not the subscriber's lines.
        logged = []
        line = self._stdout.readline()
        while line and not line.startswith('{'):
            logged.append(line)
            line = self._stdout.readline()
        if not line:
            self.kill()
            raise RuntimeError(f'subscriber failed: {"".join(logged)}{self._stderr.read()}')
        self.subscriptions = json.loads(line)['subscriptions']
        self.first = threading.Event()  # its first message arrived
        self._lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self._stdout:
            if line.startswith('{"first"'):
                self.first.set()
            else:
                self._lines.append(line)

    def report(self, played: int | None = None, timeout: float = 120) -> dict:
        """Its report; ``played``: the frames to wait for (a looping node)."""
        if played is not None:
            self._stdin.write(f'{played}\n')
            self._stdin.flush()
        self.process.wait(timeout)
        self._reader.join(10)
        lines = [line for line in self._lines if line.startswith('{')]
        if self.process.returncode != 0 or not lines:
            raise RuntimeError(f'subscriber failed: {self._stderr.read()}')
        return json.loads(lines[-1])

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)


def play(take_dir: Path, *, rate: float = 1.0, end_frame: int = -1, loop: bool = False,
         duration: float | None = None, record: Path | None = None,
         topics: list[str] | None = None, slow: float = 0.0, freeze_subscriber: bool = False,
         stall: tuple[float, float] | None = None, stall_once: tuple[float, float] | None = None,
         params: dict | None = None, sample_period: float = 0.1,
         on_sample=None, env: dict | None = None,
         subscriber_options: tuple[str, ...] = ()) -> Run:
    """Play ``take_dir`` in a ``playback`` process and measure it.

    Args:
        rate, end_frame, loop, record: node parameters.
        duration: stop the node with SIGINT after this many seconds of playback.
        topics: subscriber topic substrings ([] = every per-frame topic; None = no
            subscriber process).
        slow: the subscriber's sleep per callback (seconds).
        freeze_subscriber: SIGSTOP the subscriber once playback runs (it stays matched
            and acknowledges nothing: the publisher's history takes the backlog).
        stall: (every, for) seconds: SIGSTOP the subscriber for ``for`` seconds every
            ``every`` seconds (a subscriber starved by other processes).
        stall_once: (at, for) seconds: SIGSTOP the subscriber once, at ``at`` seconds of
            playback for ``for`` seconds.
        params: more node parameters.
        on_sample: called with each :class:`Sample` (e.g. to print progress).
        env: more environment variables for the node.
        subscriber_options: more flags of ``bench/subscriber.py`` (``--compressed``).
    """
    extra, env = env or {}, ros_env()
    expected = 0 if loop or duration else end_frame + 1 if end_frame >= 0 else 0
    stop_after = duration
    subscriber = None
    if topics is not None:
        subscriber = Subscriber(env, take_dir, expected, topics, slow,
                                options=subscriber_options)
    args = [MPI08, 'playback', '--ros-args', '-p', f'take_dir:={take_dir}',
            '-p', f'rate:={float(rate)!r}', '-p', f'end_frame:={end_frame}']
    if loop:
        args += ['-p', 'loop:=true']
    if subscriber is not None:
        args += ['-p', f'wait_for_subscribers:={subscriber.subscriptions}']
    if record is not None:
        args += ['-p', f'record:={record}']
    for name, value in (params or {}).items():
        args += ['-p', f'{name}:={value}']
    log_path = Path(os.environ.get('TMPDIR', '/tmp')) / f'mpi08_bench_node_{os.getpid()}.log'
    samples: list[Sample] = []
    subscriber_samples: list[tuple[float, float]] = []
    with open(log_path, 'w+') as log_file:
        node = subprocess.Popen(args, stdout=log_file, stderr=subprocess.STDOUT,
                                env={**env, **extra})
        began = None
        frozen = False
        usage = None
        try:
            while True:
                pid, status, usage = os.wait4(node.pid, os.WNOHANG)
                if pid:
                    node.returncode = os.waitstatus_to_exitcode(status)
                    break
                sample = Sample(time.time(), rss_mb(node.pid), thread_times(node.pid))
                samples.append(sample)
                if subscriber is not None:
                    subscriber_samples.append((sample.time, sum(
                        cpu for _, cpu in thread_times(subscriber.process.pid).values())))
                if on_sample is not None:
                    on_sample(sample)
                if began is None and (subscriber.first.is_set() if subscriber is not None
                                      else _playing(sample)):
                    began = time.monotonic()
                if began is not None and freeze_subscriber and not frozen and subscriber:
                    if time.monotonic() - began > 1.0:
                        os.kill(subscriber.process.pid, signal.SIGSTOP)
                        frozen = True
                if began is not None and stall_once and subscriber:
                    elapsed = time.monotonic() - began
                    stopped = stall_once[0] <= elapsed < sum(stall_once)
                    if stopped != frozen:
                        os.kill(subscriber.process.pid, signal.SIGSTOP if stopped else
                                signal.SIGCONT)
                        frozen = stopped
                if began is not None and stall and subscriber:
                    phase = (time.monotonic() - began) % stall[0]
                    stopped = phase > stall[0] - stall[1]
                    if stopped != frozen:
                        os.kill(subscriber.process.pid, signal.SIGSTOP if stopped else
                                signal.SIGCONT)
                        frozen = stopped
                if began is not None and stop_after and time.monotonic() - began > stop_after:
                    node.send_signal(signal.SIGINT)
                    stop_after = None
                stalls = [x[1] for x in (stall, stall_once) if x]
                time.sleep(min([sample_period] + [x / 4 for x in stalls]))
        except BaseException:
            node.kill()
            node.wait()
            if subscriber is not None:
                subscriber.kill()
            raise
        log_file.seek(0)
        log = log_file.read()
    log_path.unlink()
    match = SUMMARY.search(log)
    if node.returncode != 0 or not match:
        if subscriber is not None:
            subscriber.kill()
        raise RuntimeError(f'playback failed ({node.returncode}):\n{log}')
    summary = {'frames': int(match[1]), 'fps': float(match[2]), 'p50': float(match[3]),
               'p99': float(match[4]), 'max': float(match[5]), 'pid': node.pid}
    passes = [{'time': float(m[1]), 'pass': int(m[2]), 'frames': int(m[3]), 'fps': float(m[4]),
               'p50': float(m[5]), 'p99': float(m[6]), 'max': float(m[7])}
              for m in PASS.finditer(log)]
    run = Run(log=log, summary=summary, passes=passes, samples=samples,
              subscriber_samples=subscriber_samples,
              rss_peak_mb=usage.ru_maxrss / 1024 if usage is not None else 0.0)
    if subscriber is not None:
        if frozen:
            os.kill(subscriber.process.pid, signal.SIGCONT)
        run.subscriber = subscriber.report(int(summary['frames']) if expected == 0 else None)
        arrivals = run.subscriber['arrivals']
        if len(arrivals) >= 2:
            run.window = (arrivals[0], arrivals[-1])
    if run.window is None:  # no subscriber: while the playback thread was busy
        busy = [s.time for a, s in zip(samples, samples[1:])
                if _thread_cpu(s, 'mpi08-playback') > _thread_cpu(a, 'mpi08-playback')]
        if len(busy) >= 2:
            run.window = (busy[0], busy[-1])
    return run


def _thread_cpu(sample: Sample, name: str) -> float:
    return sum(cpu for n, cpu in sample.threads.values() if n == name)


def _playing(sample: Sample) -> bool:
    return _thread_cpu(sample, 'mpi08-playback') > 0.02


def percentiles(values, qs=(50, 99)) -> list[float]:
    return [float(np.percentile(values, q)) for q in qs] if len(values) else [0.0 for _ in qs]
