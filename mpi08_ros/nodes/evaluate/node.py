"""The ``evaluate`` node: a tracker scored live against the take ``playback`` plays.

It reads the same take as the playback node (the same take options), learns the stream's
stamp origin and frames from the latched ``mpi08/take_info``, and scores what the tracker
publishes: its bone orientations on ``/tf`` (reference -> bone transforms, read directly:
no tf2 buffer needed; where tf2_msgs imports) or as ``geometry_msgs/PoseStamped`` on one
topic per sensor (``pose_topics``: the form a pip-only install can read), and its body as a
``sensor_msgs/PointCloud2`` or a ``visualization_msgs/Marker`` mesh. Per frame it publishes
``mpi08/evaluation/<sensor>`` and ``mpi08/evaluation/iou``; at shutdown it writes the report
and the plot. Silhouettes are scored on a worker thread, never in a callback.
"""

from __future__ import annotations

import json
import queue
import threading
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from mpi08_ros.dataset import Take, open_take
from mpi08_ros.errors import Mpi08Error
from mpi08_ros.messages import names
from mpi08_ros.messages.read import MessageError, cloud_points, marker_points, stamp_ns
from mpi08_ros.messages.stamps import frame_at, time_msg
from mpi08_ros.messages.topics import LATCHED, PER_FRAME
from mpi08_ros.options import (
    EVALUATE_PARAMETERS,
    FRAME_PREFIX,
    TAKE_DIR,
    WORLD_FRAME,
    EvaluateOptions,
    StreamOptions,
    TakeOptions,
)
from mpi08_ros.ros.parameters import declare_options, unknown_overrides
from mpi08_ros.ros.qos import qos_profile

try:  # tf2_msgs exists on a real ROS install, not from PyPI
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

NODE_NAME = 'mpi08_evaluate'
#: Where the per-frame scores go (relative: ``__ns`` and remapping work).
EVALUATION_TOPIC = 'mpi08/evaluation'
#: Bodies waiting to be scored (each a cloud or a mesh); one that arrives beyond them is
#: dropped and counted: what bounds the worker's backlog and its memory.
BODY_BACKLOG = 200
#: Tracker orientations kept while take_info has not arrived; more are dropped and counted.
EARLY_BACKLOG = 10_000


class EvaluateNode(Node):
    """Scores a tracker against the take; see docs/trackers.md for topics and parameters.

    Args:
        context: the rclpy context (None = the default context).
        stop: an event that ends the evaluation when set (a signal).
        take: the take, already opened (None: opened from the parameters).
        **node_kwargs: passed on to :class:`rclpy.node.Node`.

    Raises (from the constructor):
        OptionError: a parameter value is not allowed.
        DatasetError: the take is invalid.
    """

    def __init__(self, *, context: Any = None, stop: threading.Event | None = None,
                 take: Take | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, context=context, **node_kwargs)
        values = declare_options(self, EVALUATE_PARAMETERS, {})
        for unknown in unknown_overrides(self, EVALUATE_PARAMETERS):
            self.get_logger().warning(unknown)
        self.options = EvaluateOptions.from_values(values)
        self.stream = StreamOptions(frame_prefix=values[FRAME_PREFIX.name],
                                    world_frame=values[WORLD_FRAME.name])
        self.take = take if take is not None else self._open_take(values)
        self.frames = names.FrameIds.of(self.stream)
        self.sensor_frames = self.options.frames_of_sensors(tuple(self.take.sensors.names),
                                                            self.frames.prefix)
        self.reference = self.options.reference_frame or self.frames.world
        self._stop = stop or threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self._closed = False
        self.evaluation: Any = None  # once take_info has come
        self._ready = threading.Event()
        self._early: list[Callable[[], None]] = []  # tracker values before take_info
        self._lock = threading.Lock()
        self._bodies: queue.Queue = queue.Queue(maxsize=BODY_BACKLOG)
        self.dropped_bodies = 0
        self.off_stream = 0  # values whose stamp named no frame of the stream
        self.dropped_early = 0  # values beyond EARLY_BACKLOG before take_info
        self._worker = threading.Thread(target=self._score_bodies, name='evaluate',
                                        daemon=True)
        depth = 100
        self._error_publishers: dict[str, Any] = {
            sensor: self.create_publisher(Vector3Stamped, f'{EVALUATION_TOPIC}/{sensor}',
                                          qos_profile(PER_FRAME, depth))
            for sensor, frame in zip(self.take.sensors.names, self.sensor_frames) if frame}
        self._iou: Any = None
        if self.options.cloud_topic or self.options.mesh_topic:
            self._iou = self.create_publisher(Vector3Stamped, f'{EVALUATION_TOPIC}/iou',
                                              qos_profile(PER_FRAME, depth))
        self.create_subscription(String, names.TAKE_INFO_TOPIC, self._on_take_info,
                                 qos_profile(LATCHED, 1))
        self._subscribe_tracker(depth)
        self.get_logger().info(self._describe())

    def _open_take(self, values: dict[str, Any]) -> Take:
        take_dir = values[TAKE_DIR.name]
        if not take_dir:
            from mpi08_ros.demo.cache import demo_take_dir

            take_dir = str(demo_take_dir())
        return open_take(take_dir, TakeOptions.from_values(values))

    def _describe(self) -> str:
        scored = [f for f in self.sensor_frames if f]
        source = ('pose topics ' + ', '.join(scored) if self.options.pose_topics else
                  f'/tf ({self.reference} -> {", ".join(scored)})')
        body = self.options.cloud_topic or self.options.mesh_topic
        return (f'scoring a tracker on {self.take.take_id}: {len(scored)} sensors from '
                f'{source}{f", its body from {body}" if body else ""}; align '
                f'{self.options.align}, failure above {self.options.failure_deg:g} deg')

    def _subscribe_tracker(self, depth: int) -> None:
        qos = qos_profile(PER_FRAME, depth)
        if self.options.pose_topics:
            for sensor, topic in enumerate(self.options.pose_topics):
                if topic:
                    self.create_subscription(PoseStamped, topic, self._pose_callback(sensor),
                                             qos)
        elif TFMessage is not None:
            self._index = {frame: sensor for sensor, frame in enumerate(self.sensor_frames)
                           if frame}
            self.create_subscription(TFMessage, names.TF_TOPIC, self._on_tf, qos)
        else:
            self.get_logger().warning(
                'tf2_msgs is not installed here: /tf cannot be read live; give the tracker\'s '
                'orientations as geometry_msgs/PoseStamped with pose_topics (or score its '
                'recording offline: mpi08 evaluate TAKE --tracker TRACKER.mcap)')
        if self.options.cloud_topic:
            self.create_subscription(PointCloud2, self.options.cloud_topic, self._on_cloud, qos)
        if self.options.mesh_topic:
            self.create_subscription(Marker, self.options.mesh_topic, self._on_mesh, qos)

    # --- the stream's description ---------------------------------------------------------

    def _on_take_info(self, msg: String) -> None:
        from mpi08_ros.scoring.evaluation import Evaluation, GroundTruth

        info = json.loads(msg.data)
        if info.get('take') != self.take.take_id:
            self.get_logger().error(
                f'mpi08/take_info is of take {info.get("take")!r}, this node scores '
                f'{self.take.take_id!r}: give it the same take options as playback')
            self.exit_code = 1
            self.done.set()
            return
        with self._lock:
            if self.evaluation is not None:
                return  # the same stream, latched again
            self.origin_ns = int(info['stamp_origin_ns'])
            truth = GroundTruth.of(self.take, int(info['first_frame']), int(info['last_frame']))
            self.evaluation = Evaluation(truth, self.sensor_frames, align=self.options.align,
                                         failure_deg=self.options.failure_deg,
                                         iou_step=self.options.iou_step)
            early, self._early = self._early, []
        self._ready.set()
        for replay in early:
            replay()

    def _frame(self, stamp: int) -> int | None:
        """The frame ``stamp`` names; None (counted, warned once) when it names none."""
        truth = self.evaluation.truth
        frame = frame_at(stamp, self.origin_ns, self.take.fps, truth.first_frame,
                         truth.last_frame)
        if frame is None:
            self.off_stream += 1
            self.get_logger().warning(
                f'a stamp ({stamp} ns) names no frame of the stream: a tracker publishes with '
                f'the stamp of the frame it scores (such values are counted, not scored)',
                once=True)
        return frame

    def _when_ready(self, action: Callable[[], None]) -> None:
        with self._lock:
            if self.evaluation is None:
                if len(self._early) < EARLY_BACKLOG:
                    self._early.append(action)
                else:
                    self.dropped_early += 1
                return
        action()

    # --- orientations ------------------------------------------------------------------------

    def _pose_callback(self, sensor: int) -> Callable[[PoseStamped], None]:
        def on_pose(msg: PoseStamped) -> None:
            q = msg.pose.orientation
            self._when_ready(self._scorer(sensor, stamp_ns(msg.header.stamp),
                                          (q.x, q.y, q.z, q.w)))
        return on_pose

    def _on_tf(self, msg: Any) -> None:
        for transform in msg.transforms:
            sensor = self._index.get(transform.child_frame_id)
            if sensor is None or transform.header.frame_id != self.reference:
                continue
            q = transform.transform.rotation
            self._when_ready(self._scorer(sensor, stamp_ns(transform.header.stamp),
                                          (q.x, q.y, q.z, q.w)))

    def _scorer(self, sensor: int, stamp: int, xyzw: tuple) -> Callable[[], None]:
        return lambda: self._score_orientation(sensor, stamp, xyzw)

    def _score_orientation(self, sensor: int, stamp: int, xyzw: tuple) -> None:
        frame = self._frame(stamp)
        if frame is None:
            return
        error = self.evaluation.add_orientation(sensor, frame, xyzw)
        if error is None:
            return
        name = self.take.sensors.names[sensor]
        failed = 1.0 if error > self.options.failure_deg else 0.0
        out = Vector3Stamped()
        out.header.stamp = time_msg(stamp)
        out.header.frame_id = self.sensor_frames[sensor]
        out.vector.x, out.vector.y, out.vector.z = float(error), failed, float(frame)
        self._error_publishers[name].publish(out)

    # --- bodies --------------------------------------------------------------------------------

    def _on_cloud(self, msg: PointCloud2) -> None:
        try:
            points = cloud_points(msg)
        except MessageError as exc:
            self.get_logger().warning(f'{self.options.cloud_topic}: {exc}', once=True)
            return
        self._queue_body(stamp_ns(msg.header.stamp), 'points', points)

    def _on_mesh(self, msg: Marker) -> None:
        self._queue_body(stamp_ns(msg.header.stamp), 'mesh', marker_points(msg))

    def _queue_body(self, stamp: int, kind: str, data: Any) -> None:
        try:
            self._bodies.put_nowait((stamp, kind, data))
        except queue.Full:
            self.dropped_bodies += 1

    def _score_bodies(self) -> None:
        """The worker: scores each body against every view's silhouette."""
        import numpy as np

        try:
            while True:
                item = self._bodies.get()
                if item is None:
                    return
                self._ready.wait()
                if self.evaluation is None:
                    continue  # queued before take_info, which never came: dropped
                stamp, kind, data = item
                frame = self._frame(stamp)
                if frame is None:
                    continue
                if kind == 'points':
                    iou = self.evaluation.add_points(frame, data)
                else:
                    faces = np.arange(len(data) // 3 * 3).reshape(-1, 3)
                    iou = self.evaluation.add_mesh(frame, data, faces)
                if iou is not None and self._iou is not None:
                    self._publish_iou(stamp, frame)
        except Exception:  # a bug: keep its traceback, stop the node
            self.get_logger().error('scoring failed:\n' + traceback.format_exc())
            self.exit_code = 1
            self.done.set()

    def _publish_iou(self, stamp: int, frame: int) -> None:
        means = self.evaluation.frame_means(frame)
        if means is None:
            return
        out = Vector3Stamped()
        out.header.stamp = time_msg(stamp)
        out.header.frame_id = self.frames.world
        out.vector.x, out.vector.y, out.vector.z = means  # this frame's IoU, precision, recall
        self._iou.publish(out)

    # --- the end -------------------------------------------------------------------------------

    def start(self) -> None:
        """Start the worker that scores bodies."""
        self._worker.start()

    def close(self) -> int:
        """Score what is queued, write the report and the plot, and log a summary.

        Returns:
            The exit code: 0, or 1 when a file could not be written or the stream was
            another take.
        """
        if self._closed:
            return self.exit_code
        self._closed = True
        self._ready.set()  # a body queued before take_info is dropped below
        self._bodies.put(None)
        if self._worker.is_alive():
            self._worker.join()
        if self.evaluation is None:
            self.get_logger().warning('no mpi08/take_info came: nothing was scored (is '
                                      'playback running, in this domain and namespace?)')
            return self.exit_code
        try:
            self._write_outputs()
        except Mpi08Error as exc:
            self.get_logger().error(str(exc))
            self.exit_code = 1
        return self.exit_code

    def _write_outputs(self) -> None:
        from mpi08_ros.outputs import atomic_output
        from mpi08_ros.scoring.plot import write_plot

        report = self.evaluation.report()
        for sensor in report['sensors']:
            mean = '-' if sensor['mean_deg'] is None else f'{sensor["mean_deg"]:.2f}'
            self.get_logger().info(
                f'{sensor["name"]}: mean {mean} deg over {sensor["frames"]} frames, '
                f'{sensor["missing"]} missing, {len(sensor["failures"])} failure runs')
        for view in report.get('views', []):
            mean = '-' if view['mean_iou'] is None else f'{view["mean_iou"]:.3f}'
            self.get_logger().info(f'view {view["view"]:02d}: mean IoU {mean}')
        if self.dropped_bodies:
            self.get_logger().warning(f'{self.dropped_bodies} bodies were not scored: more '
                                      f'than {BODY_BACKLOG} waited at once')
        if self.dropped_early:
            self.get_logger().warning(f'{self.dropped_early} values were not scored: more '
                                      f'than {EARLY_BACKLOG} came before mpi08/take_info')
        if self.off_stream:
            self.get_logger().warning(f'{self.off_stream} values were not scored: their stamps '
                                      f'name no frame of the stream')
        if self.options.report:
            with atomic_output(Path(self.options.report), self.take.inputs) as partial:
                partial.write_text(json.dumps(report, indent=2, allow_nan=False) + '\n')
            self.get_logger().info(f'report written to {self.options.report}')
        if self.options.plot:
            write_plot(self.evaluation, self.options.plot)
            self.get_logger().info(f'plot written to {self.options.plot}')
