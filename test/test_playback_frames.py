"""The playback node's frame pool, its copy-free publisher and its bounded statistics."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from mpi08_ros import open_take
from mpi08_ros.demo.synthetic import small_options, write_demo_take
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import IMAGE_DEPTH
from mpi08_ros.nodes.playback.frames import FramePool
from mpi08_ros.nodes.playback.node import PlaybackNode
from mpi08_ros.nodes.playback.scheduler import PlayItem
from mpi08_ros.nodes.playback.stats import PlaybackStats

from domains import next_domain_id
from ros_helpers import Graph


@pytest.fixture(scope='module')
def stream(tmp_path_factory):
    take = open_take(write_demo_take(tmp_path_factory.mktemp('frames'), small_options(frames=6)))
    return TakeStream(take, publish_clock=True)


def test_a_pooled_frame_holds_exactly_the_stream_messages(stream):
    pool = FramePool(stream, capacity=2)
    for index in (0, 3, 5, 1):  # buffers reused across frames
        frame = pool.decode(PlayItem(index, index, 0))
        expected = stream.frame_messages(index)
        assert [(t, bytes(d)) for t, d in frame.messages[1:]] == expected
        clock, data = frame.messages[0]
        assert clock == stream.clock_topic and data == stream.clock_message(
            stream.stamp_ns(index))
        pool.release(frame)
    assert pool.in_use == 0


def test_the_pool_bounds_the_frames_in_flight_and_recycles_buffers(stream):
    pool = FramePool(stream, capacity=2)
    first = pool.decode(PlayItem(0, 0, 0), users=2)  # e.g. publisher and recorder
    second = pool.decode(PlayItem(1, 1, 0))
    stop = threading.Event()
    got = []
    waiter = threading.Thread(target=lambda: got.append(pool.decode(PlayItem(2, 2, 0),
                                                                    stop=stop)))
    waiter.start()
    waiter.join(0.3)
    assert waiter.is_alive() and pool.in_use == 2  # full: the third frame waits
    images = {t: d for t, d in first.messages if isinstance(d, bytearray)}
    pool.release(first)
    waiter.join(0.3)
    assert waiter.is_alive()  # one of first's two users still holds it
    pool.release(first)
    waiter.join(5)
    third = got[0]
    assert third is first  # the same buffers, refilled with frame 2
    assert all(d is images[t] for t, d in third.messages if isinstance(d, bytearray))
    assert [(t, bytes(d)) for t, d in third.messages[1:]] == stream.frame_messages(2)
    pool.release(second)
    pool.release(third)
    # stop ends a wait for a frame
    held = [pool.decode(PlayItem(k, k, 0)) for k in range(2)]
    stop.set()
    assert pool.decode(PlayItem(3, 3, 0), stop=stop) is None
    for frame in held:
        pool.release(frame)


def test_a_frame_that_cannot_be_decoded_goes_back_to_the_pool(stream, monkeypatch):
    pool = FramePool(stream, capacity=1)

    def broken(*args, **kwargs):
        raise ValueError('broken frame')
    monkeypatch.setattr(stream, 'write_frame', broken)
    with pytest.raises(ValueError):
        pool.decode(PlayItem(0, 0, 0))
    assert pool.in_use == 0


@pytest.mark.ros
def test_image_topics_keep_a_short_history_and_small_topics_qos_depth(stream):
    """What bounds the publisher's memory: keep last 10 images, qos_depth small messages."""
    graph = Graph(next_domain_id())
    try:
        node = graph.add(PlaybackNode(take=stream.take, context=graph.context,
                                      parameter_overrides=[]))
        offered = {p.topic_name: p.qos_profile.depth for p in node.publishers}
        depths = {name: offered[name] for name in ('/mpi08/cam00/silhouette',
                                                   '/mpi08/cam00/camera_info',
                                                   '/mpi08/imu/left_shin')}
        assert depths == {'/mpi08/cam00/silhouette': IMAGE_DEPTH,
                          '/mpi08/cam00/camera_info': 100, '/mpi08/imu/left_shin': 100}
        node.close()
    finally:
        graph.close()


def test_stats_percentiles_from_the_histogram_match_numpy_within_two_percent():
    rng = np.random.default_rng(1)
    lateness = np.concatenate([rng.lognormal(np.log(3e-4), 0.6, 20_000), [0.0, 0.25]])
    stats = PlaybackStats(late_threshold=0.0125)
    for k, value in enumerate(lateness):
        stats.record(k * 0.025, k * 0.025 + value)
    for q in (50, 90, 99):
        assert stats.percentile_ms(q) == pytest.approx(np.percentile(lateness, q) * 1e3,
                                                       rel=0.02)
    assert stats.percentile_ms(100) == pytest.approx(250.0)
    assert stats.frames == len(lateness) and stats.late_frames == 1


def test_achieved_fps_excludes_paused_time_and_stepped_frames():
    stats = PlaybackStats(late_threshold=0.0125)
    for k in range(20):  # rate 4: 160 frames/s
        stats.record(k / 160, k / 160)
    pause = 0.5  # then 20 more after a pause; the first of them is not continuous
    for k in range(20, 40):
        stats.record(k / 160 + pause, k / 160 + pause, continuous=k != 20)
    assert stats.intervals == 38
    assert stats.achieved_fps() == pytest.approx(160.0)


def test_stats_pass_lines_cover_their_own_frames():
    stats = PlaybackStats(late_threshold=0.0125)
    for k in range(40):  # 1 ms late
        stats.record(k * 0.025, k * 0.025 + 0.001)
    first = stats.end_pass(0)
    for k in range(40, 80):  # 20 ms late: a slower second pass
        stats.record(k * 0.025, k * 0.025 + 0.020)
    second = stats.end_pass(1)
    assert first.startswith('pass 0: 40 frames, 40.00 fps, lateness p50 1.00 ms, p99 1.00 ms')
    assert second.startswith('pass 1: 40 frames, ') and 'p99 20.00 ms' in second
    assert second.endswith('40 late')
    assert stats.frames == 80 and stats.late_frames == 40
