"""``visual_hull`` as a tracker runs it: three processes on one domain.

playback plays a demo take (8 views of 320 x 240, 40 frames), visual_hull runs as
its own process, and the test process receives the clouds. Ordering without
sleeps: the test's subscription exists first; visual_hull subscribes to the cameras
only once it is matched (``wait_for_subscribers:=1``); playback holds its first
frame until visual_hull's 2 x 8 camera subscriptions are matched
(``wait_for_subscribers:=16``). Every cloud is checked against the ground truth of
its frame (the demo generator's posed mesh, recovered from the cloud's stamp).
"""

from __future__ import annotations

import json
import re
import signal
import sys

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from scipy.spatial import cKDTree
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from mpi08_ros import open_take
from mpi08_ros.demo.synthetic import (
    build_humanoid,
    pose,
    posed_vertices,
    small_options,
    write_demo_take,
)
from mpi08_ros.messages.read import cloud_points
from mpi08_ros.messages.stamps import frame_of, frame_offset_ns

from ros_helpers import Listener, NodeProcess, stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]

VIEWS = 8
FRAMES = 40
VOXEL = 0.02
HULL = [sys.executable, '-m', 'mpi08_ros', 'visual_hull']
CLOUD_TOPIC = '/mpi08/visual_hull'
SUMMARY = re.compile(
    r'carved (\d+) of (\d+) complete frames \(skipped (\d+), rejected (\d+); (\d+) incomplete, '
    r'(\d+) late messages\), carve ([\d.]+) ms average \(p50 ([\d.]+), max ([\d.]+); CPU '
    r'([\d.]+) ms average, p50 ([\d.]+)\), ([\d.]+) ms a frame')
#: Fraction of the posed mesh's vertices within 1.5 voxels of a cloud point (measured
#: on this take: at least 0.9994 in every frame).
MIN_COVERAGE = 0.99
#: How far a cloud point may lie outside the posed mesh's bounding box. A visual hull
#: is a superset of the body: measured on this take (carved offline, every frame),
#: 38 of 40 frames stay within 0.5 voxel of the box, and frames 37 and 38 have a
#: phantom volume 1.8 and 1.6 voxels (3.6 cm) beyond it, the same at 640 x 480.
OUTSIDE_TOLERANCE = 2 * VOXEL


@pytest.fixture(scope='module')
def take_dir(tmp_path_factory):
    return write_demo_take(tmp_path_factory.mktemp('hull_take'), small_options(
        frames=FRAMES, views=tuple(range(VIEWS)), width=320, height=240))


@pytest.fixture(scope='module')
def take(take_dir):
    return open_take(take_dir)


@pytest.fixture
def started(ros_env, tmp_path):
    """Start processes and listeners; everything is stopped at the end of the test."""
    things = []

    def start(thing):
        things.append(thing)
        return thing
    yield start
    for thing in reversed(things):
        thing.close()


def play_and_carve(started, ros_env, tmp_path, take_dir, rate: float):
    """Run the three processes over the whole take; (clouds, take_info, summary match,
    logs)."""
    listener = started(Listener(ros_env, [(CLOUD_TOPIC, PointCloud2, 'frame'),
                                          ('/mpi08/take_info', String, 'latched')]))
    hull = started(NodeProcess(ros_env, tmp_path, command=HULL, voxel_size=VOXEL,
                               wait_for_subscribers=1))
    player = started(NodeProcess(ros_env, tmp_path, take_dir=take_dir, rate=rate,
                                 wait_for_subscribers=2 * VIEWS))
    assert player.wait(120) == 0, player.log
    assert 'starting anyway' not in player.log, player.log  # visual_hull was subscribed
    assert listener.wait_for(lambda r: len(r['/mpi08/take_info']) == 1), hull.log
    info = json.loads(listener.messages('/mpi08/take_info')[0].data)
    last_stamp = info['stamp_origin_ns'] + frame_offset_ns(info['last_frame'], info['fps'])
    # The newest complete frame is never skipped: the last frame's cloud always comes.
    assert listener.wait_for(lambda r: bool(r[CLOUD_TOPIC]) and stamp_ns(deserialize_message(
        r[CLOUD_TOPIC][-1][1], PointCloud2)) == last_stamp, 60), hull.log
    hull.signal(signal.SIGINT)
    assert hull.wait(30) == 0, hull.log
    summary = SUMMARY.search(hull.log)
    assert summary, hull.log
    return listener.messages(CLOUD_TOPIC), info, summary, hull.log


def check_clouds(clouds, info, take) -> list[float]:
    """Every cloud: a frame of the take, in the world frame, inside the posed mesh's
    bounding box (+ 2 voxels), covering the mesh. Returns the coverage per cloud."""
    body = build_humanoid()
    fps, origin = info['fps'], info['stamp_origin_ns']
    stamps = [stamp_ns(cloud) for cloud in clouds]
    assert stamps == sorted(set(stamps))  # in order, each frame once
    coverages = []
    for cloud, stamp in zip(clouds, stamps):
        assert (stamp - origin) % frame_offset_ns(1, fps) == 0, stamp  # exactly a frame's
        frame = frame_of(stamp, origin, fps, info['first_frame'], info['last_frame'])
        assert 0 <= frame < FRAMES and stamp - origin == frame_offset_ns(frame, fps)
        assert cloud.header.frame_id == info['world_frame'] == 'mpi08_world'
        points = cloud_points(cloud)
        # Ground truth: the generator's posed mesh (mm, y-up) in the stream's world.
        truth = take.world.points(posed_vertices(body, pose(frame / fps)))
        low, high = truth.min(axis=0), truth.max(axis=0)
        assert len(points) > 1000
        outside = np.maximum(low - points, points - high).max()
        assert outside <= OUTSIDE_TOLERANCE, (frame, outside)
        distance, _ = cKDTree(points).query(truth)
        coverages.append(float(np.mean(distance <= 1.5 * VOXEL)))
        assert coverages[-1] >= MIN_COVERAGE, (frame, coverages[-1])
        # The cloud spans the mesh's box, to within 1.5 voxels on every side.
        assert np.all(points.min(axis=0) <= low + 1.5 * VOXEL), frame
        assert np.all(points.max(axis=0) >= high - 1.5 * VOXEL), frame
    return coverages


def test_clouds_of_a_take_lie_inside_and_cover_the_posed_mesh(started, ros_env, tmp_path,
                                                              take_dir, take):
    clouds, info, summary, log = play_and_carve(started, ros_env, tmp_path, take_dir, rate=1.0)
    carved, complete, skipped, rejected, incomplete, late = (int(summary[k]) for k in
                                                             range(1, 7))
    # Every frame reached visual_hull complete; each was carved or skipped, none lost.
    assert (complete, rejected, incomplete, late) == (FRAMES, 0, 0, 0), log
    assert carved + skipped == FRAMES and carved == len(clouds), log
    coverages = check_clouds(clouds, info, take)
    print(f'\n{carved} clouds, coverage min {min(coverages):.4f}, carve {summary[7]} ms average '
          f'(p50 {summary[8]}, CPU p50 {summary[11]}), {summary[12]} ms a frame')


def test_carving_slower_than_the_stream_skips_frames_and_counts_them(started, ros_env, tmp_path,
                                                                     take_dir, take):
    # 8x: a frame every 3.1 ms, a carve takes ~15 ms here.
    clouds, info, summary, log = play_and_carve(started, ros_env, tmp_path, take_dir, rate=8.0)
    carved, complete, skipped, rejected, incomplete = (int(summary[k]) for k in range(1, 6))
    assert skipped > 0 and carved == len(clouds), log
    assert carved + skipped + rejected == complete, log
    assert complete + incomplete == FRAMES, log  # every frame accounted for
    check_clouds(clouds, info, take)


def test_a_bad_parameter_is_one_line_and_exit_1(started, ros_env, tmp_path):
    hull = started(NodeProcess(ros_env, tmp_path, command=HULL, voxel_size=0.0001))
    assert hull.wait(60) == 1
    lines = hull.log.strip().splitlines()
    assert len(lines) == 1 and 'parameter voxel_size: must be >= 0.001' in lines[0], hull.log


def test_sigterm_with_no_stream_exits_0_with_the_summary(started, ros_env, tmp_path):
    listener = started(Listener(ros_env, [(CLOUD_TOPIC, PointCloud2, 'frame')]))
    hull = started(NodeProcess(ros_env, tmp_path, command=HULL))
    # Its cloud publisher exists from the start: wait for it to be matched.
    assert listener.wait_for(
        lambda _: listener.subscriptions[CLOUD_TOPIC].get_publisher_count() == 1, 60), hull.log
    hull.signal(signal.SIGTERM)
    assert hull.wait(30) == 0, hull.log
    assert 'carved 0 of 0 complete frames (skipped 0, rejected 0; 0 incomplete' in hull.log
    assert 'Traceback' not in hull.log
