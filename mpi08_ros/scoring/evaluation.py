"""Scoring a tracker over a take, frame by frame.

The ground truth is kept in the stream's world, and the frames' scores are gathered as the
tracker's values arrive (live) or are read (from a recording).

The ground truth is what the playback stream publishes (docs/playback.md): the IMUs'
orientations in the stream's world (``up_axis``; the orientation variant of the take),
and each calibrated view's camera as the stream's ``mpi08/cam<NN>/pose`` and
``camera_info`` give it (metres, the optical frame of REP-103), with the take's
silhouettes. A tracker that scores frame f gives its values with frame f's stamp; the
caller turns stamps into frames (:func:`mpi08_ros.messages.stamps.frame_of`) and hands
them here. No ROS: arrays in, a report out.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpi08_ros.dataset import Take
from mpi08_ros.dataset.world import matrix_to_quaternion_wxyz
from mpi08_ros.errors import OptionError
from mpi08_ros.geometry.projection import PinholeCamera
from mpi08_ros.scoring.inertial import ALIGN_MODES, SensorScore, score_sensor
from mpi08_ros.scoring.report import evaluation_report
from mpi08_ros.scoring.silhouette import (
    ViewScore,
    mask_scores,
    rasterize_triangles,
    score_view,
    splat_points,
    voxel_radius,
)


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.roll(np.asarray(wxyz, dtype=np.float64), -1, axis=-1))


@dataclass(frozen=True)
class GroundTruth:
    """A take as the stream publishes it, for scoring.

    Attributes:
        take: the take (its silhouettes are the masks scored against).
        first_frame, last_frame: the frames scored (inclusive, absolute).
        sensors: the sensors' names, in file order.
        imu_xyzw: (N, S, 4) float64 x, y, z, w: each sensor's published orientation
            (sensor -> world) for every frame of the take.
        cameras: view -> the camera in the stream's world (K pixels, M world -> optical
            frame in metres), for every calibrated view.
    """

    take: Take
    first_frame: int
    last_frame: int
    sensors: tuple[str, ...]
    imu_xyzw: np.ndarray
    cameras: dict[int, PinholeCamera]

    @classmethod
    def of(cls, take: Take, first_frame: int = 0, last_frame: int = -1) -> GroundTruth:
        """The ground truth of ``take`` (frames ``first_frame..last_frame``, -1 = last)."""
        from mpi08_ros.dataset import frame_range

        first, last = frame_range(take.num_frames, first_frame, last_frame)
        world = take.world
        imu = _xyzw(world.quaternions_wxyz(take.sensors.quaternions[:take.num_frames]))
        cameras = {}
        for view in take.views:
            camera = take.cameras[view]
            # The optical frame in the stream's world (what mpi08/cam<NN>/pose says),
            # inverted into world -> camera, metres.
            R = world.orientation_matrix(camera.rotation_camera_to_world)
            centre = world.points(camera.centre)
            M = np.eye(4)
            M[:3, :3] = R.T
            M[:3, 3] = -R.T @ centre
            width, height = take.image_size(view)
            cameras[view] = PinholeCamera(np.asarray(camera.K, dtype=np.float64), M,
                                          int(width), int(height))
        return cls(take, first, last, tuple(take.sensors.names), imu, cameras)

    @property
    def frames(self) -> int:
        """How many frames are scored."""
        return self.last_frame - self.first_frame + 1


def _sampled(camera: PinholeCamera, step: int) -> PinholeCamera:
    """The camera of the image sampled at every ``step``-th pixel (row and column)."""
    if step == 1:
        return camera
    scale = np.diag([1.0 / step, 1.0 / step, 1.0])
    K = scale @ camera.K
    # Pixel centre (step*j, step*k) of the full image is (j, k) of the sampled one.
    return PinholeCamera(K, camera.M, -(-camera.width // step), -(-camera.height // step))


class Evaluation:
    """The scores of one tracker over a take, gathered frame by frame (thread-safe).

    Args:
        truth: the ground truth.
        sensor_frames: per sensor, the tracker's frame name reported for it; '' = not
            scored (the sensor is left out of the report).
        align: ``none`` or ``offset`` (see :func:`~.inertial.score_sensor`).
        failure_deg: the failure threshold, degrees.
        iou_step: the silhouette scores sample every ``iou_step``-th pixel.
        body_radius: the radius (metres) a body point is drawn with; None = from each
            cloud's spacing (a voxel's circumscribed sphere).
    """

    def __init__(self, truth: GroundTruth, sensor_frames: Sequence[str], *,
                 align: str = 'none', failure_deg: float = 30.0, iou_step: int = 2,
                 body_radius: float | None = None) -> None:
        if align not in ALIGN_MODES:
            raise OptionError('align', f'must be one of {", ".join(ALIGN_MODES)} '
                                       f'(got {align!r})')
        if len(sensor_frames) != len(truth.sensors):
            raise OptionError('sensor_frames', f'one frame per sensor: {len(truth.sensors)} '
                                               f'({", ".join(truth.sensors)}), got '
                                               f'{len(sensor_frames)}')
        self.truth = truth
        self.sensor_frames = tuple(sensor_frames)
        self.align = align
        self.failure_deg = failure_deg
        self.iou_step = iou_step
        self.body_radius = body_radius
        self._lock = threading.Lock()
        self._orientations: list[dict[int, np.ndarray]] = [{} for _ in truth.sensors]
        self._views: dict[int, dict[int, tuple[float, float, float]]] = {}
        self._sampled = {view: _sampled(camera, iou_step)
                         for view, camera in truth.cameras.items()}
        self.silhouettes_scored = False

    def in_range(self, frame: int) -> bool:
        """Whether ``frame`` is one of the scored frames."""
        return self.truth.first_frame <= frame <= self.truth.last_frame

    def add_orientation(self, sensor: int, frame: int, q_xyzw: Sequence[float]) -> float | None:
        """Score the tracker's orientation of ``sensor`` at ``frame``.

        ``q_xyzw`` is bone -> world, x, y, z, w. Returns the frame's error without
        alignment (degrees), None if not scored. A second value for the same frame (a
        looping playback) replaces the first.
        """
        if not self.sensor_frames[sensor] or not self.in_range(frame):
            return None
        q = np.asarray(q_xyzw, dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or not np.linalg.norm(q) > 0:
            return None  # a broken value is not a score: the frame stays missing
        with self._lock:
            self._orientations[sensor][frame] = q
        from mpi08_ros.scoring.inertial import angle_deg

        return float(angle_deg(q[None], self.truth.imu_xyzw[frame, sensor][None])[0])

    def add_points(self, frame: int, points: np.ndarray) -> float | None:
        """Score the tracker's body at ``frame`` as (P, 3) points (world, metres).

        Returns the mean IoU over the views (None if not scored).
        """
        if not self.in_range(frame):
            return None
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        radius = self.body_radius if self.body_radius is not None else cloud_radius(points)
        return self._score(frame, lambda camera: splat_points(points, camera, radius))

    def add_mesh(self, frame: int, vertices: np.ndarray, faces: np.ndarray) -> float | None:
        """Score the tracker's body at ``frame`` as a triangle mesh.

        ``vertices`` are (V, 3) world metres, ``faces`` (F, 3) vertex ids. Returns the mean
        IoU over the views.
        """
        if not self.in_range(frame):
            return None
        vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        return self._score(frame, lambda camera: rasterize_triangles(vertices, faces, camera))

    def _score(self, frame: int, draw: Any) -> float:
        step = self.iou_step
        scores = {}
        for view, camera in self._sampled.items():
            truth = self.truth.take.mask(view, frame)[::step, ::step]
            scores[view] = mask_scores(draw(camera), truth)
        with self._lock:
            for view, score in scores.items():
                self._views.setdefault(view, {})[frame] = score
            self.silhouettes_scored = True
        return float(np.mean([iou for iou, _, _ in scores.values()]))

    def frame_means(self, frame: int) -> tuple[float, float, float] | None:
        """Mean IoU, precision and recall over the views at ``frame`` (None if not scored)."""
        with self._lock:
            scores = [by_frame[frame] for by_frame in self._views.values() if frame in by_frame]
        if not scores:
            return None
        iou, precision, recall = np.mean(np.asarray(scores, dtype=np.float64), axis=0)
        return float(iou), float(precision), float(recall)

    def sensor_scores(self) -> list[SensorScore]:
        """The scores of the sensors with a frame name, in sensor order."""
        scores = []
        truth = self.truth
        with self._lock:
            values = [dict(by_frame) for by_frame in self._orientations]
        for sensor, (name, frame_id) in enumerate(zip(truth.sensors, self.sensor_frames)):
            if not frame_id:
                continue
            frames = np.array(sorted(values[sensor]), dtype=np.int64)
            q = np.array([values[sensor][f] for f in frames]).reshape(-1, 4)
            imu = truth.imu_xyzw[frames, sensor] if len(frames) else np.zeros((0, 4))
            scores.append(score_sensor(name, frame_id, frames, q, imu,
                                       expected_frames=truth.frames, align=self.align,
                                       failure_deg=self.failure_deg))
        return scores

    def view_scores(self) -> list[ViewScore] | None:
        """Per view: the silhouette scores; None if the tracker gave no body."""
        with self._lock:
            if not self.silhouettes_scored:
                return None
            views = {view: dict(by_frame) for view, by_frame in self._views.items()}
        out = []
        for view in sorted(self.truth.cameras):
            by_frame = views.get(view, {})
            frames = sorted(by_frame)
            out.append(score_view(view, [by_frame[f][0] for f in frames],
                                  [by_frame[f][1] for f in frames],
                                  [by_frame[f][2] for f in frames]))
        return out

    def frames_scored(self) -> int:
        """Frames with at least one value of the tracker."""
        with self._lock:
            frames = set().union(*(set(by_frame) for by_frame in self._orientations))
            for by_frame in self._views.values():
                frames |= set(by_frame)
        return len(frames)

    def report(self) -> dict[str, Any]:
        """The report (docs/trackers.md#the-report): JSON-ready."""
        return evaluation_report(self.truth.take.take_id, self.frames_scored(), self.align,
                                 self.failure_deg, self.sensor_scores(), self.view_scores())

    def mean_ious(self) -> tuple[np.ndarray, np.ndarray]:
        """(frames, mean IoU over the views) of the frames with a body, for the plot."""
        with self._lock:
            views = [dict(by_frame) for by_frame in self._views.values()]
        frames = sorted(set().union(*(set(v) for v in views))) if views else []
        means = [float(np.mean([v[f][0] for v in views if f in v])) for f in frames]
        return np.array(frames, dtype=np.int64), np.array(means)


def cloud_radius(points: np.ndarray) -> float:
    """The radius a point of a voxel cloud is drawn with (metres).

    It is the circumscribed sphere of the point's voxel, whose edge is the cloud's
    smallest spacing along an axis (a cloud of voxel centres, as ``visual_hull``
    publishes, is a grid); 1 cm for a cloud without one.
    """
    edges = []
    for axis in range(3):
        values = np.unique(np.round(points[:, axis], 5))
        steps = np.diff(values)
        steps = steps[steps > 1e-5]
        if steps.size:
            edges.append(float(np.min(steps)))
    return voxel_radius(min(edges)) if edges else 0.01


def quaternion_of_matrix(rotation: np.ndarray) -> np.ndarray:
    """x, y, z, w of a (3, 3) rotation (the tracker may hand matrices)."""
    return _xyzw(matrix_to_quaternion_wxyz(rotation))
