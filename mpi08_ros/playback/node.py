"""The ``playback`` node: a take as live ROS 2 topics, on a steady clock.

Thin by design: parameters are read once into a :class:`PlaybackConfig`, the
timing lives in the pure :class:`Scheduler`, the messages come serialised from
:class:`TakeStream`, and recording goes through the shared :class:`TakeRecorder`.
The node owns the threads: a prefetch worker that decodes frames ahead of their
deadlines, the playback thread that publishes on absolute monotonic deadlines
(``threading.Event.wait``, not a ROS timer, so it neither stalls under
``use_sim_time`` nor drifts), and a recording thread off the publish path.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from pathlib import Path

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from .. import __version__
from ..dataset import FrameRangeError, frame_range, open_take
from ..mapping.stamps import frame_stamp_ns
from ..mapping.stream import CLOCK, TakeStream, tf_available
from ..recording.recorder import (
    TakeRecorder,
    calibration_attachments,
    provenance,
    qos_for,
    recorded_topics,
)
from .config import PARAMETERS, ConfigError, PlaybackConfig, check_value, config_from_values
from .scheduler import Scheduler
from .stats import PlaybackStats

NODE_NAME = 'mpi08_playback'
PREFETCH_FRAMES = 4
ACK_TIMEOUT_S = 10.0
_PARAMETER_TYPES = {
    'string': (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    'bool': (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    'int': (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    'double': (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    'int_array': (ParameterType.PARAMETER_INTEGER_ARRAY, Parameter.Type.INTEGER_ARRAY),
    'string_array': (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}


def demo_take_dir() -> Path:
    """The built-in demo take, written once to the user's cache directory."""
    from ..demo.synthetic import write_demo_take

    cache = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    target = cache / 'mpi08_ros' / f'demo_take_{__version__}'
    if not (target / '.complete').exists():
        staging = target.with_name(f'{target.name}.{os.getpid()}.partial')
        write_demo_take(staging)
        (staging / '.complete').write_text('written by mpi08_ros make_demo_take\n')
        try:
            staging.rename(target)
        except OSError:  # another process finished first
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
    return target


def qos_profile(role: str, depth: int) -> QoSProfile:
    """The rclpy QoS of a topic role, from the one role-to-QoS table (``qos_for``) that
    the recorder also writes into the MCAP file for ``ros2 bag play`` to re-offer."""
    spec = qos_for(role, depth)
    return QoSProfile(
        depth=spec.depth, history=HistoryPolicy.KEEP_LAST,
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == 'reliable'
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))


class PlaybackNode(Node):
    """Publishes a take frame by frame; see the README for topics and parameters.

    Raises (from the constructor):
        ConfigError: a parameter value is not allowed.
        DatasetError: the take is invalid.
    """

    def __init__(self, stop: threading.Event | None = None) -> None:
        super().__init__(NODE_NAME)
        self._stop = stop or threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self.config = self._read_config()
        config = self.config
        take_dir = config.take_dir
        if not take_dir:
            take_dir = str(demo_take_dir())
            self.get_logger().info(f'take_dir is empty: playing the built-in demo take in '
                                   f'{take_dir}')
        self.take = open_take(
            take_dir, take=config.take or None, orientations=config.orientations,
            views=list(config.views) or None, rle_order=config.rle_order,
            rle_layout=config.rle_layout, length_unit=config.length_unit,
            up_axis=config.up_axis, mesh_file=config.mesh_file or None,
            sensor_file=config.sensor_file or None,
            projection_dir=config.projection_dir or None,
            silhouette_files=list(config.silhouette_files) or None)
        for warning in self.take.warnings:
            self.get_logger().warning(str(warning))
        try:
            self.start_frame, self.end_frame = frame_range(self.take.num_frames,
                                                           config.start_frame, config.end_frame)
        except FrameRangeError as exc:
            raise ConfigError(f'{exc.bound}_frame', str(exc)) from None

        self.stream = TakeStream(self.take, world_frame=config.world_frame,
                                 publish_clock=config.publish_clock)
        if not tf_available():
            self.get_logger().info('tf2_msgs is not installed here: /tf_static is not '
                                   'published; camera poses are on mpi08/camNN/pose')
        self._publishers = [self.create_publisher(topic.msg_class, topic.name,
                                                  qos_profile(topic.role, config.qos_depth))
                            for topic in self.stream.topics]
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stepped = threading.Condition(self._lock)
        self._step_pending = False
        self.scheduler = Scheduler(self.start_frame, self.end_frame, self.take.fps, config.rate,
                                   config.loop, config.start_paused, time.monotonic())
        self.stats = PlaybackStats(late_threshold=0.5 / (self.take.fps * config.rate))
        origin = self.get_clock().now().nanoseconds or time.time_ns()
        self.origin_ns = origin
        self._static_messages = self.stream.static_messages(origin)  # once, before playing
        for name, handler in (('pause', self._on_pause), ('resume', self._on_resume),
                              ('toggle_paused', self._on_toggle), ('step', self._on_step)):
            self.create_service(Trigger, f'~/{name}', handler)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._recorder = None
        self._record_queue: queue.Queue | None = None
        if config.record:
            self._start_recording(Path(config.record))
        self._frames: queue.Queue = queue.Queue(maxsize=PREFETCH_FRAMES)
        self._prefetch = threading.Thread(target=self._prefetch_frames, name='prefetch',
                                          daemon=True)
        self._player = threading.Thread(target=self._play, name='playback', daemon=True)
        self.get_logger().info(
            f'{self.take.take_id}: frames {self.start_frame}..{self.end_frame} of '
            f'{self.take.num_frames} at {self.take.fps:g} fps x {config.rate:g}, views '
            f'{list(self.take.views)}, {len(self.take.sensors.names)} IMUs'
            f'{", paused" if config.start_paused else ""}'
            f'{f", recording to {config.record}" if config.record else ""}')

    # --- parameters -------------------------------------------------------------------

    def _read_config(self) -> PlaybackConfig:
        values = {}
        for spec in PARAMETERS:
            ros_type, rclpy_type = _PARAMETER_TYPES[spec.kind]
            descriptor = ParameterDescriptor(description=spec.description, type=ros_type,
                                             read_only=not spec.dynamic)
            if spec.choices:
                descriptor.additional_constraints = 'one of: ' + ', '.join(spec.choices)
            if spec.kind == 'double' and spec.minimum is not None:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(spec.minimum), to_value=float(spec.maximum))]
            if spec.kind == 'int' and spec.minimum is not None:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
            default = rclpy_type if isinstance(spec.default, list) else spec.default
            try:
                parameter = self.declare_parameter(spec.name, default, descriptor)
            except ParameterException as exc:
                raise ConfigError(spec.name, _parameter_problem(exc)) from None
            value = parameter.value
            values[spec.name] = spec.default if value is None else value
        return config_from_values(values)

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == 'rate':
                try:
                    check_value('rate', parameter.value)
                except ConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == 'rate':
                with self._lock:
                    self.scheduler.set_rate(float(parameter.value), time.monotonic())
                self._wake.set()
                self.get_logger().info(f'rate set to {parameter.value:g}')

    # --- services -----------------------------------------------------------------------

    def _position(self) -> str:
        return f'frame {self.scheduler.next_index} of {self.start_frame}..{self.end_frame}'

    def _on_pause(self, request, response):
        with self._lock:
            response.success = self.scheduler.pause(time.monotonic())
            response.message = ('paused at ' if response.success else 'already paused at ') + \
                self._position()
        self._wake.set()
        return response

    def _on_resume(self, request, response):
        with self._lock:
            response.success = self.scheduler.resume(time.monotonic())
            response.message = ('resumed at ' if response.success else 'not paused, at ') + \
                self._position()
        self._wake.set()
        return response

    def _on_toggle(self, request, response):
        with self._lock:
            now = time.monotonic()
            if self.scheduler.paused:
                self.scheduler.resume(now)
                response.message = 'resumed at ' + self._position()
            else:
                self.scheduler.pause(now)
                response.message = 'paused at ' + self._position()
            response.success = True
        self._wake.set()
        return response

    def _on_step(self, request, response):
        with self._lock:
            if not self.scheduler.paused:
                response.success = False
                response.message = 'step needs playback to be paused; at ' + self._position()
                return response
            index = self.scheduler.next_index
            if not self.scheduler.step(time.monotonic()):
                response.success = False
                response.message = 'no frame left to step to'
                return response
            self._step_pending = True
            self._wake.set()
            published = self._stepped.wait_for(lambda: not self._step_pending, timeout=10.0)
            response.success = bool(published)
            response.message = (f'stepped to frame {index}; paused at ' + self._position()
                                if published else f'frame {index} was not published in time')
        return response

    # --- recording ----------------------------------------------------------------------

    def _start_recording(self, path: Path) -> None:
        resolved = [publisher.topic_name for publisher in self._publishers]
        topics = recorded_topics(self.stream.topics, resolved, self.config.qos_depth)
        self._recorder = TakeRecorder(
            path, topics, metadata=provenance(self.take, start_frame=self.start_frame,
                                              end_frame=self.end_frame,
                                              world_frame=self.config.world_frame),
            attachments=calibration_attachments(self.take), attachment_time=self.origin_ns,
            compression=self.config.record_compression)
        self._record_queue = queue.Queue(maxsize=4096)
        self._record_error: BaseException | None = None
        self._recording = threading.Thread(target=self._record_messages, name='record',
                                           daemon=True)
        self._recording.start()

    def _record_messages(self) -> None:
        assert self._record_queue is not None and self._recorder is not None
        while True:
            item = self._record_queue.get()
            if item is None:
                return
            if self._record_error is None:
                try:
                    self._recorder.write(*item)
                except Exception as exc:  # recording was asked for: its failure stops playback
                    self._record_error = exc
                    self.get_logger().error(f'recording failed, stopping: {exc}')
                    self._stop.set()
                    self._wake.set()

    def _publish(self, topic: int, data: bytes) -> None:
        self._publishers[topic].publish(data)
        if self._record_queue is not None:
            now = self.get_clock().now().nanoseconds
            self._record_queue.put((topic, data, now, now))

    # --- the threads ----------------------------------------------------------------------

    def start(self) -> None:
        """Start prefetching and playing."""
        self._prefetch.start()
        self._player.start()

    def _prefetch_frames(self) -> None:
        """Decode and serialise frames ahead of their deadlines, in play order."""
        scheduler = self.scheduler
        per_pass = scheduler.frames_per_pass
        clock = self.stream.clock_topic
        played = 0
        try:
            while not self._stop.is_set():
                if not self.config.loop and played >= per_pass:
                    return
                index = self.start_frame + played % per_pass
                stamp = frame_stamp_ns(self.origin_ns, played, 0, self.take.fps)
                messages = self.stream.frame_messages(index, stamp)
                if clock is not None:
                    messages.insert(0, (clock, self.stream.clock_message(stamp)))
                item = (played, index, messages)
                while not self._stop.is_set():
                    try:
                        self._frames.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                played += 1
        except Exception as exc:  # a frame that fails to decode stops playback clearly
            self._frames.put(exc)

    def _play(self) -> None:
        try:
            for topic, data in self._static_messages:
                self._publish(topic, data)
            self._wait_for_subscribers()
            self._wait_for_prefetch()
            with self._lock:  # the first frame is due now, not when the node was built
                self.scheduler.restart_clock(time.monotonic())
            while not self._stop.is_set():
                with self._lock:
                    if self.scheduler.finished:
                        break
                    due = self.scheduler.due()
                    stepping = self._step_pending
                if not stepping:
                    if due is None:
                        self._wake.wait(0.1)
                        self._wake.clear()
                        continue
                    remaining = due - time.monotonic()
                    if remaining > 0:
                        self._wake.wait(remaining)
                        self._wake.clear()
                        continue
                item = self._next_frame()
                if item is None:
                    break
                _, index, messages = item
                began = time.monotonic()
                for topic, data in messages:
                    self._publish(topic, data)
                self.stats.record(began if due is None else due, began)
                with self._lock:
                    self.scheduler.frame_done()
                    if stepping:
                        self._step_pending = False
                        self._stepped.notify_all()
            self._wait_for_acks()
        except Exception as exc:  # noqa: BLE001 - report in one line, exit 1
            self.get_logger().error(f'playback failed: {exc}')
            self.exit_code = 1
        finally:
            self.done.set()

    def _wait_for_prefetch(self) -> None:
        # Start the clock with the first frames decoded, so the start is not a burst.
        while (not self._stop.is_set() and self._prefetch.is_alive() and
               not self._frames.full()):
            time.sleep(0.002)

    def _next_frame(self):
        while not self._stop.is_set():
            try:
                item = self._frames.get(timeout=0.1)
            except queue.Empty:
                continue
            if isinstance(item, Exception):
                raise item
            return item
        return None

    def _wait_for_subscribers(self) -> None:
        wanted = self.config.wait_for_subscribers
        if not wanted:
            return
        publisher = self._publishers[self.stream.first_frame_topic]
        deadline = time.monotonic() + self.config.wait_for_subscribers_timeout
        self.get_logger().info(f'waiting for {wanted} subscribers on {publisher.topic_name}')
        while not self._stop.is_set() and publisher.get_subscription_count() < wanted:
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'only {publisher.get_subscription_count()} of {wanted} subscribers on '
                    f'{publisher.topic_name} after {self.config.wait_for_subscribers_timeout:g} '
                    f's; starting anyway')
                return
            time.sleep(0.01)

    def _wait_for_acks(self) -> None:
        """Bounded wait until reliable subscribers acknowledged everything (interruptible)."""
        began = time.monotonic()
        deadline = began + ACK_TIMEOUT_S
        pending = [p for p, t in zip(self._publishers, self.stream.topics) if t.role != CLOCK]
        while pending and not self._stop.is_set():
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.05))]
            if pending and time.monotonic() > deadline:
                self.get_logger().warning(
                    f'{len(pending)} topics (e.g. {pending[0].topic_name}) still had '
                    f'unacknowledged messages after {ACK_TIMEOUT_S:g} s')
                return
        waited = time.monotonic() - began
        if waited > 0.5:
            self.get_logger().info(f'waited {waited:.1f} s for subscribers to acknowledge the '
                                   f'last messages')

    def close(self) -> int:
        """Stop the threads, finish the recording, log the summary; the exit code."""
        self._stop.set()
        self._wake.set()
        for thread in (self._player, self._prefetch):
            if thread.is_alive():
                thread.join()
        self.get_logger().info(self.stats.summary(self.take.fps * self.scheduler.rate))
        if self._recorder is not None and self._record_queue is not None:
            self._record_queue.put(None)
            self._recording.join()
            if self._record_error is not None:  # already logged when it happened
                self._recorder.abort()
                self.exit_code = 1
            else:
                try:
                    summary = self._recorder.finish()  # may fail too (e.g. disk full)
                    self.get_logger().info(f'recorded {summary.messages} messages '
                                           f'({summary.bytes} bytes) to {summary.path}')
                except Exception as exc:  # noqa: BLE001 - one line, exit 1
                    self._recorder.abort()
                    self.get_logger().error(f'recording failed: {exc}')
                    self.exit_code = 1
            self._recorder = None
        return self.exit_code


def _parameter_problem(exc: ParameterException) -> str:
    text = str(exc)
    return text.split('Reason: ')[-1] if 'Reason: ' in text else text


def print_parameters(stream=sys.stdout) -> None:
    """The parameter table, for ``playback --help``."""
    for spec in PARAMETERS:
        default = repr(spec.default) if spec.kind != 'string' else f"'{spec.default}'"
        stream.write(f'  {spec.name:<30} {spec.kind:<12} default {default:<14} '
                     f'{spec.description}\n')
