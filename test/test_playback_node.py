"""The playback node as a real process: what needs a process -- exit codes, one-line
errors from the real command line, signals, and DDS between processes.

(Parameters, services and scheduling are tested in-process in
test_playback_inprocess.py.)
"""

from __future__ import annotations

import signal

import pytest

from mpi08_ros.messages import names
from mpi08_ros.messages.take_stream import TakeStream

from ros_helpers import Listener, NodeProcess, frame_topic_names, make_topics, stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]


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

    yield start_node, listen
    for thing in reversed(started):
        thing.close()


def test_every_frame_reaches_a_subscriber_in_another_process(run, take_dir, take):
    start_node, listen = run
    stream, topics = make_topics(take)
    listener = listen(topics)
    node = start_node(take_dir=take_dir, wait_for_subscribers=listener.frame_subscriptions)
    assert node.wait(60) == 0, node.log
    n = take.num_frames
    assert listener.wait_for(lambda r: all(len(r[t]) == n for t in frame_topic_names(topics)))
    raw = {name: listener.raw(name) for name in frame_topic_names(topics)}
    origin = stamp_ns(listener.messages('/mpi08/imu/upper_back')[0])
    for k in (0, n - 1):
        for index, data in TakeStream(take, origin_ns=origin).frame_messages(k):
            name = names.absolute(stream.topics[index].name)
            if name in raw:  # all but /tf where tf2_msgs is not installed
                assert raw[name][k] == data, (name, k)
    assert 'played 40 frames' in node.log


def test_sigint_stops_cleanly_with_exit_0(run, take_dir, take):
    start_node, listen = run
    _, topics = make_topics(take)
    listener = listen(topics)
    node = start_node(take_dir=take_dir, loop=True,
                      wait_for_subscribers=listener.frame_subscriptions)
    assert listener.wait_for(lambda r: len(r['/mpi08/imu/upper_back']) > 5)
    node.signal(signal.SIGINT)
    assert node.wait(20) == 0
    assert 'played' in node.log and 'Traceback' not in node.log


def error_lines(log: str) -> list[str]:
    return [line for line in log.splitlines() if '[ERROR]' in line]


@pytest.mark.parametrize('parameters, line', [
    ({'up_axis': 'y'}, 'parameter up_axis: expected one of z_up, y_up, got true (YAML read the '
                       'value as a bool'),
    ({'rate': 0.0005}, 'parameter rate: must be >= 0.001, got 0.0005'),
    ({'orientations': 'bogus'}, "parameter orientations: 'bogus' is not one of calibrated, "
                                'global, aligned'),
    ({'start_frame': 9, 'end_frame': 3}, 'parameter end_frame: 3 is before start_frame 9'),
    ({'rate': 'fast'}, "parameter rate: expected a number, got 'fast'"),
])
def test_bad_parameters_exit_1_with_one_line_naming_the_parameter(run, take_dir, parameters,
                                                                  line):
    start_node, _ = run
    node = start_node(take_dir=take_dir, **parameters)
    assert node.wait(30) == 1
    errors = error_lines(node.log)
    assert len(errors) == 1 and line in errors[0], node.log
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


@pytest.mark.parametrize('target, words', [
    ('missing/dir/live.mcap', 'cannot write {out}: the directory {out_parent} does not exist'),
    ('a_directory', 'cannot write {out}: it is a directory'),
])
def test_record_to_a_bad_path_exits_1_with_one_line(run, take_dir, tmp_path, target, words):
    (tmp_path / 'a_directory').mkdir()
    out = tmp_path / target
    start_node, _ = run
    node = start_node(take_dir=take_dir, record=out)
    assert node.wait(30) == 1
    errors = error_lines(node.log)
    expected = words.format(out=out, out_parent=out.parent)
    assert len(errors) == 1 and expected in errors[0], node.log
    assert 'Traceback' not in node.log


@pytest.mark.parametrize('victim', ['Silhouettes/MPI_demo_walk_01_40_02.mat',
                                    'InputFiles/MeshModel.dat'])
def test_record_onto_a_file_of_the_take_is_refused(run, take_dir, tmp_path, victim):
    import shutil

    root = tmp_path / 'take'
    shutil.copytree(take_dir, root)
    target = root / victim
    before = target.read_bytes()
    link = tmp_path / 'link.mcap'
    link.symlink_to(target)
    start_node, _ = run
    for out in (target, link):
        node = start_node(take_dir=root, record=out)
        assert node.wait(30) == 1
        errors = error_lines(node.log)
        assert len(errors) == 1 and f'refusing to write {out}' in errors[0] and \
            str(target) in errors[0], node.log
    assert target.read_bytes() == before
