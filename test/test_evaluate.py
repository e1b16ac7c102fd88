"""Scoring a tracker, offline: ``mpi08 evaluate TAKE --tracker TRACKER.mcap`` on recordings of
synthetic trackers whose truth is known -- a perfect echo under a known offset, noise of a
known distribution, a flipped limb, missing frames, a body of the right or the wrong place."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.writer import Writer
from scipy.spatial.transform import Rotation

from mpi08_ros import open_take
from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS, frame_stamp_ns
from mpi08_ros.recording import schemas
from mpi08_ros.scoring.evaluation import GroundTruth

BIN = Path(sys.executable).parent
MPI08 = str(BIN / 'mpi08')
WORLD = 'mpi08_world'


def stamp(frame: int, fps: float, origin: int = DEFAULT_ORIGIN_NS) -> dict:
    ns = frame_stamp_ns(origin, frame, fps)
    return {'sec': ns // 10**9, 'nanosec': ns % 10**9}


class Recording:
    """A tracker's MCAP file, written as ``ros2 bag record`` would."""

    def __init__(self, path: Path) -> None:
        self.stream = open(path, 'wb')
        self.writer = Writer(self.stream)
        self.path = path
        self._schemas: dict[str, object] = {}
        self._time = 1

    def _schema(self, type_name: str):
        if type_name not in self._schemas:
            self._schemas[type_name] = self.writer.register_msgdef(
                type_name, schemas.message_definition(type_name))
        return self._schemas[type_name]

    def write(self, topic: str, type_name: str, message: dict) -> None:
        self.writer.write_message(topic, self._schema(type_name), message, self._time,
                                  self._time)
        self._time += 1

    def transforms(self, fps: float, frames, sensors, q_of) -> None:
        """One /tf message per frame: world -> trk_<sensor> with ``q_of(frame, s)``."""
        for frame in frames:
            transforms = []
            for s, sensor in enumerate(sensors):
                q = q_of(frame, s)
                if q is None:
                    continue
                x, y, z, w = (float(v) for v in q)
                transforms.append({
                    'header': {'stamp': stamp(frame, fps), 'frame_id': WORLD},
                    'child_frame_id': f'mpi08_trk_{sensor}',
                    'transform': {'translation': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                                  'rotation': {'x': x, 'y': y, 'z': z, 'w': w}}})
            self.write('/tf', 'tf2_msgs/msg/TFMessage', {'transforms': transforms})

    def cloud(self, topic: str, frame: int, fps: float, points: np.ndarray) -> None:
        data = np.ascontiguousarray(points, dtype='<f4').tobytes()
        self.write(topic, 'sensor_msgs/msg/PointCloud2', {
            'header': {'stamp': stamp(frame, fps), 'frame_id': WORLD}, 'height': 1,
            'width': len(points), 'is_bigendian': False, 'point_step': 12,
            'row_step': 12 * len(points), 'is_dense': True, 'data': data,
            'fields': [{'name': n, 'offset': 4 * k, 'datatype': 7, 'count': 1}
                       for k, n in enumerate('xyz')]})

    def take_info(self, info: dict) -> None:
        self.write('/mpi08/take_info', 'std_msgs/msg/String', {'data': json.dumps(info)})

    def close(self) -> Path:
        self.writer.finish()
        self.stream.close()
        return self.path


def evaluate(take_dir: Path, tracker: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([MPI08, 'evaluate', str(take_dir), '--tracker', str(tracker),
                           '--json', *args], capture_output=True, text=True, timeout=300)


def report_of(take_dir: Path, tracker: Path, *args: str) -> dict:
    result = evaluate(take_dir, tracker, *args)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.fixture(scope='module')
def truth(take_dir):
    return GroundTruth.of(open_take(take_dir))


def offsets(count: int, seed: int = 7) -> np.ndarray:
    """(count, 4) x, y, z, w: random rotations of 10..80 degrees."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.radians(rng.uniform(10, 80, count))
    return Rotation.from_rotvec(axes * angles[:, None]).as_quat()


def test_a_perfect_echo_under_a_known_offset_per_sensor(take_dir, truth, tmp_path):
    take = truth.take
    o = offsets(len(truth.sensors))
    recording = Recording(tmp_path / 'echo.mcap')
    # The tracker's bone frame is the sensor's, turned by o^-1: q_tracker = q_imu o^-1.
    recording.transforms(take.fps, range(take.num_frames), truth.sensors, lambda f, s: (
        Rotation.from_quat(truth.imu_xyzw[f, s]) * Rotation.from_quat(o[s]).inv()).as_quat())
    path = recording.close()
    as_given = report_of(take_dir, path, '--align', 'none')
    assert list(as_given) == ['take', 'frames_scored', 'align', 'failure_deg', 'sensors']
    assert as_given['take'] == take.take_id and as_given['frames_scored'] == take.num_frames
    for s, sensor in enumerate(as_given['sensors']):
        expected = np.degrees(Rotation.from_quat(o[s]).magnitude())
        assert sensor['name'] == truth.sensors[s]
        assert sensor['frame_id'] == f'mpi08_trk_{truth.sensors[s]}'
        assert sensor['frames'] == take.num_frames and sensor['missing'] == 0
        for key in ('mean_deg', 'median_deg', 'rms_deg', 'p95_deg', 'max_deg'):
            assert sensor[key] == pytest.approx(expected, abs=1e-6), key
        assert sensor['offset'] == [0.0, 0.0, 0.0, 1.0]
    aligned = report_of(take_dir, path, '--align', 'offset')
    for s, sensor in enumerate(aligned['sensors']):
        assert sensor['max_deg'] < 1e-6 and sensor['failures'] == []
        recovered = np.array(sensor['offset'])
        assert min(np.abs(recovered - o[s]).max(), np.abs(recovered + o[s]).max()) < 1e-6


def test_five_degrees_of_noise_scores_the_mean_of_its_distribution(demo_dir, tmp_path):
    """Each frame turned by a rotation vector of N(0, sigma) components (sigma = 5 deg /
    sqrt(3): an RMS angle of 5 degrees); its angle follows sigma * chi_3, of mean
    2 sigma sqrt(2 / pi)."""
    truth = GroundTruth.of(open_take(demo_dir))
    take = truth.take
    sigma = np.radians(5.0) / np.sqrt(3)
    rng = np.random.default_rng(3)
    noise = Rotation.from_rotvec(rng.normal(0, sigma, (take.num_frames, len(truth.sensors),
                                                       3)).reshape(-1, 3))
    noise_q = noise.as_quat().reshape(take.num_frames, len(truth.sensors), 4)
    recording = Recording(tmp_path / 'noise.mcap')
    recording.transforms(take.fps, range(take.num_frames), truth.sensors, lambda f, s: (
        Rotation.from_quat(truth.imu_xyzw[f, s]) * Rotation.from_quat(noise_q[f, s])).as_quat())
    report = report_of(demo_dir, recording.close())
    pooled = np.mean([sensor['mean_deg'] for sensor in report['sensors']])
    assert pooled == pytest.approx(np.degrees(2 * sigma * np.sqrt(2 / np.pi)), abs=0.5)


def test_a_limb_flipped_for_ten_frames_is_exactly_one_failure_run(take_dir, truth, tmp_path):
    flip = Rotation.from_rotvec([np.pi / 2, 0, 0])
    recording = Recording(tmp_path / 'flip.mcap')
    recording.transforms(truth.take.fps, range(truth.take.num_frames), truth.sensors,
                         lambda f, s: ((Rotation.from_quat(truth.imu_xyzw[f, s]) * flip)
                                       if s == 2 and 20 <= f <= 29 else
                                       Rotation.from_quat(truth.imu_xyzw[f, s])).as_quat())
    report = report_of(take_dir, recording.close())
    runs = {sensor['name']: sensor['failures'] for sensor in report['sensors']}
    assert runs == {name: ([[20, 29]] if s == 2 else []) for s, name in enumerate(truth.sensors)}
    assert report['sensors'][2]['max_deg'] == pytest.approx(90.0, abs=1e-6)


def test_frames_without_a_value_are_missing_never_zero(take_dir, truth, tmp_path):
    recording = Recording(tmp_path / 'gaps.mcap')
    recording.transforms(truth.take.fps, range(truth.take.num_frames), truth.sensors,
                         lambda f, s: None if s == 0 and 5 <= f <= 9 else (
                             Rotation.from_quat(truth.imu_xyzw[f, s]) *
                             Rotation.from_rotvec([0.1, 0, 0])).as_quat())
    report = report_of(take_dir, recording.close())
    first = report['sensors'][0]
    assert first['frames'] == truth.take.num_frames - 5 and first['missing'] == 5
    assert first['mean_deg'] == pytest.approx(np.degrees(0.1), abs=1e-6)  # no zero among them


def test_the_report_and_the_plot_are_written(take_dir, truth, tmp_path):
    recording = Recording(tmp_path / 'echo.mcap')
    recording.transforms(truth.take.fps, range(truth.take.num_frames), truth.sensors,
                         lambda f, s: truth.imu_xyzw[f, s])
    path = recording.close()
    out = tmp_path / 'out'
    out.mkdir()
    result = evaluate(take_dir, path, '--report', str(out / 'report.json'), '--plot',
                      str(out / 'plot.png'))
    assert result.returncode == 0, result.stderr
    assert json.loads((out / 'report.json').read_text()) == json.loads(result.stdout)
    assert (out / 'plot.png').read_bytes().startswith(b'\x89PNG')
    assert sorted(p.name for p in out.iterdir()) == ['plot.png', 'report.json']


def test_a_recording_of_another_take_or_without_the_frames_is_one_line(take_dir, truth,
                                                                      tmp_path):
    other = Recording(tmp_path / 'other.mcap')
    other.take_info({'take': 'ab_walk_01', 'stamp_origin_ns': DEFAULT_ORIGIN_NS,
                     'first_frame': 0, 'last_frame': 39})
    other.transforms(truth.take.fps, range(3), truth.sensors, lambda f, s: truth.imu_xyzw[f, s])
    result = evaluate(take_dir, other.close())
    assert result.returncode == 1 and 'Traceback' not in result.stderr
    assert result.stderr.strip().endswith("is a recording of take 'ab_walk_01' (its "
                                          "mpi08/take_info), not of 'demo_walk_01'")
    renamed = Recording(tmp_path / 'renamed.mcap')
    renamed.transforms(truth.take.fps, range(3), ['thigh'] * len(truth.sensors),
                       lambda f, s: truth.imu_xyzw[f, s])
    result = evaluate(take_dir, renamed.close())
    assert result.returncode == 1 and result.stderr.count('\n') == 1
    assert "/tf never holds mpi08_world -> mpi08_trk_left_shin" in result.stderr
    assert 'mpi08_trk_thigh' in result.stderr  # what it has instead
    empty = Recording(tmp_path / 'empty.mcap')
    empty.take_info({'take': truth.take.take_id, 'stamp_origin_ns': DEFAULT_ORIGIN_NS,
                     'first_frame': 0, 'last_frame': 39})
    result = evaluate(take_dir, empty.close(), '--pose-topics', *(['/x'] * 5))
    assert result.returncode == 1 and 'has no topic /x' in result.stderr


def hull_clouds(take, frames) -> dict[int, np.ndarray]:
    """The visual hull of each frame as visual_hull publishes it: voxel centres in the
    stream's world, metres."""
    from mpi08_ros.dataset import frame_hull

    clouds = {}
    for frame in frames:
        masks = {view: take.mask(view, frame) for view in take.views}
        hull = frame_hull(take, frame, masks).hull
        clouds[frame] = take.world.points(hull.centres)
    return clouds


def test_a_body_where_the_person_is_covers_the_silhouettes_and_one_20_cm_off_does_not(
        demo_dir, tmp_path):
    take = open_take(demo_dir)
    frames = range(0, take.num_frames, 8)
    clouds = hull_clouds(take, frames)
    reports = {}
    for label, shift in (('hull', 0.0), ('shifted', 0.2)):
        recording = Recording(tmp_path / f'{label}.mcap')
        for frame, points in clouds.items():
            recording.cloud('/tracker/cloud', frame, take.fps, points + [shift, 0.0, 0.0])
        reports[label] = report_of(demo_dir, recording.close(), '--cloud-topic',
                                   'tracker/cloud', '--pose-topics', '', '', '', '', '')
    for report in reports.values():
        assert [v['view'] for v in report['views']] == list(take.views)
        assert report['frames_scored'] == len(clouds)
    hull = np.mean([v['mean_iou'] for v in reports['hull']['views']])
    shifted = np.mean([v['mean_iou'] for v in reports['shifted']['views']])
    assert hull >= 0.8 and shifted < 0.5, (hull, shifted)
    assert all(v['mean_recall'] > 0.95 for v in reports['hull']['views'])  # a hull covers


def test_a_body_alone_needs_no_tf_and_a_stamp_of_no_frame_is_not_scored(take_dir, truth,
                                                                        tmp_path):
    """A silhouette-only tracker records no /tf: scored with the default options. A value
    stamped off the stream (a wall clock against the stream's origin, /tf_static's zero) names
    no frame: it is counted, never scored as some frame's value."""
    take = truth.take
    points = np.zeros((4, 3))
    body = Recording(tmp_path / 'body.mcap')
    for frame in range(3):
        body.cloud('/tracker/cloud', frame, take.fps, points)
    report = report_of(take_dir, body.close(), '--cloud-topic', 'tracker/cloud')
    assert report['frames_scored'] == 3 and report['views']
    wall = Recording(tmp_path / 'wall.mcap')
    wall.take_info({'take': take.take_id, 'stamp_origin_ns': DEFAULT_ORIGIN_NS,
                    'first_frame': 0, 'last_frame': take.num_frames - 1})
    half = frame_stamp_ns(0, 1, take.fps) // 2  # between two frames' stamps
    wall.transforms(take.fps, range(3), truth.sensors, lambda f, s: truth.imu_xyzw[f, s])
    wall.close()
    # The same recording with every stamp moved half a frame: no value names a frame.
    moved = Recording(tmp_path / 'moved.mcap')
    moved.take_info({'take': take.take_id, 'stamp_origin_ns': DEFAULT_ORIGIN_NS + half,
                     'first_frame': 0, 'last_frame': take.num_frames - 1})
    moved.transforms(take.fps, range(3), truth.sensors, lambda f, s: truth.imu_xyzw[f, s])
    result = evaluate(take_dir, moved.close())
    assert result.returncode == 1 and result.stderr.count('\n') == 1, result.stderr
    assert 'stamps name no frame of the stream' in result.stderr
    assert report_of(take_dir, wall.path)['frames_scored'] == 3


def test_a_topic_of_another_type_or_a_damaged_file_is_one_line(take_dir, truth, tmp_path):
    take = truth.take
    wrong = Recording(tmp_path / 'wrong.mcap')
    wrong.write('/tracker/cloud', 'std_msgs/msg/String', {'data': 'not a cloud'})
    result = evaluate(take_dir, wrong.close(), '--cloud-topic', 'tracker/cloud')
    assert result.returncode == 1 and result.stderr.count('\n') == 1, result.stderr
    assert 'topic /tracker/cloud is std_msgs/msg/String, not sensor_msgs/msg/PointCloud2' \
        in result.stderr
    good = Recording(tmp_path / 'good.mcap')
    good.transforms(take.fps, range(40), truth.sensors, lambda f, s: truth.imu_xyzw[f, s])
    data = bytearray(good.close().read_bytes())
    damaged = tmp_path / 'damaged.mcap'
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(64)  # a run of zeros inside the data section
    damaged.write_bytes(bytes(data))
    result = evaluate(take_dir, damaged)
    assert result.returncode == 1 and 'Traceback' not in result.stderr, result.stderr
    assert result.stderr.count('\n') == 1 and str(damaged) in result.stderr
