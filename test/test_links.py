"""Across hosts on a link that is not gigabit, and subscribers that come, go or freeze.

What can flake -- how late frames are, how much of a 100 Mbit link raw masks get -- is
measured by ``make bench`` (sections 8-10) against its goals; here only what must always
hold: every compressed frame crosses a limited link and decodes exactly, a steady
subscriber loses nothing while others come and go, and one frozen subscriber does not
stall playback (the take still ends within twice its duration).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mpi08_ros.demo.synthetic import DemoOptions, small_options, write_demo_take

import netns
from ros_helpers import MPI08, NodeProcess, child_json

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]
SUBSCRIBER = REPO / 'bench' / 'subscriber.py'


@pytest.fixture(scope='module')
def eight_views(tmp_path_factory):
    """MPI08's size: 8 views of 1004 x 1004, 80 frames (2 s)."""
    return write_demo_take(tmp_path_factory.mktemp('eight'), DemoOptions(
        views=tuple(range(8))))


def subscriber(env: dict, take_dir: Path, frames: int, *topics: str, options=(),
               prefix=()) -> tuple[subprocess.Popen, int]:
    process = subprocess.Popen([*prefix, sys.executable, str(SUBSCRIBER), str(take_dir),
                                str(frames), *topics, *options], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                               text=True)
    ready = child_json(process)
    return process, ready['subscriptions']


def report(process: subprocess.Popen, timeout: float = 240) -> dict:
    out, err = process.communicate(timeout=timeout)
    lines = [line for line in out.splitlines() if line.startswith('{"counts"')]
    assert lines, err
    return json.loads(lines[-1])


def test_compressed_silhouettes_cross_a_100_mbit_link_whole(eight_views, tmp_path):
    """8 views at 40 Hz are 2.6 Gbit/s raw; as PNG they fit a 100 Mbit link: every frame
    of every view arrives, reliable, and decodes to exactly the mask."""
    with netns.two_hosts(rate='100mbit') as (publisher_host, subscriber_host):
        env = dict(os.environ, ROS_DOMAIN_ID='78', PYTHONUNBUFFERED='1')
        env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)  # discovery over the link
        listener, subscriptions = subscriber(
            env, eight_views, 80, 'compressed', options=['--compressed', '--verify'],
            prefix=['ip', 'netns', 'exec', subscriber_host])
        assert subscriptions == 8
        node = subprocess.run(['ip', 'netns', 'exec', publisher_host, MPI08, 'playback',
                               '--ros-args', '-p', f'take_dir:={eight_views}', '-p',
                               f'wait_for_subscribers:={subscriptions}'], env=env,
                              capture_output=True, text=True, timeout=300)
        assert node.returncode == 0, node.stderr
        got = report(listener)
        assert got['counts'] == {f'/mpi08/cam{v:02d}/silhouette/compressed': 80
                                 for v in range(8)}, got['counts']
        assert set(got['lost'].values()) == {0} and got['mismatches'] == 0


def test_a_steady_subscriber_loses_nothing_while_others_come_and_go(ros_env, tmp_path):
    """RViz and Foxglove opened and closed while a take plays: a subscriber of raw and
    compressed topics started and stopped (SIGKILL every other time) again and again."""
    take = write_demo_take(tmp_path / 'take', small_options(frames=240, width=320,
                                                            height=240))
    steady, subscriptions = subscriber(ros_env, take, 240, options=['--compressed'])
    node = NodeProcess(ros_env, tmp_path, take_dir=take, wait_for_subscribers=subscriptions)
    churned = 0
    try:
        while node.process.poll() is None and churned < 8:
            visitor, _ = subscriber(ros_env, take, 0, 'cam00', 'cam01',
                                    options=['--compressed', '--clean-exit'])
            time.sleep(0.5)  # it stays a while (a viewer looking), then goes
            if churned % 2:
                visitor.kill()
            else:
                visitor.stdin.close()  # a viewer closed: it leaves the graph properly
            visitor.stdout.read()  # to the end: its report must not fill the pipe
            visitor.wait(60)
            churned += 1
        assert node.wait(240) == 0, node.log
        got = report(steady)
        assert set(got['lost'].values()) == {0}, got['lost']
        assert churned >= 2
    finally:
        steady.kill()
        node.close()


def test_a_frozen_subscriber_does_not_stall_playback(ros_env, tmp_path):
    """A subscriber process stopped (SIGSTOP) for the whole take: the take still ends
    within twice its duration, and a healthy subscriber beside it gets every frame."""
    frames = 200  # 5 s
    take = write_demo_take(tmp_path / 'take', small_options(frames=frames, width=640,
                                                            height=480))
    healthy, subscriptions = subscriber(ros_env, take, frames)
    frozen, frozen_subscriptions = subscriber(ros_env, take, 0)
    node = None
    try:
        node = NodeProcess(ros_env, tmp_path, take_dir=take,
                           wait_for_subscribers=subscriptions + frozen_subscriptions)
        assert child_json(frozen) == {'first': True}
        os.kill(frozen.pid, signal.SIGSTOP)
        assert node.wait(120) == 0, node.log
        # The node's own measure from the first frame to the last (its wait at the end for
        # the frozen one's acknowledgements, bounded, is not playback): at most 2x the take.
        achieved = re.search(r'played \d+ frames: ([0-9.]+) fps achieved', node.log)
        assert achieved and float(achieved[1]) >= 40 / 2, node.log  # not stalled
        got = report(healthy)
        assert set(got['lost'].values()) == {0}, got['lost']
    finally:
        for process in (healthy, frozen):
            os.kill(process.pid, signal.SIGCONT) if process.poll() is None else None
            process.kill()
            process.wait(10)
        if node is not None:
            node.close()
