"""The ``playback`` node: a take as live ROS 2 topics, on a steady clock.

Thin by design: the configuration is a :class:`PlaybackConfig` read from the node's
parameters, the timing is the pure :class:`Scheduler`, the messages come serialised
from :class:`TakeStream`, and recording goes through the shared :class:`TakeRecorder`.
The node owns two threads: the playback thread publishes on absolute monotonic
deadlines (``threading.Event.wait``, not a ROS timer, so it neither stalls under
``use_sim_time`` nor drifts) and, in the time left before the next deadline,
decodes the next frames into recycled buffers (:mod:`.frames`); the recording
thread packs, compresses and writes the MCAP file off the publish path.
"""

from __future__ import annotations

import ctypes
import queue
import threading
import time
import traceback
from collections import deque
from pathlib import Path
from typing import Any, cast

from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from mpi08_ros.dataset import Take, open_take
from mpi08_ros.errors import Mpi08Error, OptionError
from mpi08_ros.messages.description import as_metadata
from mpi08_ros.messages.stamps import origin_for
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import CLOCK, PER_FRAME
from mpi08_ros.nodes.playback.config import (
    PARAMETERS,
    PlaybackConfig,
    config_from_values,
    config_values,
)
from mpi08_ros.nodes.playback.frames import DecodedFrame, FramePool
from mpi08_ros.nodes.playback.scheduler import Scheduler
from mpi08_ros.nodes.playback.stats import PlaybackStats
from mpi08_ros.options import RATE
from mpi08_ros.recording.recorder import TakeRecorder, calibration_attachments, recorded_topics
from mpi08_ros.ros.parameters import declare_options
from mpi08_ros.ros.publishers import SerializedPublisher
from mpi08_ros.ros.qos import topic_profile

NODE_NAME = 'mpi08_playback'
#: /clock keeps coming at this period while paused (as ros2 bag play --clock does).
PAUSED_CLOCK_PERIOD_S = 0.1
#: Frames decoded ahead of their deadlines.
DECODE_AHEAD = 3
#: Frames the recorder may fall behind publishing before playback waits for it
#: (8 MB each for 8 MPI08 views): what bounds the recording's memory.
RECORD_BACKLOG = 8
#: Longest wait at the end for reliable subscribers to acknowledge the last frames ...
ACK_TIMEOUT_S = 10.0
#: ... and after a stop (Ctrl-C, SIGTERM).
STOP_ACK_TIMEOUT_S = 1.0


def name_os_thread(name: str) -> None:
    """Give the calling thread its OS name too (Python < 3.14 does not), so that
    ``top -H``, ``/proc/PID/task/*/comm`` and profilers show mpi08-playback and mpi08-record."""
    try:
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME (Linux)
    except (OSError, AttributeError):  # another OS: names are a convenience only
        pass


class PlaybackNode(Node):
    """Publishes a take frame by frame; see the README for topics and parameters.

    Args:
        config: the configuration. Its values are the declared parameters' defaults,
            so parameter overrides (``--ros-args -p``, ``parameter_overrides``) still
            apply; None = the options' own defaults.
        take: the take to play, already opened (None: opened from the config).
        context: the rclpy context (None = the default context).
        stop: an event that stops playback when set (e.g. by a signal handler).
        **node_kwargs: passed on to :class:`rclpy.node.Node` (``parameter_overrides``,
            ``namespace``, ``start_parameter_services``, ...).

    Raises (from the constructor):
        OptionError: a parameter value is not allowed (names the parameter).
        DatasetError: the take is invalid.
        OutputError: the recording cannot be written.
    """

    def __init__(self, config: PlaybackConfig | None = None, take: Take | None = None, *,
                 context: Any = None, stop: threading.Event | None = None,
                 **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, context=context, **node_kwargs)
        self._stop = stop or threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self._closed = False
        self.config = self._declare_parameters(config or PlaybackConfig())
        self.take = take if take is not None else self._open_take()
        for warning in self.take.warnings:
            self.get_logger().warning(str(warning))
        # The stamp rule's origin: the first played frame is stamped with the clock now.
        now_ns = self.get_clock().now().nanoseconds or time.time_ns()
        self.stream = TakeStream(
            self.take, self.config.stream, start_frame=self.config.start_frame,
            end_frame=self.config.end_frame, publish_clock=self.config.publish_clock,
            origin_ns=origin_for(now_ns, max(self.config.start_frame, 0), self.take.fps),
            resolve=self._resolve)
        self.start_frame, self.end_frame = self.stream.start, self.stream.end
        self.origin_ns = self.stream.origin_ns
        self._topic_publishers: list[SerializedPublisher | None] = [
            cast(SerializedPublisher, self.create_publisher(
                topic.msg_class, topic.name, topic_profile(topic, self.config.stream.qos_depth),
                publisher_class=SerializedPublisher))
            if topic.msg_class is not None else None for topic in self.stream.topics]
        unpublished = [t.name for t, p in zip(self.stream.topics, self._topic_publishers)
                       if p is None]
        if unpublished:
            self.get_logger().info(
                f'tf2_msgs is not installed here: {" and ".join(unpublished)} are not published '
                f'(recordings still hold them); camera poses are on mpi08/camNN/pose and the '
                f'rig on mpi08/cameras')

        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stepped = threading.Condition(self._lock)
        self._step_pending = False
        self._interrupted = False  # a pause or step since the last frame
        self.scheduler = Scheduler(self.start_frame, self.end_frame, self.take.fps,
                                   self.config.rate, self.config.loop, self.config.start_paused,
                                   time.monotonic())
        self.stats = PlaybackStats(late_threshold=0.5 / (self.take.fps * self.config.rate))
        self._static_messages = self.stream.static_messages()
        self._last_clock = 0.0
        for name, handler in (('pause', self._on_pause), ('resume', self._on_resume),
                              ('toggle_paused', self._on_toggle), ('step', self._on_step)):
            self.create_service(Trigger, f'~/{name}', handler)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._recorder: TakeRecorder | None = None
        self._record_queue: queue.Queue | None = None
        self._record_error: BaseException | None = None
        if self.config.record:
            self._start_recording(Path(self.config.record))
        # Frames in flight: decoded ahead, being published, and (recording) not yet written.
        self._frame_users = 1 if self._recorder is None else 2
        self._pool = FramePool(self.stream, DECODE_AHEAD + 1 + (
            RECORD_BACKLOG if self._recorder is not None else 1))
        self._ahead: deque[DecodedFrame | Mpi08Error] = deque()
        self._order = self.scheduler.play_order()
        self._decode_seconds = 0.0  # a decaying maximum of the time one frame takes
        # Thread CPU seconds and frames, for the line logged at the end.
        self._cpu = {'decode': [0.0, 0], 'publish': [0.0, 0], 'record': [0.0, 0]}
        self._player = threading.Thread(target=self._play, name='playback', daemon=True)
        self.get_logger().info(self._describe())

    def _describe(self) -> str:
        config = self.config
        return (f'{self.take.take_id}: frames {self.start_frame}..{self.end_frame} of '
                f'{self.take.num_frames} at {self.take.fps:g} fps x {config.rate:g}, views '
                f'{list(self.take.views)}, {len(self.take.sensors.names)} IMUs'
                f'{", paused" if config.start_paused else ""}'
                f'{f", recording to {config.record}" if config.record else ""}')

    def _resolve(self, topic: str) -> str:
        """A relative topic name as this node's publishers resolve it."""
        return self.resolve_topic_name(topic)

    def _open_take(self) -> Take:
        take_dir = self.config.take_dir
        if not take_dir:
            from mpi08_ros.demo.cache import demo_take_dir

            take_dir = str(demo_take_dir())
            self.get_logger().info(f'take_dir is empty: playing the built-in demo take in '
                                   f'{take_dir}')
        return open_take(take_dir, self.config.take)

    # --- parameters -------------------------------------------------------------------

    def _declare_parameters(self, defaults: PlaybackConfig) -> PlaybackConfig:
        """Declare every parameter (defaults from ``defaults``) and read them back."""
        values = config_values(defaults)
        return config_from_values(declare_options(
            self, [PARAMETERS[name] for name in values], values))

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == RATE.name:
                try:
                    RATE.check(parameter.value)
                except OptionError as exc:
                    return SetParametersResult(successful=False,
                                               reason=f'parameter {exc.name}: {exc.problem}')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == RATE.name:
                with self._lock:
                    self.scheduler.set_rate(float(parameter.value), time.monotonic())
                self._wake.set()
                self.get_logger().info(f'rate set to {parameter.value:g}')

    # --- services -----------------------------------------------------------------------

    def _position(self) -> str:
        return f'frame {self.scheduler.next_index} of {self.start_frame}..{self.end_frame}'

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            response.success = self.scheduler.pause(time.monotonic())
            self._interrupted = True
            response.message = ('paused at ' if response.success else 'already paused at ') + \
                self._position()
        self._wake.set()
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            response.success = self.scheduler.resume(time.monotonic())
            response.message = ('resumed at ' if response.success else 'not paused, at ') + \
                self._position()
        self._wake.set()
        return response

    def _on_toggle(self, request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            now = time.monotonic()
            if self.scheduler.paused:
                self.scheduler.resume(now)
                response.message = 'resumed at ' + self._position()
            else:
                self.scheduler.pause(now)
                self._interrupted = True
                response.message = 'paused at ' + self._position()
            response.success = True
        self._wake.set()
        return response

    def _on_step(self, request: Trigger.Request, response: Trigger.Response):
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
        resolved = [self._resolve(topic.name) for topic in self.stream.topics]
        topics = recorded_topics(self.stream.topics, resolved, self.config.stream.qos_depth)
        self._recorder = TakeRecorder(
            path, topics, metadata=as_metadata(self.stream.description()),
            attachments=calibration_attachments(self.take),
            attachment_time=self.stream.stamp_ns(self.start_frame),
            compression=self.config.record_compression, protect=self.take.inputs,
            background=False)  # this node's record thread is the writer's only thread
        # Frames are bounded by the frame pool; this bounds the single messages.
        self._record_queue = queue.Queue(maxsize=1024)
        self._recording = threading.Thread(target=self._record_messages, name='record',
                                           daemon=True)
        self._recording.start()

    def _record_messages(self) -> None:
        assert self._record_queue is not None and self._recorder is not None
        name_os_thread('mpi08-record')
        while True:
            item = self._record_queue.get()
            if item is None:
                return
            if isinstance(item, DecodedFrame):
                messages, log_time = item.messages, item.log_time
            else:
                topic, data, log_time = item
                messages = [(topic, data)]
            cpu = time.thread_time()
            try:
                if self._record_error is None:
                    for topic, data in messages:
                        self._recorder.write(topic, data, log_time, log_time)
                    self._count_cpu('record', cpu, isinstance(item, DecodedFrame))
            except Exception as exc:  # recording was asked for: its failure stops playback
                self._record_error = exc
                detail = '' if isinstance(exc, Mpi08Error) else '\n' + traceback.format_exc()
                self.get_logger().error(f'recording failed, stopping: {exc}{detail}')
                self._stop.set()
                self._wake.set()
            finally:
                if isinstance(item, DecodedFrame):
                    self._pool.release(item)

    def _publish(self, topic: int, data: bytes) -> None:
        """One message outside the frames (latched topics, the paused /clock)."""
        publisher = self._topic_publishers[topic]
        if publisher is not None:
            publisher.publish_serialized(data)
        if self._record_queue is not None:
            self._record_queue.put((topic, data, self.get_clock().now().nanoseconds))

    def _publish_frame(self, frame: DecodedFrame) -> None:
        """Every message of a frame in order; then the frame goes to the recorder."""
        cpu = time.thread_time()
        if self._record_queue is not None:
            frame.log_time = self.get_clock().now().nanoseconds
        publishers = self._topic_publishers
        for topic, data in frame.messages:
            publisher = publishers[topic]
            if publisher is not None:
                publisher.publish_serialized(data)
        if self._record_queue is not None:
            self._record_queue.put(frame)  # the record thread releases it too
        self._pool.release(frame)
        self._count_cpu('publish', cpu)

    def _count_cpu(self, phase: str, since: float, frame: bool = True) -> None:
        """Add the calling thread's CPU time since ``since`` to ``phase``."""
        figures = self._cpu[phase]
        figures[0] += time.thread_time() - since
        figures[1] += frame

    def cpu_per_frame(self) -> dict[str, float]:
        """Thread CPU milliseconds per frame so far: ``decode`` (decode and serialise: this
        package), ``publish`` (rclpy and Fast DDS, in the playback thread), ``record``
        (pack, compress, write: the record thread)."""
        return {phase: seconds * 1e3 / frames for phase, (seconds, frames) in self._cpu.items()
                if frames}

    # --- the threads ----------------------------------------------------------------------

    def start(self) -> None:
        """Start playing."""
        self._player.start()

    def _play(self) -> None:
        name_os_thread('mpi08-playback')
        try:
            for topic, data in self._static_messages:
                self._publish(topic, data)
            self._wait_for_subscribers()
            self._decode_ahead(None)  # the first frames ready, so the start is not a burst
            with self._lock:  # the first frame is due now, not when the node was built
                self.scheduler.restart_clock(time.monotonic())
            while not self._stop.is_set() and self._play_next():
                pass
            self._wait_for_acks()
        except Mpi08Error as exc:
            self.get_logger().error(f'playback failed: {exc}')
            self.exit_code = 1
        except Exception:  # a bug: keep its traceback
            self.get_logger().error('playback failed:\n' + traceback.format_exc())
            self.exit_code = 1
        finally:
            while self._ahead:  # decoded, never published
                entry = self._ahead.popleft()
                if isinstance(entry, DecodedFrame):
                    self._pool.discard(entry)
            self.done.set()

    def _play_next(self) -> bool:
        """Publish the next frame when it is due (or decode ahead, or wait a little);
        False when done."""
        with self._lock:
            if self.scheduler.finished:
                return False
            due = self.scheduler.due()
            stepping = self._step_pending
            paused = self.scheduler.paused
        if not stepping:
            remaining = PAUSED_CLOCK_PERIOD_S if due is None else due - time.monotonic()
            if remaining > 0:
                self._decode_ahead(due)
                remaining = PAUSED_CLOCK_PERIOD_S if due is None else due - time.monotonic()
            if remaining > 0:
                if paused:
                    self._publish_paused_clock()
                self._wake.wait(remaining)
                self._wake.clear()
                return True
        frame = self._next_frame()
        if frame is None:
            return False
        began = time.monotonic()
        item = frame.item  # the frame goes back to the pool once published
        self._publish_frame(frame)
        with self._lock:
            self.stats.record(began if due is None else due, began,
                              continuous=not (stepping or self._interrupted))
            self._interrupted = stepping
            assert item.count == self.scheduler.played, 'decoded out of step with the scheduler'
            self.scheduler.frame_done()
            if stepping:
                self._step_pending = False
                self._stepped.notify_all()
        if self.config.loop and item.index == self.end_frame:
            self.get_logger().info(self.stats.end_pass(item.loop_pass))
        return True

    def _decode_ahead(self, due: float | None) -> None:
        """Decode the next frames while there is time before ``due`` (monotonic; None:
        no deadline, e.g. paused). With none decoded yet, the next one is decoded anyway:
        it is due first, so starting now makes it least late."""
        while len(self._ahead) < DECODE_AHEAD and not self._stop.is_set():
            if self._ahead and not isinstance(self._ahead[-1], DecodedFrame):
                return  # a frame that cannot be decoded: raised when it is due
            if (self._ahead and due is not None and
                    time.monotonic() + 1.25 * self._decode_seconds + 2e-4 > due):
                return
            if not self._decode_next():
                return

    def _decode_next(self) -> bool:
        """Decode the next frame of the play order onto ``_ahead``; False at the end."""
        item = next(self._order, None)
        if item is None:
            return False
        began, cpu = time.monotonic(), time.thread_time()
        try:
            frame = self._pool.decode(item, self._frame_users, self._stop)
        except Mpi08Error as exc:  # the frames before it are still published
            self._ahead.append(exc)
            return False
        if frame is None:  # stopped while the recorder held every frame
            return False
        self._decode_seconds = max(time.monotonic() - began, 0.9 * self._decode_seconds)
        self._count_cpu('decode', cpu)
        self._ahead.append(frame)
        return True

    def _next_frame(self) -> DecodedFrame | None:
        """The next frame in play order (decoded now if it is not yet); None if stopped."""
        if not self._ahead:
            self._decode_next()
        if not self._ahead:
            return None
        entry = self._ahead.popleft()
        if not isinstance(entry, DecodedFrame):
            raise entry
        return entry

    def _publish_paused_clock(self) -> None:
        """While paused, /clock keeps coming with the frozen dataset time (10 Hz)."""
        clock = self.stream.clock_topic
        now = time.monotonic()
        if clock is None or now - self._last_clock < PAUSED_CLOCK_PERIOD_S:
            return
        self._last_clock = now
        with self._lock:
            seconds = self.scheduler.data_time(now)
        stamp = self.stream.stamp_ns(self.start_frame) + round(seconds * 1e9)
        self._publish(clock, self.stream.clock_message(stamp))

    def matched_subscriptions(self) -> int:
        """Subscriptions matched by the publishers of the per-frame topics, summed."""
        return sum(publisher.get_subscription_count() for publisher, topic in
                   zip(self._topic_publishers, self.stream.topics)
                   if publisher is not None and topic.role == PER_FRAME)

    def _wait_for_subscribers(self) -> None:
        wanted = self.config.wait_for_subscribers
        if not wanted:
            return
        timeout = self.config.wait_for_subscribers_timeout
        deadline = time.monotonic() + timeout
        self.get_logger().info(f'waiting for {wanted} subscriptions on the per-frame topics')
        while not self._stop.is_set() and self.matched_subscriptions() < wanted:
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'only {self.matched_subscriptions()} of {wanted} subscriptions matched on '
                    f'the per-frame topics after {timeout:g} s; starting anyway')
                return
            time.sleep(0.01)

    def _wait_for_acks(self) -> None:
        """Bounded wait until reliable subscribers acknowledged everything published: up
        to ACK_TIMEOUT_S at the end of the take, STOP_ACK_TIMEOUT_S once stopped (Ctrl-C),
        so that what was published before a stop still arrives."""
        began = time.monotonic()
        deadline = began + ACK_TIMEOUT_S
        pending = [p for p, t in zip(self._topic_publishers, self.stream.topics)
                   if p is not None and t.role != CLOCK]
        while pending:
            if self._stop.is_set():
                deadline = min(deadline, time.monotonic() + STOP_ACK_TIMEOUT_S)
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.05))]
            if pending and time.monotonic() > deadline:
                self.get_logger().warning(
                    f'{len(pending)} topics (e.g. {pending[0].topic_name}) still had '
                    f'unacknowledged messages after {time.monotonic() - began:.1f} s')
                return
        waited = time.monotonic() - began
        if waited > 0.5:
            self.get_logger().info(f'waited {waited:.1f} s for subscribers to acknowledge the '
                                   f'last messages')

    def close(self) -> int:
        """Stop the threads, finish the recording, log the summary; the exit code.
        Calling it again returns the same exit code."""
        if self._closed:
            return self.exit_code
        self._closed = True
        self._stop.set()
        self._wake.set()
        if self._player.is_alive():
            self._player.join()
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
                except Mpi08Error as exc:
                    self.get_logger().error(f'recording failed: {exc}')
                    self.exit_code = 1
            self._recorder = None
        cpu = self.cpu_per_frame()
        if cpu:
            self.get_logger().info('CPU per frame: ' + ', '.join(
                f'{phase} {ms:.2f} ms' for phase, ms in cpu.items()) + ' (decode: decoding and '
                'serialising; publish: rclpy and Fast DDS; record: the MCAP writer)')
        return self.exit_code
