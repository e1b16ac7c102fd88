"""The playback node as a real process, heard by a real rclpy subscriber over DDS."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from mpi08_ros import open_take
from mpi08_ros.demo.synthetic import small_options, write_demo_take
from mpi08_ros.mapping.stamps import frame_stamp_ns

from ros_helpers import NODE, Listener, NodeProcess, make_topics, stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope='module')
def take_dir(tmp_path_factory):
    """A 40-frame, 4-view take (1 s at 40 fps)."""
    return write_demo_take(tmp_path_factory.mktemp('node_take'), small_options(frames=40))


@pytest.fixture(scope='module')
def take(take_dir):
    return open_take(take_dir)


@pytest.fixture
def run(ros_env, tmp_path):
    """Start nodes and listeners; everything is stopped at the end of the test."""
    started = []

    def start_node(**parameters) -> NodeProcess:
        node = NodeProcess(ros_env, tmp_path, **parameters)
        started.append(node)
        return node

    def listen(topics, name='listener') -> Listener:
        listener = Listener(ros_env, topics, name)
        started.append(listener)
        return listener

    start_node.env = ros_env
    yield start_node, listen
    for thing in reversed(started):
        thing.close()


def frame_topics(topics):
    return [name for name, _, role in topics if role == 'frame']


def start_and_resume(run, take_dir, take, **parameters):
    start_node, listen = run
    stream, topics = make_topics(take, parameters.get('publish_clock', False))
    node = start_node(take_dir=take_dir, start_paused=True, **parameters)
    listener = listen(topics)
    listener.wait_matched(frame_topics(topics))
    response = listener.call(f'{NODE}/resume')
    assert response.success, response.message
    return node, listener, stream, topics


def test_every_frame_on_every_topic_once_in_order_with_dataset_contents(run, take_dir, take):
    node, listener, stream, topics = start_and_resume(run, take_dir, take)
    assert node.wait(30) == 0, node.log
    n = take.num_frames
    assert listener.wait_for(lambda r: all(len(r[t]) >= n for t in frame_topics(topics)))
    time.sleep(0.2)
    by_topic = {name: listener.messages(name) for name in frame_topics(topics)}
    assert {name: len(msgs) for name, msgs in by_topic.items()} == {
        name: n for name in frame_topics(topics)}
    origin = stamp_ns(by_topic[frame_topics(topics)[0]][0])
    for k in range(n):
        stamps = {stamp_ns(msgs[k]) for msgs in by_topic.values()}
        assert stamps == {origin + k * 25_000_000}, k  # one stamp per frame, exact 1/fps steps
    # Contents: the wire bytes equal what the dataset layer maps frame k to.
    raw = {name: listener.raw(name) for name in frame_topics(topics)}
    for k in (0, 17, n - 1):
        expected = stream.frame_messages(k, frame_stamp_ns(origin, k, 0, take.fps))
        for index, data in expected:
            name = '/' + stream.topics[index].name
            assert raw[name][k] == data, (name, k)
    image = by_topic['/mpi08/cam02/silhouette'][9]
    np.testing.assert_array_equal(np.frombuffer(bytes(image.data), np.uint8).reshape(120, 160),
                                  take.mask(2, 9))
    imu = by_topic['/mpi08/imu/chest_neck'][9]
    assert [imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z] == \
        list(take.sensors.quaternions[9, 2])
    assert 'played 40 frames' in node.log


def test_latched_topics_reach_a_late_subscriber(run, take_dir, take):
    start_node, listen = run
    stream, topics = make_topics(take)
    node = start_node(take_dir=take_dir, start_paused=True)
    early = listen(topics)
    early.wait_matched(frame_topics(topics))
    time.sleep(0.5)
    latched = [(name, cls, role) for name, cls, role in topics if role == 'latched']
    late = listen(latched, name='late_listener')
    assert late.wait_for(lambda r: all(len(r[name]) == 1 for name, _, _ in latched)), \
        {name: late.count(name) for name, _, _ in latched}
    mesh = late.messages('/mpi08/mesh')[0]
    assert len(mesh.points) == 3 * take.mesh.num_faces
    pose = late.messages('/mpi08/cam01/pose')[0]
    centre = take.cameras[1].centre * 0.001
    np.testing.assert_allclose([pose.pose.position.x, pose.pose.position.y,
                                pose.pose.position.z], centre, atol=1e-9)
    node.signal(signal.SIGTERM)
    assert node.wait(20) == 0


def test_pause_step_resume(run, take_dir, take):
    start_node, listen = run
    stream, topics = make_topics(take)
    imu = '/mpi08/imu/lknee_lankle'
    node = start_node(take_dir=take_dir, start_paused=True)
    listener = listen(topics)
    listener.wait_matched(frame_topics(topics))
    time.sleep(0.3)
    assert listener.count(imu) == 0  # paused: nothing yet
    for k in range(3):
        response = listener.call(f'{NODE}/step')
        assert response.success and f'stepped to frame {k}' in response.message
    assert listener.wait_for(lambda r: len(r[imu]) == 3)
    time.sleep(0.3)
    assert listener.count(imu) == 3  # still paused after stepping
    assert listener.call(f'{NODE}/pause').success is False  # already paused
    assert listener.call(f'{NODE}/resume').success
    assert listener.wait_for(lambda r: len(r[imu]) >= 10)
    response = listener.call(f'{NODE}/pause')
    assert response.success and 'paused at frame' in response.message
    time.sleep(0.2)
    held = listener.count(imu)
    time.sleep(0.4)
    assert listener.count(imu) == held < take.num_frames
    assert listener.call(f'{NODE}/step').success
    assert listener.call(f'{NODE}/toggle_paused').message.startswith('resumed')
    assert node.wait(20) == 0
    time.sleep(0.2)
    stamps = [stamp_ns(m) for m in listener.messages(imu)]
    assert len(stamps) == take.num_frames
    assert np.all(np.diff(stamps) == 25_000_000)


def test_step_when_not_paused_fails(run, take_dir, take):
    node, listener, _, _ = start_and_resume(run, take_dir, take, loop=True)
    response = listener.call(f'{NODE}/step')
    assert response.success is False and 'paused' in response.message
    node.signal(signal.SIGINT)
    assert node.wait(20) == 0


def test_rate_four_is_four_times_faster(run, take_dir, take):
    node, listener, _, _ = start_and_resume(run, take_dir, take, rate=4.0)
    assert node.wait(30) == 0, node.log
    imu = '/mpi08/imu/chest_neck'
    assert listener.wait_for(lambda r: len(r[imu]) == take.num_frames)
    times = listener.times(imu)
    span = times[-1] - times[0]
    assert span == pytest.approx((take.num_frames - 1) / 160.0, rel=0.25)


def test_rate_parameter_change_while_running(run, take_dir, take):
    start_node, listen = run
    _, topics = make_topics(take)
    node = start_node(take_dir=take_dir, start_paused=True, rate=0.25)
    listener = listen(topics)
    listener.wait_matched(frame_topics(topics))
    client = listener.node.create_client(SetParameters, f'{NODE}/set_parameters')
    assert client.wait_for_service(timeout_sec=10)
    request = SetParameters.Request(parameters=[ParameterMsg(
        name='rate', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=8.0))])
    future = client.call_async(request)
    while not future.done():
        time.sleep(0.01)
    assert future.result().results[0].successful
    bad = SetParameters.Request(parameters=[ParameterMsg(
        name='rate', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-2.0))])
    future = client.call_async(bad)
    while not future.done():
        time.sleep(0.01)
    assert not future.result().results[0].successful
    began = time.monotonic()
    assert listener.call(f'{NODE}/resume').success
    imu = '/mpi08/imu/chest_neck'
    assert listener.wait_for(lambda r: len(r[imu]) == take.num_frames)
    # 40 frames at 0.25x would take 4 s; at 8x they take 0.12 s.
    assert time.monotonic() - began < 2.0
    times = listener.times(imu)
    assert times[-1] - times[0] == pytest.approx(39 / 320, abs=0.1)
    assert node.wait(30) == 0
    assert 'rate set to 8' in node.log


def test_views_and_frame_range_select(run, take_dir, take):
    start_node, listen = run
    _, topics = make_topics(take)
    node = start_node(take_dir=take_dir, start_paused=True, views=[1, 3], start_frame=5,
                      end_frame=9)
    listener = listen(topics)
    listener.wait_matched(['/mpi08/cam01/silhouette', '/mpi08/imu/chest_neck'])
    assert listener.call(f'{NODE}/resume').success
    assert node.wait(30) == 0, node.log
    time.sleep(0.3)
    assert listener.count('/mpi08/cam00/silhouette') == 0
    assert listener.count('/mpi08/cam02/camera_info') == 0
    images = listener.messages('/mpi08/cam03/silhouette')
    assert len(images) == 5
    for k, image in enumerate(images):
        np.testing.assert_array_equal(
            np.frombuffer(bytes(image.data), np.uint8).reshape(120, 160), take.mask(3, 5 + k))
    imus = listener.messages('/mpi08/imu/rknee_rankle')
    assert [m.orientation.w for m in imus] == list(take.sensors.quaternions[5:10, 1, 0])


def test_clock_is_published_before_each_frame(run, take_dir, take):
    node, listener, _, _ = start_and_resume(run, take_dir, take, publish_clock=True)
    assert node.wait(30) == 0
    assert listener.wait_for(lambda r: len(r['/mpi08/imu/chest_neck']) == take.num_frames)
    time.sleep(0.2)
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in listener.messages('/clock')]
    stamps = [stamp_ns(m) for m in listener.messages('/mpi08/imu/chest_neck')]
    assert set(clocks) <= set(stamps) and len(clocks) >= take.num_frames // 2  # best effort
    assert clocks == sorted(clocks) and clocks[0] > 0


def test_loop_continues_the_time_line(run, take_dir, take):
    node, listener, _, _ = start_and_resume(run, take_dir, take, loop=True, rate=4.0)
    imu = '/mpi08/imu/chest_neck'
    assert listener.wait_for(lambda r: len(r[imu]) >= 2 * take.num_frames + 5, timeout=30)
    node.signal(signal.SIGINT)
    assert node.wait(20) == 0
    stamps = [stamp_ns(m) for m in listener.messages(imu)]
    assert np.all(np.diff(stamps) == 25_000_000)
    orientations = [m.orientation.w for m in listener.messages(imu)]
    assert orientations[take.num_frames] == orientations[0]  # the second pass starts over


def test_wait_for_subscribers_holds_the_first_frame(run, take_dir, take):
    start_node, listen = run
    _, topics = make_topics(take)
    node = start_node(take_dir=take_dir, wait_for_subscribers=1)
    time.sleep(2.0)
    assert node.process.poll() is None  # still waiting
    listener = listen(topics)
    assert node.wait(30) == 0, node.log
    assert listener.wait_for(lambda r: len(r['/mpi08/cam00/silhouette']) == take.num_frames)


def test_sigint_stops_cleanly_with_exit_0(run, take_dir, take):
    node, listener, _, _ = start_and_resume(run, take_dir, take, loop=True)
    assert listener.wait_for(lambda r: len(r['/mpi08/imu/chest_neck']) > 5)
    node.signal(signal.SIGINT)
    assert node.wait(20) == 0
    assert 'played' in node.log and 'Traceback' not in node.log


@pytest.mark.parametrize('parameters, words', [
    ({'rate': -1.0}, 'rate'),
    ({'orientations': 'bogus'}, 'orientations'),
    ({'start_frame': 9, 'end_frame': 3}, 'end_frame'),
    ({'end_frame': 400}, 'end_frame'),
    ({'rle_layout': 'Z'}, 'rle_layout'),
    ({'rate': 'fast'}, 'rate'),
])
def test_bad_parameters_exit_1_naming_the_parameter(run, take_dir, parameters, words):
    start_node, _ = run
    node = start_node(take_dir=take_dir, **parameters)
    assert node.wait(30) == 1
    assert f'parameter {words}' in node.log, node.log
    assert 'Traceback' not in node.log


def test_invalid_take_exits_1_with_the_dataset_error(run, tmp_path, take_dir):
    import shutil

    broken = tmp_path / 'broken'
    shutil.copytree(take_dir, broken)
    (broken / 'PriorFiles' / 'SensorOrisTaSa_demo_walk_01.dat').write_text('Numframes: 3\n')
    start_node, _ = run
    node = start_node(take_dir=broken)
    assert node.wait(30) == 1
    assert 'SensorOrisTaSa_demo_walk_01.dat:1:' in node.log and 'Traceback' not in node.log


def test_params_yaml_file(run, take_dir, take, tmp_path):
    import subprocess

    from ros_helpers import BIN

    params = tmp_path / 'params.yaml'
    text = (Path(__file__).resolve().parents[1] / 'config' / 'playback.yaml').read_text()
    params.write_text(text.replace('take_dir: ""', f'take_dir: "{take_dir}"')
                      .replace('views: [0, 1, 2, 3]', 'views: [2]')
                      .replace('end_frame: -1', 'end_frame: 4')
                      .replace('rate: 1.0', 'rate: 4.0'))
    start_node, listen = run
    result = subprocess.run([str(BIN / 'playback'), '--ros-args', '--params-file', str(params)],
                            env=start_node.env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'frames 0..4 of 40 at 40 fps x 4, views [2]' in result.stderr + result.stdout


def test_empty_take_dir_plays_the_built_in_demo_take(run, tmp_path):
    import subprocess

    from ros_helpers import BIN

    start_node, _ = run
    env = dict(start_node.env, XDG_CACHE_HOME=str(tmp_path / 'cache'))
    result = subprocess.run([str(BIN / 'playback'), '--ros-args', '-p', 'end_frame:=3', '-p',
                             'rate:=4.0'], env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    log = result.stdout + result.stderr
    demo = tmp_path / 'cache' / 'mpi08_ros'
    assert f'take_dir is empty: playing the built-in demo take in {demo}' in log
    assert 'played 4 frames' in log
    (cached,) = demo.iterdir()
    assert open_take(cached).views == (0, 1, 2, 3)
