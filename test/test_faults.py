"""Faults: killed and full-disk conversions, slow and many subscribers, other hosts."""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from mpi08_ros.demo.synthetic import small_options, write_demo_take

import netns
from ros_helpers import BIN, NodeProcess, child_json, child_line

MPI08 = str(BIN / 'mpi08')

REPO = Path(__file__).resolve().parents[1]
SUBSCRIBER = REPO / 'bench' / 'subscriber.py'
SUMMARY = re.compile(r'played (\d+) frames: .*lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms')


def file_size_limit(size: int):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))
    return limit


@pytest.fixture(scope='module')
def long_take(tmp_path_factory):
    return write_demo_take(tmp_path_factory.mktemp('long'), small_options(
        frames=300, width=320, height=240))


def test_sigkill_during_convert_leaves_the_destination_untouched(long_take, tmp_path):
    out = tmp_path / 'take.mcap'
    out.write_bytes(b'the previous conversion')
    partial = out.with_name('take.mcap.partial')
    process = subprocess.Popen([MPI08, 'convert', str(long_take), '-o', str(out), '--quiet'])
    deadline = time.monotonic() + 30
    while not (partial.exists() and partial.stat().st_size > 10_000):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.005)
    process.kill()
    process.wait(10)
    assert out.read_bytes() == b'the previous conversion'
    assert partial.exists()  # obviously a temporary file, and the same name next time
    rerun = subprocess.run([MPI08, 'convert', str(long_take), '-o', str(out), '--quiet'],
                           timeout=120)
    assert rerun.returncode == 0
    assert not partial.exists()
    with open(out, 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.message_count > 300


def test_disk_full_during_convert(long_take, tmp_path):
    out = tmp_path / 'full.mcap'
    result = subprocess.run([MPI08, 'convert', str(long_take), '-o', str(out)],
                            preexec_fn=file_size_limit(300_000), capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 1
    assert result.stderr.strip() == (f'error: writing {out} failed: File too large (the disk is '
                                     f'full or a file size limit was reached)')
    assert list(tmp_path.iterdir()) == []


@pytest.mark.ros
def test_disk_full_during_recording(long_take, tmp_path, ros_env):
    out = tmp_path / 'rec' / 'live.mcap'
    out.parent.mkdir()
    process = subprocess.Popen([MPI08, 'playback', '--ros-args', '-p',
                                f'take_dir:={long_take}', '-p', f'record:={out}', '-p',
                                'rate:=4.0'], env=ros_env, preexec_fn=file_size_limit(500_000),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log, _ = process.communicate(timeout=120)
    assert process.returncode == 1, log
    assert f'recording failed, stopping: writing {out} failed: File too large' in log
    assert 'Traceback' not in log
    assert list(out.parent.iterdir()) == []


def subscribers(env, take_dir, frames, *topic_lists):
    """One subscriber process per list of topic substrings, started at once (each takes a
    second or two to import rclpy and open the take), returned once every one is ready;
    ``.subscriptions`` is how many topics it subscribed."""
    processes = [subprocess.Popen([sys.executable, str(SUBSCRIBER), str(take_dir), str(frames),
                                   *topics], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  env=env, text=True) for topics in topic_lists]
    for process in processes:
        ready = child_json(process)
        assert ready['ready']
        process.subscriptions = ready['subscriptions']
    return processes


def report(process, timeout=60) -> dict:
    out, _ = process.communicate(timeout=timeout)
    return json.loads(out.strip().splitlines()[-1])


STUCK = '''
import sys, time, rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
rclpy.init()
node = Node('stuck_subscriber')
node.create_subscription(Image, sys.argv[1], lambda m: None,
                         QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
print('ready', flush=True)
time.sleep(120)  # matched, never takes a message
'''


@pytest.mark.ros
@pytest.mark.slow
def test_a_slow_or_frozen_subscriber_does_not_stall_the_others(ros_env, tmp_path):
    frames = 160  # 4 s
    take_dir = write_demo_take(tmp_path / 'take', small_options(frames=frames, width=640,
                                                                height=480))
    stuck = subprocess.Popen([sys.executable, '-c', STUCK, '/mpi08/cam00/silhouette'],
                             stdout=subprocess.PIPE, env=ros_env, text=True)
    frozen, healthy = subscribers(ros_env, take_dir, frames, ['cam00/silhouette'],
                                  ['imu', 'cam00', 'cam01'])
    node = None
    try:
        assert child_line(stuck, 'ready').strip() == 'ready'
        # Every subscription of the three is matched by the node before the first frame.
        wanted = 1 + frozen.subscriptions + healthy.subscriptions
        node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, wait_for_subscribers=wanted)
        # Mid-take: freeze a subscriber that was receiving.
        assert child_json(frozen) == {'first': True}
        os.kill(frozen.pid, signal.SIGSTOP)
        assert node.wait(60) == 0, node.log
        counts = report(healthy)['counts']
        assert set(counts.values()) == {frames}, counts
        # The node played every frame and ended (node.wait's bound means "stalled");
        # how late it ran is a figure of make bench, not a test.
        played, _, _ = SUMMARY.search(node.log).groups()
        assert int(played) == frames, node.log
    finally:
        for process in (stuck, frozen, healthy):
            process.kill()
            process.wait(10)
        if node is not None:
            node.close()


@pytest.mark.ros
@pytest.mark.slow
def test_eight_subscribers_one_per_view_each_get_every_frame(ros_env, tmp_path):
    take_dir = write_demo_take(tmp_path / 'take', small_options(frames=80, views=tuple(range(8)),
                                                                width=1004, height=1004))
    processes = subscribers(ros_env, take_dir, 80, *([f'cam{view:02d}/'] for view in range(8)))
    # Messages published before a subscriber is matched are lost (DDS), so the node
    # starts once its own publishers report all 16 subscriptions matched.
    node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, wait_for_subscribers=sum(
        process.subscriptions for process in processes))
    try:
        assert node.wait(90) == 0, node.log
        for view, process in enumerate(processes):
            counts = report(process)['counts']
            assert counts == {f'/mpi08/cam{view:02d}/camera_info': 80,
                              f'/mpi08/cam{view:02d}/silhouette': 80}, (view, counts)
    finally:
        for process in processes:
            process.kill()
            process.wait(10)
        node.close()


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair on a private link of their own."""
    with netns.two_hosts() as hosts:
        yield hosts


@pytest.mark.ros
@pytest.mark.slow
def test_every_frame_reaches_a_subscriber_on_another_host(two_hosts, small_dir, tmp_path):
    publisher_host, subscriber_host = two_hosts
    env = dict(os.environ, ROS_DOMAIN_ID='77', PYTHONUNBUFFERED='1')
    env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)  # discovery over the link, not loopback
    listener = subprocess.Popen(['ip', 'netns', 'exec', subscriber_host, sys.executable,
                                 str(SUBSCRIBER), str(small_dir), '24'],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    ready = child_json(listener)
    node = subprocess.run(['ip', 'netns', 'exec', publisher_host, MPI08, 'playback',
                           '--ros-args', '-p', f'take_dir:={small_dir}', '-p',
                           f'wait_for_subscribers:={ready["subscriptions"]}'], env=env,
                          capture_output=True, text=True, timeout=120)
    assert node.returncode == 0, node.stderr
    counts = report(listener)['counts']
    assert set(counts.values()) == {24} and len(counts) == 13, counts
