"""record:=PATH: the MCAP holds exactly what was published, also when cut short."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from mpi08_ros import open_take
from mpi08_ros.demo.synthetic import small_options, write_demo_take

from ros_helpers import Listener, NodeProcess, make_topics, stamp_ns

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope='module')
def take_dir(tmp_path_factory):
    return write_demo_take(tmp_path_factory.mktemp('record_take'), small_options(frames=40))


def read(path):
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        records = list(reader.iter_decoded_messages())
    topics = {}
    for _, channel, message, msg in records:
        topics.setdefault(channel.topic, []).append((message, msg))
    return summary, topics


def test_recording_holds_exactly_the_published_bytes(ros_env, tmp_path, take_dir):
    take = open_take(take_dir)
    _, topics = make_topics(take)
    out = tmp_path / 'live.mcap'
    listener = Listener(ros_env, topics)
    wall_before = time.time_ns()
    node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, record=out,
                       record_compression='lz4',
                       wait_for_subscribers=listener.frame_subscriptions)
    try:
        frame_topics = [name for name, _, role in topics if role == 'frame']
        assert node.wait(30) == 0, node.log
        assert listener.wait_for(lambda r: all(len(r[t]) == take.num_frames
                                               for t in frame_topics))
        wall_after = time.time_ns()
        assert f'to {out}' in node.log
        summary, recorded = read(out)
        assert summary.statistics.message_count == sum(len(v) for v in recorded.values())
        assert {index.compression for index in summary.chunk_indexes} == {'lz4'}
        for name in frame_topics:
            received = listener.raw(name)
            stored = [message.data for message, _ in recorded[name]]
            assert len(stored) == take.num_frames
            assert stored == received, name  # recorded == published == on the wire
        log_times = [message.log_time for message, _ in recorded['/mpi08/cam03/silhouette']]
        assert log_times == sorted(log_times)
        assert wall_before <= log_times[0] and log_times[-1] <= wall_after  # publish time
        stamps = [stamp_ns(msg) for _, msg in recorded['/mpi08/cam03/silhouette']]
        assert np.all(np.diff(stamps) == 25_000_000)  # header stamps stay dataset time
        assert len(recorded['/mpi08/mesh']) == 1
        # The full TF tree and the rig are recorded even where tf2_msgs is not installed.
        for latched in ('/tf_static', '/mpi08/cameras', '/mpi08/take_info'):
            assert len(recorded[latched]) == 1, latched
        tf = recorded['/tf']
        assert len(tf) == take.num_frames
        assert [stamp_ns(t) for _, m in tf for t in m.transforms[:1]] == stamps
    finally:
        listener.close()
        node.close()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_interrupted_recording_is_a_valid_mcap_with_frames_0_to_k(ros_env, tmp_path, take_dir,
                                                                 signum):
    take = open_take(take_dir)
    _, topics = make_topics(take)
    imu = [t for t in topics if t[0] == '/mpi08/imu/upper_back']
    listener = Listener(ros_env, imu)
    out = tmp_path / 'cut.mcap'
    node = NodeProcess(ros_env, tmp_path, take_dir=take_dir, record=out, rate=0.25,
                       wait_for_subscribers=1)
    try:
        # 10 frames/s: the 40 frames take 4 s; stop once a few have gone out.
        assert listener.wait_for(lambda r: len(r['/mpi08/imu/upper_back']) >= 5)
        node.signal(signum)
        assert node.wait(20) == 0, node.log
        summary, recorded = read(out)  # opens, indexed, with a summary
        assert summary is not None and summary.chunk_indexes
        counts = {name: len(v) for name, v in recorded.items()}
        frame_counts = {counts[name] for name in counts if '/imu/' in name or name == '/tf' or
                        name.endswith(('/camera_info', '/silhouette'))}
        assert len(frame_counts) == 1  # the current frame was finished on every topic
        k = frame_counts.pop()
        assert 0 < k < take.num_frames
        images = recorded['/mpi08/cam00/silhouette']
        for index, (_, image) in enumerate(images):  # frames 0..k-1, exactly
            np.testing.assert_array_equal(
                np.frombuffer(bytes(image.data), np.uint8).reshape(120, 160),
                take.mask(0, index))
        assert not out.with_name(out.name + '.partial').exists()
    finally:
        listener.close()
        node.close()
