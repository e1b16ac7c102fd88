"""Driving the player from a program: seek, burst, lock-step, ``~/status``, topic selection
and lazy work -- the node in-process (a private context), heard over real DDS.

Every wait is on something the node or a subscriber reports (a frame received, a status
published), never on a fixed sleep.
"""

from __future__ import annotations

import json
import struct
import threading
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Header, Int64, String, UInt32

from mpi08_ros.errors import OptionError
from mpi08_ros.messages import names
from mpi08_ros.nodes.playback.node import PlaybackNode
from mpi08_ros.nodes.playback.stats import PlaybackStats

from domains import next_domain_id
from ros_helpers import NODE, Graph, Listener, make_topics, nodes_started_in, stamp_ns

pytestmark = [pytest.mark.ros]
FRAME_NS = 25_000_000


@pytest.fixture
def graph():
    graph = Graph(next_domain_id())
    yield graph
    graph.close()


@pytest.fixture
def play(graph, take):
    def build(overrides, use_take=True) -> PlaybackNode:
        return PlaybackNode(take=take if use_take else None, context=graph.context,
                            parameter_overrides=overrides)
    yield from nodes_started_in(graph, build)


class Status:
    """``~/status`` as a program reads it: every message, parsed."""

    def __init__(self, graph: Graph) -> None:
        self.messages: list[dict] = []
        self._changed = threading.Condition()
        self.node = graph.add(Node(f'status_reader_{next_domain_id()}',
                                   context=graph.context))
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, f'{NODE}/status', self._store, qos)

    def _store(self, msg: String) -> None:
        with self._changed:
            self.messages.append(json.loads(msg.data))
            self._changed.notify_all()

    def wait_for(self, predicate, timeout: float = 30.0) -> dict:
        """The first status (already received or coming) for which ``predicate`` holds."""
        with self._changed:
            assert self._changed.wait_for(
                lambda: any(predicate(m) for m in self.messages), timeout), self.messages[-3:]
            return next(m for m in self.messages if predicate(m))


def publisher(graph: Graph, msg_class, topic: str):
    """A reliable publisher on ``topic``, returned once the node's subscription matched it
    (as the publisher reports it: what DDS needs before a message can arrive)."""
    node = graph.add(Node(f'commander_{next_domain_id()}', context=graph.context))
    created = node.create_publisher(msg_class, topic, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30
    while created.get_subscription_count() == 0:
        assert time.monotonic() < deadline, f'nothing subscribed to {topic}'
        time.sleep(0.005)
    return created


def imu_listener(graph, take, *extra: str) -> tuple[Listener, str]:
    _, topics = make_topics(take)
    imu = '/mpi08/imu/upper_back'
    return Listener(graph, [t for t in topics if t[0] == imu or t[0] in extra]), imu


def raw_stamp_ns(data: bytes) -> int:
    """The header stamp of a serialised stamped message (after the 4-byte encapsulation)."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def frames_of(listener: Listener, topic: str, node: PlaybackNode) -> list[int]:
    """The frame of each received message, from its stamp (the stamp rule)."""
    return [(stamp_ns(m) - node.origin_ns) // FRAME_NS for m in listener.messages(topic)]


def test_seek_while_paused_publishes_that_frame_next_and_refuses_outside_the_range(
        graph, play, take):
    listener, imu = imu_listener(graph, take)
    status = Status(graph)
    node = play(start_paused=True, start_frame=2, end_frame=30, wait_for_subscribers=1)
    seek = publisher(graph, Int64, f'{NODE}/seek')
    assert status.wait_for(lambda s: s['paused'] and s['next_frame'] == 2)
    seek.publish(Int64(data=20))
    assert status.wait_for(lambda s: s['next_frame'] == 20)['paused'] is True
    assert listener.call(f'{NODE}/step').message.startswith('stepped to frame 20')
    assert listener.wait_for(lambda r: len(r[imu]) == 1)
    assert frames_of(listener, imu, node) == [20]  # the stamp rule: origin + 20 / fps
    assert not node.seek(1) and not node.seek(31)  # outside 2..30: refused with a warning
    assert node.status()['next_frame'] == 21
    assert node.stats.frames == 1


def test_a_seek_while_playing_takes_effect_within_a_frame_and_keeps_the_loop_pass(
        graph, play, take):
    listener, imu = imu_listener(graph, take)
    status = Status(graph)
    frames = take.num_frames
    node = play(loop=True, rate=2.0, wait_for_subscribers=1)
    status.wait_for(lambda s: s['loop_pass'] == 1 and s['frame'] is not None and
                    s['frame'] >= 5)
    assert node.seek(3)
    after = status.wait_for(lambda s: s['frame'] == 3 and s['loop_pass'] >= 1)
    loop_pass = after['loop_pass']
    assert after['stamp_ns'] == node.origin_ns + (loop_pass * frames + 3) * FRAME_NS
    assert node.close() == 0
    stamps = [stamp_ns(m) for m in listener.messages(imu)]
    k = stamps.index(after['stamp_ns'])  # the seek's frame went out, then 4, 5, ...
    assert stamps[k + 1] - stamps[k] == FRAME_NS
    assert all(b - a == FRAME_NS for a, b in zip(stamps[:k - 1], stamps[1:k]))


def test_burst_publishes_exactly_n_frames_then_stays_paused(graph, play, take):
    listener, imu = imu_listener(graph, take)
    status = Status(graph)
    node = play(start_paused=True, wait_for_subscribers=1)
    status.wait_for(lambda s: s['paused'])
    burst = publisher(graph, UInt32, f'{NODE}/burst')
    burst.publish(UInt32(data=7))
    assert listener.wait_for(lambda r: len(r[imu]) == 7)
    assert status.wait_for(lambda s: s['frame'] == 6)['paused']
    # Still paused at frame 7: a step publishes exactly it.
    assert listener.call(f'{NODE}/step').message.startswith('stepped to frame 7')
    assert listener.wait_for(lambda r: len(r[imu]) == 8)
    assert frames_of(listener, imu, node) == list(range(8))
    assert node.stats.frames == 8


def test_burst_while_playing_is_refused(graph, play, take):
    node = play(loop=True)
    assert node.burst(5) is False
    assert node.close() == 0


def test_lock_step_waits_for_each_echo_and_counts_a_tracker_that_stops(graph, play, take):
    listener, imu = imu_listener(graph, take)
    # pace_timeout is what an echo may take: 2 s, so that only the frames never echoed time
    # out, however loaded the machine (0.2 s timed out frame 7 under two suites at once).
    node = play(pace_topic='/tracker/done', pace_timeout=2.0, rate=4.0, end_frame=14,
                start_paused=True, wait_for_subscribers=2)
    echo = publisher(graph, Header, '/tracker/done')
    answered = []

    def answer(data: bytes) -> None:  # the tracker: echoes the headers of frames 0..9 only
        header = deserialize_message(data, Imu).header
        if len(answered) < 10:
            answered.append(header)
            echo.publish(header)
    listener.node.create_subscription(Imu, imu, answer, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    assert node.resume()
    assert node.done.wait(60) and node.close() == 0
    assert listener.wait_for(lambda r: len(r[imu]) == 15)
    assert frames_of(listener, imu, node) == list(range(15))
    assert node.stats.pace_timeouts == 5  # frames 10..14 were never echoed
    assert 'timeouts' in node.stats.summary('/tracker/done')


def test_topics_and_exclude_topics_select_as_ros2_bag_play_does(graph, play, take):
    _, topics = make_topics(take)
    listener = Listener(graph, [t for t in topics if t[2] == 'frame'])
    node = play(topics=['mpi08/imu/*', '/mpi08/cam0[0-1]/*'],
                exclude_topics=['*/camera_info'], end_frame=4, wait_for_subscribers=7)
    assert node.done.wait(30) and node.close() == 0
    kept = {names.absolute(t.name) for t, keep in zip(node.stream.topics, node.selected)
            if keep}
    assert kept == {f'/mpi08/imu/{s}' for s in take.sensors.names} | {
        '/mpi08/cam00/silhouette', '/mpi08/cam01/silhouette', '/mpi08/cam00/pose',
        '/mpi08/cam01/pose', '/mpi08/cam00/silhouette/compressed',
        '/mpi08/cam01/silhouette/compressed'}  # (glob's * also matches /)
    assert listener.wait_for(lambda r: len(r['/mpi08/cam01/silhouette']) == 5)
    assert listener.count('/mpi08/cam02/silhouette') == 0
    assert listener.count('/mpi08/cam00/camera_info') == 0


def test_a_pattern_that_matches_nothing_is_an_error_naming_it(graph, take):
    from rclpy.parameter import Parameter

    with pytest.raises(OptionError, match=r"'mpi08/kamera/\*' matches no topic") as caught:
        PlaybackNode(take=take, context=graph.context, parameter_overrides=[
            Parameter('topics', value=['mpi08/kamera/*'])])
    assert caught.value.name == 'topics'


def test_only_what_is_consumed_is_decoded(graph, play, take, monkeypatch):
    decoded = []
    original = type(take).mask

    def counting(self, view, frame, out=None):
        decoded.append(view)
        return original(self, view, frame, out=out)
    monkeypatch.setattr(type(take), 'mask', counting)
    listener, imu = imu_listener(graph, take)  # IMU only
    node = play(end_frame=9, wait_for_subscribers=1)
    assert node.done.wait(30) and node.close() == 0
    assert listener.wait_for(lambda r: len(r[imu]) == 10)
    assert decoded == []  # no silhouette subscriber: no mask decoded, none published


def test_a_subscriber_that_appears_mid_take_gets_every_frame_from_then_on(graph, play, take):
    listener, imu = imu_listener(graph, take)
    status = Status(graph)
    node = play(rate=2.0, wait_for_subscribers=1)
    status.wait_for(lambda s: s['frame'] is not None and s['frame'] >= 10)
    _, topics = make_topics(take)
    late = Listener(graph, [t for t in topics if t[0] == '/mpi08/cam02/silhouette'])
    assert node.done.wait(30) and node.close() == 0
    last = node.origin_ns + (take.num_frames - 1) * FRAME_NS  # the last frame's stamp
    assert late.wait_for(lambda r: bool(r['/mpi08/cam02/silhouette']) and
                         raw_stamp_ns(r['/mpi08/cam02/silhouette'][-1][1]) == last)
    frames = frames_of(late, '/mpi08/cam02/silhouette', node)
    assert frames == list(range(frames[0], take.num_frames))  # from then on, none missed
    assert frames[0] >= 10
    image = late.messages('/mpi08/cam02/silhouette')[-1]
    np.testing.assert_array_equal(np.frombuffer(bytes(image.data), np.uint8).reshape(120, 160),
                                  take.mask(2, take.num_frames - 1))


def test_status_says_where_playback_is_on_every_change(graph, play, take):
    status = Status(graph)
    node = play(start_paused=True, start_frame=4, wait_for_subscribers=0)
    first = status.wait_for(lambda s: True)
    assert first == {'frame': None, 'paused': True, 'rate': 1.0, 'loop_pass': None,
                     'stamp_ns': None, 'next_frame': 4, 'state': 'paused'}
    node.request_step()
    stepped = status.wait_for(lambda s: s['frame'] == 4)
    assert stepped['stamp_ns'] == node.origin_ns + 4 * FRAME_NS and stepped['loop_pass'] == 0
    node.change_rate(1.1)
    assert status.wait_for(lambda s: s['rate'] == pytest.approx(1.1))
    assert node.get_parameter('rate').value == pytest.approx(1.1)  # the parameter follows
    node.resume()
    assert status.wait_for(lambda s: s['state'] == 'playing')
    assert status.wait_for(lambda s: s['state'] == 'finished')['frame'] == take.num_frames - 1


def test_the_summary_target_follows_rate_changes():
    stats = PlaybackStats(late_threshold=0.0125)
    t, times, targets = 0.0, [], []
    for k in range(40):  # 20 frames at 40 fps, then 20 at 80 fps (the rate doubled)
        fps = 40.0 if k < 20 else 80.0
        stats.record(t, t, target_fps=fps)
        times.append(t)
        targets.append(fps)
        t += 1 / fps
    gaps = np.diff(times)
    expected = float(np.sum(np.array(targets[1:]) * gaps) / np.sum(gaps))
    assert stats.target_fps() == pytest.approx(expected, rel=1e-12)
    assert 50 < expected < 60 and f'(target {expected:.2f})' in stats.summary()


def test_the_cpu_line_names_only_the_phases_that_ran(graph, play, take):
    node = play(end_frame=3)
    assert node.done.wait(30) and node.close() == 0
    assert set(node.cpu_per_frame()) <= {'decode', 'publish'}


# --- silhouette/compressed ----------------------------------------------------------------------

def compressed_listener(graph, take, view: int = 1) -> tuple[Listener, str]:
    from sensor_msgs.msg import CompressedImage

    topic = f'/mpi08/cam{view:02d}/silhouette/compressed'
    return Listener(graph, [(topic, CompressedImage, 'frame')]), topic


def test_compressed_silhouettes_go_to_their_readers_and_decode_to_the_raw_mask(graph, play,
                                                                              take):
    import cv2

    listener, topic = compressed_listener(graph, take)
    node = play(wait_for_subscribers=1)
    assert node.done.wait(30) and node.close() == 0
    assert listener.wait_for(lambda r: len(r[topic]) == take.num_frames)
    for frame, msg in enumerate(listener.messages(topic)):
        assert msg.format == 'mono8; png compressed '
        assert stamp_ns(msg) == node.origin_ns + frame * FRAME_NS
        decoded = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(decoded, take.mask(1, frame))


def test_no_png_is_made_without_a_reader_and_none_offered_with_compressed_off(graph, play,
                                                                              take, monkeypatch):
    from mpi08_ros.messages import png

    encoded = []
    original = png.Mono8Png.encode
    monkeypatch.setattr(png.Mono8Png, 'encode',
                        lambda self, mask: encoded.append(1) or original(self, mask))
    listener, imu = imu_listener(graph, take, '/mpi08/cam00/silhouette')
    node = play(end_frame=9, wait_for_subscribers=2)  # raw images read, no PNG reader
    assert node.done.wait(30) and node.close() == 0
    assert listener.wait_for(lambda r: len(r['/mpi08/cam00/silhouette']) == 10)
    assert encoded == []  # the raw topic is unaffected, and no PNG was encoded
    off = play(compressed=False, start_paused=True)
    offered = {publisher.topic_name for publisher in off.publishers}
    assert '/mpi08/cam00/silhouette' in offered
    assert not any(name.endswith('/compressed') for name in offered)
    assert off.close() == 0


@pytest.mark.parametrize('record_images', ['raw', 'compressed', 'both'])
def test_record_images_chooses_what_the_recording_holds(graph, play, take, tmp_path,
                                                       record_images):
    from mcap.reader import make_reader

    out = tmp_path / 'live.mcap'
    node = play(record=str(out), record_images=record_images, end_frame=4)
    assert node.done.wait(30) and node.close() == 0
    with open(out, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counts = summary.statistics.channel_message_counts
    by_type: dict[str, int] = {}
    for channel in summary.channels.values():
        kind = summary.schemas[channel.schema_id].name
        by_type[kind] = by_type.get(kind, 0) + counts.get(channel.id, 0)
    views = len(take.views)
    assert by_type.get('sensor_msgs/msg/Image', 0) == (0 if record_images == 'compressed'
                                                       else 5 * views)
    assert by_type.get('sensor_msgs/msg/CompressedImage', 0) == (0 if record_images == 'raw'
                                                                 else 5 * views)
