"""Scoring a tracker live: ``playback``, the example noisy-IMU-echo tracker and the
``evaluate`` node, each in its own process, and a real rclpy subscriber of the scores."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from scipy.spatial.transform import Rotation

from mpi08_ros import open_take

from ros_helpers import MPI08, Listener, NodeProcess, child_line

pytestmark = [pytest.mark.ros]
TRACKER = Path(__file__).resolve().parents[1] / 'docs' / 'examples' / 'noisy_imu_tracker.py'


def tracker(env: dict, take_dir: Path, *args: str) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, str(TRACKER), str(take_dir), *args], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child_line(process, '{"ready"')  # once every output of it has a subscriber
    return process


@pytest.mark.parametrize('align', ['none', 'offset'])
def test_an_offset_echo_is_scored_live_frame_by_frame_and_reported(ros_env, tmp_path,
                                                                    demo_dir, align):
    take = open_take(demo_dir)
    sensors = list(take.sensors.names)
    frames = take.num_frames
    report, plot = tmp_path / 'report.json', tmp_path / 'plot.png'
    evaluate = NodeProcess(ros_env, tmp_path, command=[MPI08, 'evaluate'], take_dir=demo_dir,
                           pose_topics=[f'tracker/{s}' for s in sensors], align=align,
                           report=report, plot=plot)
    scores = Listener(ros_env, [(f'/mpi08/evaluation/{s}', Vector3Stamped, 'frame')
                                for s in sensors])
    echo = playback = None
    try:
        # Scores are heard from the first frame once each of the node's publishers is matched.
        assert scores.wait_for(lambda _: all(
            scores.node.count_publishers(f'/mpi08/evaluation/{s}') for s in sensors), 120), \
            evaluate.log
        echo = tracker(ros_env, demo_dir, '--offset-deg', '10', '--noise-deg', '0',
                       '--frames', str(frames))
        playback = NodeProcess(ros_env, tmp_path, take_dir=demo_dir,
                               wait_for_subscribers=len(sensors))
        assert playback.wait(240) == 0, playback.log
        out, err = echo.communicate(timeout=120)
        assert json.loads(out.splitlines()[-1]) == {'published': [frames] * len(sensors)}, err
        assert scores.wait_for(lambda received: all(
            len(received[f'/mpi08/evaluation/{s}']) == frames for s in sensors), 120), \
            evaluate.log
        evaluate.signal(signal.SIGINT)
        assert evaluate.wait(120) == 0, evaluate.log
    finally:
        scores_by_sensor = {s: scores.messages(f'/mpi08/evaluation/{s}') for s in sensors}
        scores.close()
        for process in (echo, playback, evaluate):
            if process is not None:
                process.kill() if isinstance(process, subprocess.Popen) else process.close()
    written = json.loads(report.read_text())
    assert written['take'] == take.take_id and written['frames_scored'] == frames
    assert written['align'] == align and 'views' not in written
    assert plot.read_bytes().startswith(b'\x89PNG\r\n\x1a\n')
    for sensor, entry in zip(sensors, written['sensors']):
        assert entry['name'] == sensor
        assert entry['frames'] == frames and entry['missing'] == 0
        values = scores_by_sensor[sensor]
        assert sorted(int(m.vector.z) for m in values) == list(range(frames))  # frame numbers
        if align == 'none':  # the whole offset, every frame
            assert abs(entry['mean_deg'] - 10.0) < 1e-6 and abs(entry['max_deg'] - 10) < 1e-6
            assert all(abs(m.vector.x - 10.0) < 1e-6 and m.vector.y == 0.0 for m in values)
            assert entry['offset'] == [0.0, 0.0, 0.0, 1.0]
        else:  # recovered: the echo's own offset, and nothing left
            assert entry['max_deg'] < 1e-6
            angle = np.degrees(Rotation.from_quat(entry['offset']).magnitude())
            assert abs(angle - 10.0) < 1e-6
        assert entry['failures'] == []
