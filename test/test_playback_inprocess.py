"""The playback node in-process (a private context, rclpy's idiom): parameters,
services, scheduling and what a subscriber receives over real DDS.

Every test that needs every frame waits on the node's own ``wait_for_subscribers``:
subscriptions its publishers report matched, not the subscriber's view.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from mpi08_ros import open_take
from mpi08_ros.errors import OptionError
from mpi08_ros.messages import names
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.nodes.playback.node import PlaybackNode

from domains import next_domain_id
from ros_helpers import (
    NODE,
    Graph,
    Listener,
    frame_topic_names,
    make_topics,
    nodes_started_in,
    stamp_ns,
)

pytestmark = [pytest.mark.ros]
FRAME_NS = 25_000_000


@pytest.fixture
def graph():
    graph = Graph(next_domain_id())
    yield graph
    graph.close()


@pytest.fixture
def play(graph, take):
    """Start a PlaybackNode in the graph: ``play(rate=4.0, ...)`` (parameter overrides)."""
    def build(overrides, use_take=True) -> PlaybackNode:
        return PlaybackNode(take=take if use_take else None, context=graph.context,
                            parameter_overrides=overrides)
    yield from nodes_started_in(graph, build)


def listen(graph, take, **stream_options):
    stream, topics = make_topics(take, **stream_options)
    return stream, topics, Listener(graph, topics)


def test_every_frame_on_every_topic_once_in_order_with_dataset_contents(graph, play, take):
    stream, topics, listener = listen(graph, take)
    node = play(wait_for_subscribers=listener.frame_subscriptions)
    assert node.done.wait(30) and node.close() == 0
    n = take.num_frames
    assert listener.wait_for(lambda r: all(len(r[t]) >= n for t in frame_topic_names(topics)))
    by_topic = {name: listener.messages(name) for name in frame_topic_names(topics)}
    assert {name: len(msgs) for name, msgs in by_topic.items()} == {
        name: n for name in frame_topic_names(topics)}
    origin = stamp_ns(by_topic[frame_topic_names(topics)[0]][0])
    for k in range(n):
        stamps = {stamp_ns(msgs[k]) for msgs in by_topic.values()}
        assert stamps == {origin + k * FRAME_NS}, k  # one stamp per frame, exact 1/fps steps
    # Contents: the wire bytes equal what the dataset layer maps frame k to.
    raw = {name: listener.raw(name) for name in frame_topic_names(topics)}
    for k in (0, 17, n - 1):
        for index, data in TakeStream(take, origin_ns=origin).frame_messages(k):
            name = names.absolute(stream.topics[index].name)
            if name in raw:  # all but /tf where tf2_msgs is not installed
                assert raw[name][k] == data, (name, k)
    image = by_topic['/mpi08/cam02/silhouette'][9]
    np.testing.assert_array_equal(np.frombuffer(bytes(image.data), np.uint8).reshape(120, 160),
                                  take.mask(2, 9))
    imu = by_topic['/mpi08/imu/upper_back'][9]
    assert [imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z] == \
        list(take.world.quaternions_wxyz(take.sensors.quaternions[9, 2]))
    assert node.stats.frames == n


def test_latched_topics_reach_a_late_subscriber(graph, play, take):
    node = play(start_paused=True)
    _, topics = make_topics(take)
    latched = [(name, cls, role) for name, cls, role in topics if role == 'latched']
    late = Listener(graph, latched, name='late_listener')
    assert late.wait_for(lambda r: all(len(r[name]) == 1 for name, _, _ in latched)), \
        {name: late.count(name) for name, _, _ in latched}
    mesh = late.messages('/mpi08/mesh')[0]
    assert len(mesh.points) == 3 * take.mesh.num_faces
    pose = late.messages('/mpi08/cam01/pose')[0]
    np.testing.assert_allclose([pose.pose.position.x, pose.pose.position.y,
                                pose.pose.position.z], take.world.points(take.cameras[1].centre),
                               atol=1e-9)
    assert node.stats.frames == 0  # paused all along


def test_pause_step_resume(graph, play, take):
    _, _, listener = listen(graph, take)
    imu = '/mpi08/imu/left_shin'
    node = play(start_paused=True, wait_for_subscribers=listener.frame_subscriptions)
    for k in range(3):
        response = listener.call(f'{NODE}/step')
        assert response.success and f'stepped to frame {k}' in response.message
    assert listener.wait_for(lambda r: len(r[imu]) == 3)
    assert node.scheduler.paused and node.stats.frames == 3  # still paused after stepping
    assert listener.call(f'{NODE}/pause').success is False  # already paused
    assert listener.call(f'{NODE}/resume').success
    assert listener.wait_for(lambda r: len(r[imu]) >= 10)
    response = listener.call(f'{NODE}/pause')
    assert response.success and 'paused at frame' in response.message
    held = node.stats.frames
    time.sleep(0.3)  # nothing may come while paused
    assert node.stats.frames == held < take.num_frames
    assert listener.call(f'{NODE}/step').success
    assert listener.call(f'{NODE}/toggle_paused').message.startswith('resumed')
    assert node.done.wait(20) and node.close() == 0
    assert listener.wait_for(lambda r: len(r[imu]) == take.num_frames)
    stamps = [stamp_ns(m) for m in listener.messages(imu)]
    assert np.all(np.diff(stamps) == FRAME_NS)


def test_step_when_not_paused_fails(graph, play, take):
    node = play(loop=True)
    listener = Listener(graph, [])
    response = listener.call(f'{NODE}/step')
    assert response.success is False and 'paused' in response.message
    assert node.close() == 0


def test_rate_four_and_a_pause_that_is_not_counted_as_playing(graph, play, take):
    # How fast frames come at a rate is the scheduler's arithmetic (test_playback_config)
    # and a figure of make bench; here: the node plays at that rate, every frame, and the
    # frame after a pause does not count the pause as playing time.
    _, _, listener = listen(graph, take)
    imu = '/mpi08/imu/upper_back'
    node = play(rate=4.0, start_paused=True, wait_for_subscribers=listener.frame_subscriptions)
    assert node.scheduler.rate == 4.0
    for _ in range(3):  # stepped frames are not played on schedule either
        assert listener.call(f'{NODE}/step').success
    assert listener.call(f'{NODE}/resume').success
    assert node.done.wait(30) and node.close() == 0
    assert listener.wait_for(lambda r: len(r[imu]) == take.num_frames)
    assert node.stats.frames == take.num_frames
    # Continuous gaps: only between the frames after the resume, its first excluded.
    assert node.stats.intervals == take.num_frames - 4


def test_rate_parameter_change_while_running(graph, play, take):
    _, _, listener = listen(graph, take)
    node = play(start_paused=True, rate=0.25, wait_for_subscribers=listener.frame_subscriptions)

    def set_rate(value: float) -> bool:
        request = SetParameters.Request(parameters=[ParameterMsg(
            name='rate', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                              double_value=value))])
        response = listener.call(f'{NODE}/set_parameters', service_type=SetParameters,
                                 request=request)
        return response.results[0].successful

    assert set_rate(8.0)
    assert not set_rate(-2.0) and node.scheduler.rate == 8.0
    assert listener.call(f'{NODE}/resume').success
    imu = '/mpi08/imu/upper_back'
    assert listener.wait_for(lambda r: len(r[imu]) == take.num_frames)
    assert node.done.wait(20) and node.close() == 0
    assert node.scheduler.rate == 8.0


def test_views_and_frame_range_select(graph, play, take, take_dir):
    _, topics = make_topics(take)
    wanted = [t for t in topics if t[0].startswith(('/mpi08/cam01', '/mpi08/cam03', '/mpi08/imu'))]
    listener = Listener(graph, wanted + [t for t in topics if t[0] == '/mpi08/cam00/silhouette'])
    node = play(use_take=False, take_dir=str(take_dir), views=[1, 3], start_frame=5,
                end_frame=9, wait_for_subscribers=len(frame_topic_names(wanted)))
    assert node.take.views == (1, 3)
    assert node.done.wait(30) and node.close() == 0
    assert listener.wait_for(lambda r: len(r['/mpi08/cam03/silhouette']) == 5)
    assert listener.count('/mpi08/cam00/silhouette') == 0
    for k, image in enumerate(listener.messages('/mpi08/cam03/silhouette')):
        np.testing.assert_array_equal(
            np.frombuffer(bytes(image.data), np.uint8).reshape(120, 160), take.mask(3, 5 + k))
    imus = listener.messages('/mpi08/imu/right_shin')
    assert [m.orientation.w for m in imus] == list(
        take.world.quaternions_wxyz(take.sensors.quaternions[5:10, 1])[:, 0])


def test_clock_is_published_before_each_frame(graph, play, take):
    _, topics = make_topics(take, publish_clock=True)
    listener = Listener(graph, topics)
    node = play(publish_clock=True, wait_for_subscribers=listener.frame_subscriptions)
    assert node.done.wait(30) and node.close() == 0
    assert listener.wait_for(lambda r: len(r['/mpi08/imu/upper_back']) == take.num_frames)
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in listener.messages('/clock')]
    stamps = [stamp_ns(m) for m in listener.messages('/mpi08/imu/upper_back')]
    assert set(clocks) <= set(stamps) and len(clocks) >= take.num_frames // 2  # best effort
    assert clocks == sorted(clocks) and clocks[0] > 0


def test_loop_continues_the_time_line(graph, play, take):
    _, _, listener = listen(graph, take)
    imu = '/mpi08/imu/upper_back'
    node = play(loop=True, rate=4.0, wait_for_subscribers=listener.frame_subscriptions)
    assert listener.wait_for(lambda r: len(r[imu]) >= 2 * take.num_frames + 5, timeout=30)
    assert node.close() == 0
    stamps = [stamp_ns(m) for m in listener.messages(imu)]
    assert np.all(np.diff(stamps) == FRAME_NS)
    orientations = [m.orientation.w for m in listener.messages(imu)]
    assert orientations[take.num_frames] == orientations[0]  # the second pass starts over


def test_wait_for_subscribers_counts_matched_subscriptions_on_every_frame_topic(graph, play,
                                                                                take):
    _, topics = make_topics(take)
    imus = [t for t in topics if '/imu/' in t[0]]
    node = play(wait_for_subscribers=len(imus) + 1, wait_for_subscribers_timeout=60.0)
    first = Listener(graph, imus)
    deadline = time.monotonic() + 20
    while node.matched_subscriptions() < len(imus):
        assert time.monotonic() < deadline
        time.sleep(0.01)
    time.sleep(0.3)
    assert node.stats.frames == 0  # one subscription short: still waiting
    second = Listener(graph, [t for t in topics if t[0] == '/mpi08/cam00/silhouette'])
    assert node.done.wait(30) and node.close() == 0
    assert second.wait_for(lambda r: len(r['/mpi08/cam00/silhouette']) == take.num_frames)
    assert first.wait_for(lambda r: len(r['/mpi08/imu/upper_back']) == take.num_frames)


@pytest.mark.parametrize('parameters, name', [
    ({'rate': -1.0}, 'rate'),
    ({'rate': 0.0005}, 'rate'),
    ({'orientations': 'bogus'}, 'orientations'),
    ({'start_frame': 9, 'end_frame': 3}, 'end_frame'),
    ({'end_frame': 400}, 'end_frame'),
    ({'rle_layout': 'Z'}, 'rle_layout'),
    ({'rate': 'fast'}, 'rate'),
    ({'up_axis': True}, 'up_axis'),
    ({'views': [9]}, 'views'),
])
def test_bad_parameters_raise_an_option_error_naming_the_parameter(graph, take_dir, parameters,
                                                                   name):
    overrides = [Parameter(key, value=value) for key, value in parameters.items()]
    with pytest.raises(OptionError) as caught:
        PlaybackNode(context=graph.context, parameter_overrides=overrides + [
            Parameter('take_dir', value=str(take_dir))])
    assert caught.value.name == name, caught.value


def test_a_bare_y_on_the_command_line_is_reported_with_the_allowed_values(take_dir):
    graph = Graph(next_domain_id(), args=['--ros-args', '-p', 'up_axis:=y', '-p',
                                     f'take_dir:={take_dir}'])
    try:
        with pytest.raises(OptionError) as caught:
            PlaybackNode(context=graph.context)
    finally:
        graph.close()
    assert caught.value.name == 'up_axis'
    assert 'expected one of' in caught.value.problem and 'bool' in caught.value.problem


@pytest.mark.parametrize('value', ['y_up', 'z_up'])
def test_up_axis_values_from_the_command_line(take_dir, value):
    graph = Graph(next_domain_id(), args=['--ros-args', '-p', f'up_axis:={value}', '-p',
                                     f'take_dir:={take_dir}', '-p', 'frame_prefix:=left_'])
    try:
        node = graph.add(PlaybackNode(context=graph.context))
        assert node.take.world.up_axis == value and node.stream.frames.world == 'left_world'
        assert node.get_parameter('up_axis').value == value
    finally:
        graph.close()


def test_params_yaml_file(take_dir, tmp_path):
    params = tmp_path / 'params.yaml'
    text = (Path(__file__).resolve().parents[1] / 'config' / 'playback.yaml').read_text()
    params.write_text(text.replace('take_dir: ""', f'take_dir: "{take_dir}"')
                      .replace('views: [0, 1, 2, 3]', 'views: [2]')
                      .replace('end_frame: -1', 'end_frame: 4')
                      .replace('rate: 1.0', 'rate: 4.0'))
    graph = Graph(next_domain_id(), args=['--ros-args', '--params-file', str(params)])
    try:
        node = graph.add(PlaybackNode(context=graph.context))
        assert node.take.views == (2,) and (node.start_frame, node.end_frame) == (0, 4)
        assert node.config.rate == 4.0
        node.start()
        assert node.done.wait(30) and node.close() == 0
        assert node.stats.frames == 5
    finally:
        graph.close()


def test_empty_take_dir_plays_the_built_in_demo_take(graph, tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'cache'))
    node = graph.add(PlaybackNode(context=graph.context, parameter_overrides=[
        Parameter('end_frame', value=3), Parameter('rate', value=4.0)]))
    node.start()
    assert node.done.wait(60) and node.close() == 0
    assert node.stats.frames == 4
    (cached,) = (tmp_path / 'cache' / 'mpi08_ros').iterdir()
    assert node.take.files.root == cached and open_take(cached).views == (0, 1, 2, 3)


def test_rig_and_take_info_are_latched_for_any_late_subscriber(graph, play, take):
    import json

    node = play(start_paused=True, start_frame=3)
    _, topics = make_topics(take)
    latched = [t for t in topics if t[0] in ('/mpi08/cameras', '/mpi08/take_info')]
    late = Listener(graph, latched, name='rviz_like')
    assert late.wait_for(lambda r: all(len(r[name]) == 1 for name, _, _ in latched))
    markers = late.messages('/mpi08/cameras')[0].markers
    assert sorted(m.id for m in markers if m.ns == 'mpi08_cameras/frustum') == list(take.views)
    info = json.loads(late.messages('/mpi08/take_info')[0].data)
    assert info['first_frame'] == 3 and info['stamp_origin_ns'] == node.origin_ns
    assert info['views'][0]['silhouette_topic'] == '/mpi08/cam00/silhouette'
    # The first played frame is stamped with the node's clock at start (the stamp rule).
    assert node.stream.stamp_ns(3) == info['stamp_origin_ns'] + 3 * FRAME_NS


def test_clock_keeps_coming_at_10_hz_with_the_frozen_time_while_paused(graph, play, take):
    _, topics = make_topics(take, publish_clock=True)
    listener = Listener(graph, topics)
    node = play(publish_clock=True, start_paused=True,
                wait_for_subscribers=listener.frame_subscriptions)
    for _ in range(3):
        assert listener.call(f'{NODE}/step').success
    assert listener.wait_for(lambda r: len(r['/mpi08/imu/upper_back']) == 3)
    before = listener.count('/clock')
    # Paused: ticks keep coming (10 Hz, best effort), all with the frozen time.
    assert listener.wait_for(lambda r: len(r['/clock']) >= before + 3)
    ticks = listener.messages('/clock')[before:]
    times = {m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in ticks}
    assert len(times) == 1  # frozen
    last_frame = stamp_ns(listener.messages('/mpi08/imu/upper_back')[-1])
    assert last_frame <= times.pop() < last_frame + FRAME_NS
    assert node.close() == 0
