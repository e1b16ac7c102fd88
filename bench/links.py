"""Across hosts and with unruly subscribers (``make bench`` sections 8-11, ``make soak``).

* :func:`png_cost`: what the compressed silhouettes cost: ms and bytes per mask, ours next
  to OpenCV's ``imencode`` (what image_transport's compressed plugin calls) and Pillow's.
* :func:`frozen`: one subscriber process frozen (SIGSTOP) while a looping take plays with
  a healthy subscriber beside it, under each Fast DDS set-up worth trying: per-pass
  lateness of the node, what the healthy subscriber lost.
* :func:`limited_link`: two network namespaces joined by a veth pair whose ends are
  limited by ``tc ... tbf``; the node in one, a subscriber in the other.
* :func:`churn`: a subscriber started and killed every 2 s beside a steady one.

Linux only; the namespaces need root (``ip netns``) and are skipped otherwise.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.live import MPI08, PASS, SUMMARY, Subscriber, ros_env  # noqa: E402

#: The node's own Fast DDS profile, and the variants measured next to it.
PROFILE = ROOT / 'mpi08_ros' / 'ros' / 'fastdds_large_data.xml'


def png_cost(take_dir: Path, masks: int = 64) -> list[str]:
    """Section 8: encoding the silhouettes as PNG, ours next to the libraries'."""
    import io

    import cv2
    from PIL import Image

    from mpi08_ros import open_take
    from mpi08_ros.messages.png import Mono8Png

    take = open_take(take_dir)
    width, height = take.image_size()
    frames = np.linspace(0, take.num_frames - 1, masks // len(take.views)).astype(int)
    samples = [take.mask(view, int(frame)) for frame in frames for view in take.views]
    encoder = Mono8Png(width, height)

    def pillow(mask: np.ndarray) -> bytes:
        out = io.BytesIO()
        Image.fromarray(mask).save(out, format='PNG', compress_level=1)
        return out.getvalue()

    def opencv(mask: np.ndarray) -> bytes:  # what compressed_image_transport does (level 3)
        return cv2.imencode('.png', mask, [cv2.IMWRITE_PNG_COMPRESSION, 3])[1].tobytes()
    rows = [f'8. silhouettes as PNG (silhouette/compressed), {len(samples)} masks of '
            f'{width}x{height}, one core (figure, then goal)']
    for label, encode in (('ours (unfiltered rows, ISA-L deflate level 1)', encoder.encode),
                          ('baseline: OpenCV imencode, level 3 (compressed_image_transport)',
                           opencv),
                          ('baseline: Pillow, compress_level 1', pillow)):
        encode(samples[0])
        began = time.thread_time()
        sizes = [len(encode(mask)) for mask in samples]
        ms = (time.thread_time() - began) * 1e3 / len(samples)
        met = ms <= 0.5 and max(sizes) <= 16384
        goal = '' if 'baseline' in label else (
            f'  (goal: <= 0.5 ms, <= 16 KB: {"ok" if met else "MISSED"})')
        rows.append(f'  {label}: {ms:.3f} ms a mask, {np.mean(sizes) / 1024:.1f} KB mean, '
                    f'{max(sizes) / 1024:.1f} KB max{goal}')
    per_second = 8 * 40 * np.mean([len(encoder.encode(m)) for m in samples]) / 1e6
    rows.append(f'  8 views at 40 Hz: {per_second:.2f} MB/s compressed, against '
                f'{8 * 40 * width * height / 1e6:.0f} MB/s raw  (goal: <= 5 MB/s)')
    return rows


def transit_ms(delays_ms: list[float]) -> np.ndarray:
    """Arrival after the frame was due, from arrival-minus-stamp delays (ms).

    The node stamps its first frame with its clock at start, so every delay also holds the
    constant wait before the first frame (discovery, wait_for_subscribers); the smallest
    delay of the run stands for that constant (plus the fastest delivery) and is taken off.
    What is left is the node's own lateness plus the delivery: never less than the arrival
    after publication.
    """
    values = np.asarray(delays_ms, dtype=float)
    return values - values.min() if values.size else values


@dataclass
class FrozenRun:
    """What a playback showed with one subscriber frozen."""

    label: str
    passes: list[dict]
    healthy_lost: int
    healthy_counts: dict
    summary: dict
    log: str
    delays_ms: list[float]  # the healthy subscriber: arrival after due (ms), after 1 s

    def p99_after(self, seconds: float) -> float:
        """The worst per-pass p99 after ``seconds`` of playback (ms)."""
        if not self.passes:
            return float('nan')
        start = self.passes[0]['time']
        later = [p['p99'] for p in self.passes if p['time'] - start >= seconds]
        return max(later) if later else float('nan')


def variant(name: str, healthy_check_ms: int | None = None) -> Path:
    """Our profile with the SHM health check timeout changed (a temporary file)."""
    text = PROFILE.read_text()
    if healthy_check_ms is not None:
        text = text.replace('<segment_size>', f'<healthy_check_timeout_ms>{healthy_check_ms}'
                            f'</healthy_check_timeout_ms>\n      <segment_size>', 1)
    path = Path(tempfile.mkdtemp(prefix='mpi08_fastdds_')) / f'{name}.xml'
    path.write_text(text)
    return path


#: label -> extra environment of the node (the subscribers keep Fast DDS's defaults).
SETUPS: dict[str, dict[str, str]] = {
    'our profile (shared memory 32 MB, UDP)': {},
}


def frozen(take_dir: Path, seconds: float = 20.0, setups: dict | None = None,
           frozen_topics: list[str] | None = None) -> list[FrozenRun]:
    """Play ``take_dir`` looping at rate 1 for ``seconds`` with a healthy subscriber of every
    per-frame topic and one frozen (SIGSTOP) after its first message, once per set-up."""
    runs = []
    for label, extra in (setups or SETUPS).items():
        env = ros_env()
        healthy = Subscriber(env, take_dir, 0, [])
        stuck = Subscriber(env, take_dir, 0, frozen_topics or [])
        args = [MPI08, 'playback', '--ros-args', '-p', f'take_dir:={take_dir}', '-p',
                'loop:=true', '-p',
                f'wait_for_subscribers:={healthy.subscriptions + stuck.subscriptions}']
        log_file = tempfile.TemporaryFile('w+')
        node = subprocess.Popen(args, stdout=log_file, stderr=subprocess.STDOUT,
                                env={**env, **extra})
        try:
            deadline = time.monotonic() + 120
            while not stuck.first.is_set():
                if time.monotonic() > deadline or node.poll() is not None:
                    raise RuntimeError('the frozen subscriber got no message')
                time.sleep(0.01)
            os.kill(stuck.process.pid, signal.SIGSTOP)
            time.sleep(seconds)
            log, match, played = _stop_node(node, log_file)
            report = healthy.report(played)
            passes = [{'time': float(m[1]), 'pass': int(m[2]), 'frames': int(m[3]),
                       'fps': float(m[4]), 'p50': float(m[5]), 'p99': float(m[6]),
                       'max': float(m[7])} for m in PASS.finditer(log)]
            delays = list(transit_ms([1e3 * d for d in report.get('delays', [])]))
            runs.append(FrozenRun(label, passes, sum(report['lost'].values()),
                                  report['counts'], {'played': played,
                                                     'log_tail': log[-400:]}, log,
                                  delays[40:]))
        finally:
            os.kill(stuck.process.pid, signal.SIGCONT)
            stuck.kill()
            healthy.kill()
            if node.poll() is None:
                node.kill()
                node.wait()
            log_file.close()
    return runs


def frozen_rows(take_dir: Path, only: list[str] | None = None) -> list[str]:
    """Section 9: a frozen subscriber, per Fast DDS set-up."""
    setups = {
        'our profile (shared memory 32 MB, health check 1 s, UDP)': {},
        'shared-memory health check 100 ms': {
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(variant('check100', 100))},
        'shared-memory health check 20 ms': {
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(variant('check20', 20))},
        'UDP only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4)': {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'},
        'asynchronous publication (RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS)': {
            'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS'},
        'asynchronous publication and a 100 ms health check': {
            'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS',
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(variant('async100', 100))},
        'shared-memory health check 5 ms': {
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(variant('check5', 5))},
        'asynchronous publication and a 20 ms health check': {
            'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS',
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(variant('async20', 20))},
        'asynchronous publication and a 5 ms health check': {
            'RMW_FASTRTPS_PUBLICATION_MODE': 'ASYNCHRONOUS',
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(variant('async5', 5))},
    }
    if only:
        setups = {label: env for label, env in setups.items()
                  if any(word in label for word in only)}
    rows = ['9. one subscriber frozen (SIGSTOP) for 20 s while the take loops at rate 1, a '
            'healthy subscriber beside it (figure, then goal: the healthy one loses nothing, '
            'per-pass p99 < 5 ms after the first second)']
    for run in frozen(take_dir, setups=setups):
        late = run.p99_after(1.0)
        fps = [p['fps'] for p in run.passes[1:]]
        ok = run.healthy_lost == 0 and late < 5.0
        delays = run.delays_ms
        p99 = float(np.percentile(delays, 99)) if delays else float('nan')
        rows.append(f'  {run.label}: {len(run.passes)} passes, {min(fps, default=0):.1f}-'
                    f'{max(fps, default=0):.1f} fps, worst per-pass p99 after 1 s {late:.1f} ms, '
                    f'healthy subscriber lost {run.healthy_lost}, its arrival after due '
                    f'p99 {p99:.1f} ms  ({"ok" if ok else "MISSED"})')
    return rows



@dataclass
class LinkRun:
    """One playback across the limited link: what the remote subscriber got."""

    label: str
    frames: int
    received: dict[str, int]  # topic -> distinct frames received
    delays_ms: list[float]  # arrival after due (ms) of the first topic's messages
    summary: str  # the node's "played ..." line
    mismatches: int | None


def limited_link(take_dir: Path, frames: int, rate: str = '100mbit',
                 only: list[str] | None = None) -> list[LinkRun]:
    """Section 10: the node in one network namespace, a subscriber in another, the veth
    between them limited by tbf on both ends; default Fast DDS (UDP across the link).

    Raises:
        RuntimeError: the namespaces cannot be made here (not root, no ``tc``).
    """
    sys.path.insert(0, str(ROOT / 'test'))
    import pytest

    import netns

    # (label, topics, subscriber options, frames): 8 raw views throttle the node to the
    # link (reliable, synchronous publication), so a fifth of the take shows it
    cases = [('8 views raw', ['silhouette'], (), frames // 5),
             ('8 views compressed', ['silhouette/compressed'], ('--compressed', '--verify'),
              frames),
             ('1 view raw (cam00)', ['cam00/silhouette'], (), frames)]
    if only:
        cases = [case for case in cases if any(word in case[0] for word in only)]
    runs = []
    try:
        hosts = netns.two_hosts(rate=rate)
        publisher_host, subscriber_host = hosts.__enter__()
    except pytest.skip.Exception as exc:
        raise RuntimeError(str(exc)) from None
    try:
        for label, topics, options, frames in cases:
            env = ros_env()
            env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE')  # discovery over the link
            listener = Subscriber(env, take_dir, frames, topics, options=options,
                                  prefix=('ip', 'netns', 'exec', subscriber_host))
            node = subprocess.run(
                ['ip', 'netns', 'exec', publisher_host, MPI08, 'playback', '--ros-args',
                 '-p', f'take_dir:={take_dir}', '-p', f'end_frame:={frames - 1}',
                 '-p', f'wait_for_subscribers:={listener.subscriptions}'],
                env=env, capture_output=True, text=True, timeout=600)
            report = listener.report(timeout=300)
            match = SUMMARY.search(node.stderr + node.stdout)
            runs.append(LinkRun(label, frames,
                                {t: frames - lost for t, lost in report['lost'].items()},
                                list(transit_ms([1e3 * d for d in report['delays']])),
                                match[0] if match else (node.stderr[-300:] or 'no summary'),
                                report.get('mismatches')))
    finally:
        hosts.__exit__(None, None, None)
    return runs


def limited_link_rows(take_dir: Path, frames: int = 400,
                      only: list[str] | None = None) -> list[str]:
    """Section 10 as lines: per case the fraction of frames received, lateness, the node."""
    rows = ['10. across a 100 Mbit link (two network namespaces, veth limited by tc tbf on '
            'both ends, UDP), at rate 1, reliable (figure, then goal)']
    try:
        runs = limited_link(take_dir, frames, only=only)
    except RuntimeError as exc:
        return rows + [f'  not measured here: {exc}']
    for run in runs:
        received = sum(run.received.values())
        expected = run.frames * len(run.received)
        p50, p99 = (np.percentile(run.delays_ms, [50, 99]) if run.delays_ms
                    else (float('nan'),) * 2)
        goal = ''
        if 'compressed' in run.label:
            met = received == expected and p99 <= 10.0 and run.mismatches == 0
            goal = (f'  (goal: 100 %, 0 lost, arrival p99 <= 10 ms after due: '
                    f'{"ok" if met else "MISSED"})')
        rows.append(f'  {run.label}, {run.frames} frames: {100 * received / expected:.1f} % '
                    f'of frames received '
                    f'({expected - received} lost of {expected}), arrival after due '
                    f'p50 {p50:.1f} ms, p99 {p99:.1f} ms'
                    + (f', {run.mismatches} PNGs differ from the mask'
                       if run.mismatches is not None else '') + goal)
        rows.append(f'     node: {run.summary}')
    return rows


def _proc_counts(pid: int) -> tuple[float, int, int]:
    """RSS (MB), threads and open file descriptors of process ``pid``, from /proc."""
    status = Path(f'/proc/{pid}/status').read_text()
    fields = dict(line.split(':', 1) for line in status.splitlines() if ':' in line)
    rss_mb = int(fields['VmRSS'].split()[0]) / 1024
    return rss_mb, int(fields['Threads']), len(os.listdir(f'/proc/{pid}/fd'))


def _stop_node(node: subprocess.Popen, log_file: Any) -> tuple[str, Any, int]:
    """Stop a looping playback (SIGINT) and read its log: (log, summary match, frames played)."""
    node.send_signal(signal.SIGINT)
    node.wait(120)
    log_file.seek(0)
    log = log_file.read()
    match = SUMMARY.search(log)
    return log, match, int(match[1]) if match else 0


def churn(take_dir: Path, seconds: float, period: float = 2.0, warmup: float = 30.0,
          node_env: dict[str, str] | None = None,
          visitor_topics: list[str] | None = None, kill_every: int = 2) -> dict:
    """A looping take at rate 1 with one steady subscriber (raw and compressed topics) and a
    visitor subscriber started and stopped every ``period`` s (SIGKILL every other time, a
    clean exit the others) for ``seconds``; the node's RSS, threads and descriptors after
    ``warmup`` s and at the end."""
    env = ros_env()
    steady = Subscriber(env, take_dir, 0, [], options=('--compressed',))
    args = [MPI08, 'playback', '--ros-args', '-p', f'take_dir:={take_dir}', '-p', 'loop:=true',
            '-p', f'wait_for_subscribers:={steady.subscriptions}']
    log_file = tempfile.TemporaryFile('w+')
    node = subprocess.Popen(args, stdout=log_file, stderr=subprocess.STDOUT,
                            env={**env, **(node_env or {})})
    visits = killed = 0
    before = after = None
    try:
        while not steady.first.is_set():
            if node.poll() is not None:
                raise RuntimeError('playback ended before the steady subscriber got a message')
            time.sleep(0.01)
        began = time.monotonic()
        while time.monotonic() - began < seconds:
            visit_began = time.monotonic()
            visitor = Subscriber(env, take_dir, 0, visitor_topics or [],
                                 options=('--compressed', '--clean-exit'))
            time.sleep(max(0.0, period - (time.monotonic() - visit_began)))
            if kill_every and visits % kill_every == kill_every - 1:
                visitor.kill()
                killed += 1
            else:
                visitor.process.stdin.close()  # read_expected: '' -> a clean exit
                try:
                    visitor.process.wait(30)
                except subprocess.TimeoutExpired:
                    visitor.kill()
            visits += 1
            if before is None and time.monotonic() - began >= warmup:
                before = _proc_counts(node.pid)
        after = _proc_counts(node.pid)
        log, match, played = _stop_node(node, log_file)
        report = steady.report(played)
        passes = [float(m[6]) for m in PASS.finditer(log)]
        lost_by_topic = {t: n for t, n in report['lost'].items() if n}
        return {'lost_by_topic': lost_by_topic, 'visits': visits, 'killed': killed,
                'before': before, 'after': after,
                'lost': sum(report['lost'].values()), 'played': played,
                'topics': len(report['lost']), 'p99': passes[1:] or passes,
                'summary': match[0] if match else log[-300:]}
    finally:
        steady.kill()
        if node.poll() is None:
            node.kill()
            node.wait()
        log_file.close()


def churn_rows(take_dir: Path, minutes: float, label: str = '11.',
               node_env: dict[str, str] | None = None) -> list[str]:
    """The churn soak as lines, next to the goals."""
    result = churn(take_dir, minutes * 60.0, warmup=min(30.0, minutes * 60 / 4),
                   node_env=node_env)
    (rss0, threads0, fds0), (rss1, threads1, fds1) = result['before'], result['after']
    worst = max(result['p99'], default=float('nan'))
    return [f'{label} subscribers that come and go: one started and stopped every 2 s '
            f'({result["visits"]} visits, {result["killed"]} by SIGKILL) for {minutes:g} min '
            f'while the 8-view take loops at rate 1, one steady subscriber beside it '
            f'(figure, then goal)',
            f'  steady subscriber lost {result["lost"]} of {result["played"]} frames x '
            f'{result["topics"]} topics  ({_mark(result["lost"] == 0)}, goal 0)'
            + (f': {result["lost_by_topic"]}' if result['lost'] else ''),
            f'  node lateness, worst per-pass p99: {worst:.1f} ms  ({_mark(worst <= 5.0)}, '
            f'goal <= 5 ms)',
            f'  node RSS {rss0:.0f} -> {rss1:.0f} MB after warm-up (+{rss1 - rss0:.1f} MB; '
            f'{_mark(rss1 - rss0 <= 10.0)}, goal <= 10 MB), threads {threads0} -> {threads1}, '
            f'file descriptors {fds0} -> {fds1}  '
            f'({_mark(threads1 <= threads0 and fds1 <= fds0)}, goal: no growth)']


def small_take() -> Path:
    """The demo take (4 views of 1004 x 1004, 80 frames), cached beside the bench takes."""
    from bench.take import CACHE
    from mpi08_ros.demo.synthetic import DemoOptions, write_demo_take

    root = CACHE / 'demo_take'
    if not (root / '.complete').exists():
        shutil.rmtree(root, ignore_errors=True)
        write_demo_take(root, DemoOptions())
        (root / '.complete').write_text('')
    return root


def _mark(ok: bool) -> str:
    return 'ok' if ok else 'MISSED'

if __name__ == '__main__':
    from bench.take import bench_take

    which = sys.argv[1:] or ['8', '9', '10', '11']
    take = bench_take(400)
    if '8' in which:
        print('\n'.join(png_cost(take)), flush=True)
    if '9' in which:
        print('\n'.join(frozen_rows(small_take(), [w for w in which if not w.isdigit()])),
              flush=True)
    if '10' in which:
        print('\n'.join(limited_link_rows(take, only=[w for w in which if not w.isdigit()])),
              flush=True)
    if '11' in which:
        print('\n'.join(churn_rows(take, 1.0)), flush=True)
