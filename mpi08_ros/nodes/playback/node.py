"""The ``playback`` node: a take as live ROS 2 topics, driven like ``ros2 bag play``.

Thin by design: the configuration is a :class:`PlaybackConfig` read from the node's
parameters, the timing is the pure :class:`Scheduler`, the messages come serialised
from :class:`TakeStream`, and recording goes through the shared :class:`TakeRecorder`.

Threads: the playback thread owns the schedule, the decoded frames and every publication
(it publishes on absolute monotonic deadlines with ``threading.Event.wait``, not a ROS
timer, so it neither stalls under ``use_sim_time`` nor drifts, and decodes the next
frames in the time left). Commands arrive on other threads -- services and command topics
on the executor's, keys on the keyboard's -- and only change state under the lock and
wake it; a seek, a step or a burst is carried out by the playback thread at its next
turn. The recording thread packs, compresses and writes the MCAP file off the publish
path.

Only what is consumed costs: a per-frame topic without a matched subscription that is
not recorded is neither decoded nor serialised nor published.
"""

from __future__ import annotations

import ctypes
import json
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
from std_msgs.msg import Header, Int64, String, UInt32
from std_srvs.srv import Trigger

from mpi08_ros.dataset import Take, open_take
from mpi08_ros.errors import Mpi08Error, OptionError
from mpi08_ros.messages import names
from mpi08_ros.messages.description import as_metadata
from mpi08_ros.messages.read import stamp_ns
from mpi08_ros.messages.stamps import origin_for
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import CLOCK, LATCHED, PER_FRAME, select_topics
from mpi08_ros.nodes.playback import pacing
from mpi08_ros.nodes.playback.config import (
    PARAMETERS,
    PlaybackConfig,
    config_from_values,
    config_values,
)
from mpi08_ros.nodes.playback.frames import DecodedFrame, FramePool
from mpi08_ros.nodes.playback.keyboard import KEY_MAP, Keyboard, controls_terminal
from mpi08_ros.nodes.playback.progress import StatusLine, status_text
from mpi08_ros.nodes.playback.scheduler import PlayItem, Scheduler
from mpi08_ros.nodes.playback.stats import PlaybackStats
from mpi08_ros.options import PLAYBACK_PARAMETERS, RATE
from mpi08_ros.recording.recorder import (
    RecordedTopic,
    TakeRecorder,
    calibration_attachments,
    recorded_topics,
)
from mpi08_ros.ros.parameters import declare_options, doubles_from_integers, unknown_overrides
from mpi08_ros.ros.publishers import SerializedPublisher
from mpi08_ros.ros.qos import qos_profile, topic_profile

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
#: Longest wait for acknowledgements after each frame of a burst.
BURST_ACK_TIMEOUT_S = 5.0
#: ``~/status`` is republished on every change of state, and at most this often while
#: playing.
STATUS_PERIOD_S = 0.25
#: The keys' rate step.
RATE_STEP = 1.1


#: The image types by transport: what ``record_images`` chooses between.
RAW_TYPE = 'sensor_msgs/msg/Image'
COMPRESSED_TYPE = 'sensor_msgs/msg/CompressedImage'


def _records(type_name: str, record_images: str) -> bool:
    """Whether a topic of ``type_name`` is recorded with ``record_images``."""
    if type_name == RAW_TYPE:
        return record_images in ('raw', 'both')
    if type_name == COMPRESSED_TYPE:
        return record_images in ('compressed', 'both')
    return True


def name_os_thread(name: str) -> None:
    """Give the calling thread its OS name too (Python < 3.14 does not).

    Then ``top -H``, ``/proc/PID/task/*/comm`` and profilers show mpi08-playback and
    mpi08-record.
    """
    try:
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME (Linux)
    except (OSError, AttributeError):  # another OS: names are a convenience only
        pass


class PlaybackNode(Node):
    """Publishes a take frame by frame; see docs/playback.md for topics and parameters.

    Args:
        config: the configuration. Its values are the declared parameters' defaults,
            so parameter overrides (``--ros-args -p``, ``parameter_overrides``) still
            apply; None = the options' own defaults.
        take: the take to play, already opened (None: opened from the config).
        context: the rclpy context (None = the default context).
        stop: an event that stops playback when set (e.g. by a signal handler).
        keyboard: read keys from stdin when it is the terminal in the foreground (and
            ``disable_keyboard_controls`` is false); the ``playback`` command sets it.
        **node_kwargs: passed on to :class:`rclpy.node.Node` (``parameter_overrides``,
            ``namespace``, ``start_parameter_services``, ...).

    Raises (from the constructor):
        OptionError: a parameter value is not allowed (names the parameter).
        DatasetError: the take is invalid.
        OutputError: the recording cannot be written.
    """

    def __init__(self, config: PlaybackConfig | None = None, take: Take | None = None, *,
                 context: Any = None, stop: threading.Event | None = None,
                 keyboard: bool = False, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, context=context, **node_kwargs)
        self._stop = stop or threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self._closed = False
        self.config = self._declare_parameters(config or PlaybackConfig())
        for unknown in unknown_overrides(self, PLAYBACK_PARAMETERS):
            self.get_logger().warning(unknown)
        self.take = take if take is not None else self._open_take()
        for warning in self.take.warnings:
            self.get_logger().warning(str(warning))
        # The stamp rule's origin: the first played frame is stamped with the clock now.
        now_ns = self.get_clock().now().nanoseconds or time.time_ns()
        self.stream = TakeStream(
            self.take, self.config.stream, start_frame=self.config.start_frame,
            end_frame=self.config.end_frame, publish_clock=self.config.publish_clock,
            origin_ns=origin_for(now_ns, max(self.config.start_frame, 0), self.take.fps),
            resolve=self._resolve,
            compressed_images=self.config.compressed or self.config.record_images != 'raw')
        self.start_frame, self.end_frame = self.stream.start, self.stream.end
        self.origin_ns = self.stream.origin_ns
        topics = self.stream.topics
        #: Per topic: kept by the ``topics`` / ``exclude_topics`` selection.
        self.selected = select_topics(
            [(t.name, self._resolve(t.name), t.name.lstrip('/')) for t in topics],
            self.config.topics, self.config.exclude_topics)
        #: Per topic: written to the recording (the selection, and ``record_images``).
        self.recorded = [keep and _records(topic.type_name, self.config.record_images)
                         for topic, keep in zip(topics, self.selected)]
        offered = [keep and (self.config.compressed or topic.type_name != COMPRESSED_TYPE)
                   for topic, keep in zip(topics, self.selected)]
        self._topic_publishers: list[SerializedPublisher | None] = [
            cast(SerializedPublisher, self.create_publisher(
                topic.msg_class, topic.name, topic_profile(topic, self.config.stream.qos_depth),
                publisher_class=SerializedPublisher))
            if topic.msg_class is not None and offer else None
            for topic, offer in zip(topics, offered)]
        self._per_frame = [index for index, topic in enumerate(topics)
                           if topic.role == PER_FRAME and (offered[index] or
                                                           self.recorded[index])]
        self._say_what_tf_is_live()

        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stepped = threading.Condition(self._lock)
        self._step_pending = False
        self._seek_to: int | None = None
        self._burst_left = 0
        self._interrupted = False  # a pause, step or seek since the last frame
        self._reset_order = False  # a seek: decode from the new position
        self._pacing = False  # waiting for the tracker's echo
        self._last: PlayItem | None = None  # the frame published last
        self.scheduler = Scheduler(self.start_frame, self.end_frame, self.take.fps,
                                   self.config.rate, self.config.loop, self.config.start_paused,
                                   time.monotonic())
        self.stats = PlaybackStats(late_threshold=0.5 / (self.take.fps * self.config.rate),
                                   target_fps=self.take.fps * self.config.rate)
        self._static_messages = [(topic, data) for topic, data in self.stream.static_messages()
                                 if self.selected[topic]]
        self._last_clock = 0.0
        self._create_controls()
        self.add_pre_set_parameters_callback(doubles_from_integers(PLAYBACK_PARAMETERS))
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
        #: The topics worth making, as of the last frame published (or the start).
        self._wanted: set[int] = set()
        self._order = self.scheduler.play_order()
        self._decode_seconds = 0.0  # a decaying maximum of the time one frame takes
        # Thread CPU seconds and frames, for the line logged at the end.
        self._cpu = {'decode': [0.0, 0], 'publish': [0.0, 0], 'record': [0.0, 0]}
        self._player = threading.Thread(target=self._play, name='playback', daemon=True)
        self._keyboard = (Keyboard(self._on_key) if keyboard and
                          not self.config.disable_keyboard_controls and controls_terminal()
                          else None)
        self._status_line = StatusLine(self.config.progress)
        self.get_logger().info(self._describe())

    def _describe(self) -> str:
        config = self.config
        kept = sum(self.selected)
        selection = ('' if kept == len(self.selected) else
                     f', {kept} of {len(self.selected)} topics selected')
        return (f'{self.take.take_id}: frames {self.start_frame}..{self.end_frame} of '
                f'{self.take.num_frames} at {self.take.fps:g} fps x {config.rate:g}, views '
                f'{list(self.take.views)}, {len(self.take.sensors.names)} IMUs{selection}'
                f'{", paused" if config.start_paused else ""}'
                f'{f", recording to {config.record}" if config.record else ""}'
                f'{f", paced by {self._resolve(config.pace_topic)}" if config.pace_topic else ""}')

    def _say_what_tf_is_live(self) -> None:
        """Once at start: which of /tf and /tf_static this node publishes live."""
        tf = [(t.name, p) for t, p, keep in zip(self.stream.topics, self._topic_publishers,
                                                self.selected)
              if t.name in (names.TF_TOPIC, names.TF_STATIC_TOPIC) and keep]
        live = [name for name, publisher in tf if publisher is not None]
        missing = [name for name, publisher in tf if publisher is None]
        if missing:
            self.get_logger().info(
                f'tf2_msgs is not installed here: {" and ".join(missing)} are not published '
                f'live (recordings still hold them); camera poses are on mpi08/camNN/pose and '
                f'the rig on mpi08/cameras')
        if live:
            what = {names.TF_TOPIC: 'world -> the IMU frames, per frame',
                    names.TF_STATIC_TOPIC: 'world -> the camera optical frames, latched'}
            self.get_logger().info('publishing ' + ' and '.join(
                f'{name} ({what[name]})' for name in live) + ' live')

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
                self._changed()
                self.get_logger().info(f'rate set to {parameter.value:g}')

    # --- commands: services, topics, keys --------------------------------------------------

    def _create_controls(self) -> None:
        for name, handler in (('pause', self._on_pause), ('resume', self._on_resume),
                              ('toggle_paused', self._on_toggle), ('step', self._on_step)):
            self.create_service(Trigger, f'~/{name}', handler)
        depth = 10
        self.create_subscription(Int64, '~/seek', self._on_seek, qos_profile(PER_FRAME, depth))
        self.create_subscription(UInt32, '~/burst', self._on_burst,
                                 qos_profile(PER_FRAME, depth))
        self._status = self.create_publisher(String, '~/status', qos_profile(LATCHED, 1))
        self._status_sent: tuple | None = None
        self._status_frame: int | None = None
        self._status_time = 0.0
        self._status_changed = True
        self._echoes = pacing.Echoes()
        self._pace_warned = False
        self._pace_subscription = None
        if self.config.pace_topic:
            self._pace_subscription = self.create_subscription(
                Header, self.config.pace_topic, self._on_echo,
                qos_profile(PER_FRAME, self.config.stream.qos_depth))

    def _on_seek(self, msg: Any) -> None:
        self.seek(int(msg.data))

    def _on_burst(self, msg: Any) -> None:
        self.burst(int(msg.data))

    def _on_echo(self, header: Any) -> None:
        self._echoes.add(stamp_ns(header.stamp))

    def _changed(self) -> None:
        """A command changed the state: ``~/status`` goes out at the playback thread's next turn.

        That turn is now: the playback thread is woken.
        """
        self._status_changed = True
        self._wake.set()

    def _position(self) -> str:
        return f'frame {self.scheduler.next_index} of {self.start_frame}..{self.end_frame}'

    def pause(self) -> bool:
        """Pause; False if already paused."""
        with self._lock:
            paused = self.scheduler.pause(time.monotonic())
            self._interrupted = True
        self._changed()
        return paused

    def resume(self) -> bool:
        """Resume; False if not paused."""
        with self._lock:
            resumed = self.scheduler.resume(time.monotonic())
        self._changed()
        return resumed

    def toggle_paused(self) -> bool:
        """Pause or resume; True if now paused."""
        with self._lock:
            now = time.monotonic()
            if self.scheduler.paused:
                self.scheduler.resume(now)
            else:
                self.scheduler.pause(now)
                self._interrupted = True
            paused = self.scheduler.paused
        self._changed()
        return paused

    def seek(self, frame: int) -> bool:
        """Make ``frame`` (absolute, 0-based) the next one published, playing or paused.

        The frame is taken from the current loop pass; it goes out within one frame period
        when playing. A frame outside ``[start_frame, end_frame]`` is refused (False) with
        one warning.
        """
        if not self.start_frame <= frame <= self.end_frame:
            self.get_logger().warning(
                f'seek to frame {frame} refused: this playback has frames {self.start_frame}'
                f'..{self.end_frame} (start_frame..end_frame)')
            return False
        with self._lock:
            self._seek_to = frame
        self._changed()
        return True

    def burst(self, count: int) -> bool:
        """While paused, publish the next ``count`` frames as fast as reliable delivery allows.

        Playback then stays paused (as ``ros2 bag play``'s burst). Refused (False, with one
        warning) when playing.
        """
        with self._lock:
            if not self.scheduler.paused:
                refused = True
            else:
                refused = False
                self._burst_left += count
        if refused:
            self.get_logger().warning(f'burst of {count} refused: burst needs playback to be '
                                      f'paused (~/pause, or SPACE on the terminal)')
            return False
        self._changed()
        return True

    def request_step(self) -> bool:
        """While paused, publish the next frame (without waiting for it); False otherwise."""
        with self._lock:
            if not self.scheduler.paused or self.scheduler.finished:
                return False
            self._step_pending = True
        self._changed()
        return True

    def step_back(self) -> bool:
        """While paused, publish the frame before the one published last."""
        with self._lock:
            last = self._last
            if not self.scheduler.paused or last is None or last.index <= self.start_frame:
                refused = True
            else:
                refused = False
                self._seek_to = last.index - 1
                self._step_pending = True
        if refused:
            self.get_logger().warning('step back needs playback to be paused after a frame '
                                      f'past start_frame {self.start_frame}')
            return False
        self._changed()
        return True

    def change_rate(self, factor: float) -> None:
        """Multiply the rate by ``factor`` (within its range), through the parameter.

        Going through the ``rate`` parameter means that ``ros2 param get`` shows it.
        """
        rate = min(max(self.scheduler.rate * factor, RATE.minimum or 0.0),
                   RATE.maximum or float('inf'))
        self.set_parameters([Parameter(RATE.name, Parameter.Type.DOUBLE, float(rate))])

    def _on_key(self, command: str) -> None:
        """A key pressed on the terminal (see :mod:`.keyboard`)."""
        if command == 'toggle_pause':
            self.toggle_paused()
        elif command == 'step':
            self.request_step()
        elif command == 'step_back':
            self.step_back()
        elif command == 'faster':
            self.change_rate(RATE_STEP)
        elif command == 'slower':
            self.change_rate(1 / RATE_STEP)
        elif command == 'home':
            self.seek(self.start_frame)

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response):
        response.success = self.pause()
        response.message = ('paused at ' if response.success else 'already paused at ') + \
            self._position()
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response):
        response.success = self.resume()
        response.message = ('resumed at ' if response.success else 'not paused, at ') + \
            self._position()
        return response

    def _on_toggle(self, request: Trigger.Request, response: Trigger.Response):
        paused = self.toggle_paused()
        response.success = True
        response.message = ('paused at ' if paused else 'resumed at ') + self._position()
        return response

    def _on_step(self, request: Trigger.Request, response: Trigger.Response):
        with self._lock:
            if not self.scheduler.paused:
                response.success = False
                response.message = 'step needs playback to be paused; at ' + self._position()
                return response
            if self.scheduler.finished:
                response.success = False
                response.message = 'no frame left to step to'
                return response
            index = self.scheduler.next_index if self._seek_to is None else self._seek_to
            self._step_pending = True
            self._status_changed = True
            self._wake.set()
            published = self._stepped.wait_for(lambda: not self._step_pending, timeout=10.0)
            response.success = bool(published)
            response.message = (f'stepped to frame {index}; paused at ' + self._position()
                                if published else f'frame {index} was not published in time')
        return response

    # --- ~/status ---------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        """What ``~/status`` says, as a dict.

        Its keys: ``frame`` (published last; None before the first), ``paused``, ``rate``,
        ``loop_pass`` and ``stamp_ns`` of that frame, ``next_frame`` and ``state``
        (``playing``, ``paused``, ``pacing``, ``finished``).
        """
        with self._lock:
            last = self._last
            scheduler = self.scheduler
            state = ('finished' if scheduler.finished else 'paused' if scheduler.paused
                     else 'pacing' if self._pacing else 'playing')
            return {
                'frame': None if last is None else last.index,
                'paused': scheduler.paused, 'rate': scheduler.rate,
                'loop_pass': None if last is None else last.loop_pass,
                'stamp_ns': None if last is None else self.stream.stamp_ns(last.index,
                                                                           last.loop_pass),
                'next_frame': None if scheduler.finished else (
                    scheduler.next_index if self._seek_to is None else self._seek_to),
                'state': state,
            }

    def _publish_status(self) -> None:
        """``~/status`` on a change of state, and at most 4 Hz while the frame advances."""
        status = self.status()
        key = (status['paused'], status['rate'], status['state'], status['next_frame']
               if status['paused'] else None)
        now = time.monotonic()
        if not (self._status_changed or key != self._status_sent or
                (status['frame'] != self._status_frame and
                 now - self._status_time >= STATUS_PERIOD_S)):
            return
        self._status_changed = False
        self._status_sent = key
        self._status_frame = status['frame']
        self._status_time = now
        self._status.publish(String(data=json.dumps(status)))

    def _show_progress(self) -> None:
        """The status line on a terminal (4 Hz)."""
        if not self._status_line.due():
            return
        status = self.status()
        fps = self.take.fps
        frame = status['frame']
        seconds = 0.0 if frame is None else (frame - self.start_frame + 1) / fps
        self._status_line.show(status_text(
            frame=frame, last_frame=self.end_frame, seconds=seconds,
            duration=self.stream.frames_per_pass / fps, rate=status['rate'],
            state=status['state'], late=self.stats.late_frames))

    # --- recording ----------------------------------------------------------------------

    def _start_recording(self, path: Path) -> None:
        resolved = [self._resolve(topic.name) for topic in self.stream.topics]
        every = recorded_topics(self.stream.topics, resolved, self.config.stream.qos_depth)
        topics: list[RecordedTopic | None] = [
            topic if keep else None for topic, keep in zip(every, self.recorded)]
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

    # --- publishing -------------------------------------------------------------------------

    def _publish(self, topic: int, data: bytes) -> None:
        """One message outside the frames (latched topics, the paused /clock)."""
        publisher = self._topic_publishers[topic]
        if publisher is not None:
            publisher.publish_serialized(data)
        if self._record_queue is not None:
            self._record_queue.put((topic, data, self.get_clock().now().nanoseconds))

    def wanted_topics(self) -> set[int]:
        """The indices of the per-frame topics (and /clock) worth making now.

        A topic is worth making when selected, and recorded or read by a matched
        subscription.
        """
        wanted = set()
        recording = self._recorder is not None
        recorded = self.recorded
        publishers = self._topic_publishers
        for index in self._per_frame:
            publisher = publishers[index]
            if (recording and recorded[index]) or (
                    publisher is not None and publisher.get_subscription_count()):
                wanted.add(index)
        clock = self.stream.clock_topic
        if clock is not None and self.selected[clock]:
            wanted.add(clock)
        return wanted

    def _publish_frame(self, frame: DecodedFrame) -> None:
        """Every message of a frame in order; then the frame goes to the recorder."""
        cpu = time.thread_time()
        self._wanted = self.wanted_topics()  # the frames decoded next are made for these
        if self._wanted:
            self._pool.complete(frame, self._wanted)  # a reader that came meanwhile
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
        """Thread CPU milliseconds per frame so far, of the phases that ran.

        ``decode`` (decode and serialise: this package), ``publish`` (rclpy and Fast DDS, in
        the playback thread), ``record`` (pack, compress, write: the record thread).
        """
        return {phase: seconds * 1e3 / frames for phase, (seconds, frames) in self._cpu.items()
                if frames}

    # --- the playback thread ------------------------------------------------------------------

    def start(self) -> None:
        """Start playing (and reading keys, on a terminal)."""
        if self._keyboard is not None:
            self._keyboard.start()
            self.get_logger().info(KEY_MAP)
        self._player.start()

    def _play(self) -> None:
        name_os_thread('mpi08-playback')
        try:
            for topic, data in self._static_messages:
                self._publish(topic, data)
            self._publish_status()
            self._wait_for_subscribers()
            self._wanted = self.wanted_topics()
            self._decode_ahead(None)  # the first frames ready, so the start is not a burst
            with self._lock:  # the first frame is due now, not when the node was built
                self.scheduler.restart_clock(time.monotonic())
            while not self._stop.is_set() and self._play_next():
                pass
            self._publish_status()
            self._wait_for_acks()
        except Mpi08Error as exc:
            self.get_logger().error(f'playback failed: {exc}')
            self.exit_code = 1
        except Exception:  # a bug: keep its traceback
            self.get_logger().error('playback failed:\n' + traceback.format_exc())
            self.exit_code = 1
        finally:
            self._discard_ahead()
            self.done.set()

    def _discard_ahead(self) -> None:
        """Give back the frames decoded ahead (a seek, or the end)."""
        while self._ahead:
            entry = self._ahead.popleft()
            if isinstance(entry, DecodedFrame):
                self._pool.discard(entry)

    def _take_commands(self) -> tuple[bool, bool]:
        """Apply a pending seek; decide whether the next frame goes out now, not at its deadline.

        Called with the lock held.

        Returns:
            (stepping, bursting): whether the next frame is a step, or part of a burst.
        """
        if self._seek_to is not None:
            self.scheduler.seek(self._seek_to, time.monotonic())
            self._seek_to = None
            self._interrupted = True
            self._reset_order = True  # the frames decoded ahead are for the old position
        if self.scheduler.finished or not self.scheduler.paused:
            self._burst_left = 0
            if self._step_pending:  # resumed meanwhile: the frame goes out as played
                self._step_pending = False
                self._stepped.notify_all()
            return False, False
        if self._step_pending:
            self.scheduler.step(time.monotonic())
            return True, False
        if self._burst_left > 0:
            self.scheduler.step(time.monotonic())
            return False, True
        return False, False

    def _play_next(self) -> bool:
        """Publish the next frame when it is due (or decode ahead, or wait a little).

        Returns False when done.
        """
        if self._status_changed:
            self._publish_status()
        with self._lock:
            stepping, bursting = self._take_commands()
            if self.scheduler.finished:
                return False
            due = self.scheduler.due()
            paused = self.scheduler.paused
            reset, self._reset_order = self._reset_order, False
            order = self.scheduler.play_order() if reset else None
        if order is not None:
            self._discard_ahead()
            self._order = order
        if not (stepping or bursting):
            remaining = PAUSED_CLOCK_PERIOD_S if due is None else due - time.monotonic()
            if remaining > 0:
                self._decode_ahead(due)
                remaining = PAUSED_CLOCK_PERIOD_S if due is None else due - time.monotonic()
            if remaining > 0:
                if paused:
                    self._publish_paused_clock()
                self._publish_status()
                self._show_progress()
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
            interrupted = stepping or bursting or self._interrupted
            self.stats.record(began if due is None else due, began, continuous=not interrupted,
                              target_fps=self.take.fps * self.scheduler.rate)
            if interrupted:  # the first frame after a seek, step or pause: say where now
                self._status_changed = True
            self._interrupted = stepping or bursting
            assert item.count == self.scheduler.played, 'decoded out of step with the scheduler'
            self.scheduler.frame_done()
            self._last = item
            if stepping:
                self._step_pending = False
                self._stepped.notify_all()
            if bursting:
                self._burst_left -= 1
                if self._burst_left == 0:
                    self._status_changed = True
        if bursting:
            self._wait_for_acks_of_frame()
        if self.config.pace_topic:
            self._wait_for_echo(item)
        self._publish_status()
        self._show_progress()
        if self.config.loop and item.index == self.end_frame:
            self._log_info(self.stats.end_pass(item.loop_pass))
        return True

    def _wait_for_echo(self, item: PlayItem) -> None:
        """Lock-step: hold the next frame until the tracker echoed this one's stamp.

        The wait ends at the latest after ``pace_timeout`` (seconds); ``rate`` stays the
        upper bound.
        """
        stamp = self.stream.stamp_ns(item.index, item.loop_pass)
        with self._lock:
            self._pacing = True
        outcome = self._echoes.wait_for(
            stamp, self.config.pace_timeout,
            lambda: self._stop.is_set() or self._seek_to is not None)
        now = time.monotonic()
        with self._lock:
            self._pacing = False
            if outcome == pacing.TIMED_OUT:
                self.stats.pace_timeouts += 1
            next_due = self.scheduler.due()
            if next_due is not None and next_due < now:
                # The tracker set the pace: the next frame is due now, not late.
                self.stats.paced += 1
                self.scheduler.restart_clock(now)
        if outcome == pacing.TIMED_OUT and not self._pace_warned:
            self._pace_warned = True
            self.get_logger().warning(
                f'no echo of frame {item.index} (stamp {stamp} ns) on '
                f'{self._resolve(self.config.pace_topic)} within pace_timeout '
                f'{self.config.pace_timeout:g} s: going on (warned once; the summary counts '
                f'the timeouts)')

    def _wait_for_acks_of_frame(self) -> None:
        """Wait until the subscribers acknowledged the frame just published, in a burst.

        A burst goes as fast as reliable delivery allows: each frame is acknowledged by
        the subscribers (or BURST_ACK_TIMEOUT_S passes) before the next.
        """
        deadline = time.monotonic() + BURST_ACK_TIMEOUT_S
        for index in self._per_frame:
            publisher = self._topic_publishers[index]
            if publisher is None:
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self._stop.is_set():
                return
            publisher.wait_for_all_acked(Duration(seconds=remaining))

    def _decode_ahead(self, due: float | None) -> None:
        """Decode the next frames while there is time before ``due``.

        ``due`` is a :func:`time.monotonic` time in seconds (None: no deadline, e.g.
        paused). With none decoded yet, the next one is decoded anyway: it is due first,
        so starting now makes it least late.
        """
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
            frame = self._pool.decode(item, self._frame_users, self._stop,
                                      topics=self._wanted)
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
        if clock is None or not self.selected[clock] or \
                now - self._last_clock < PAUSED_CLOCK_PERIOD_S:
            return
        self._last_clock = now
        with self._lock:
            seconds = self.scheduler.data_time(now)
        stamp = self.stream.stamp_ns(self.start_frame) + round(seconds * 1e9)
        self._publish(clock, self.stream.clock_message(stamp))

    def matched_subscriptions(self) -> int:
        """Subscriptions matched by the publishers of the per-frame topics, summed."""
        publishers = [self._topic_publishers[index] for index in self._per_frame]
        return sum(p.get_subscription_count() for p in publishers if p is not None)

    def _ready(self, wanted: int) -> bool:
        """Whether ``wanted`` subscriptions matched on the per-frame topics.

        With lock-step, the tracker's echo publisher must be matched too (or its first
        echo could be lost).
        """
        paced = self._pace_subscription is None or \
            self._pace_subscription.get_publisher_count() > 0
        return paced and self.matched_subscriptions() >= wanted

    def _wait_for_subscribers(self) -> None:
        wanted = self.config.wait_for_subscribers
        if not wanted:
            return
        timeout = self.config.wait_for_subscribers_timeout
        deadline = time.monotonic() + timeout
        echo = f' and a publisher on {self._resolve(self.config.pace_topic)}' \
            if self.config.pace_topic else ''
        self.get_logger().info(f'waiting for {wanted} subscriptions on the per-frame '
                               f'topics{echo}')
        while not self._stop.is_set() and not self._ready(wanted):
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'only {self.matched_subscriptions()} of {wanted} subscriptions matched on '
                    f'the per-frame topics{echo} after {timeout:g} s; starting anyway')
                return
            time.sleep(0.01)

    def _wait_for_acks(self) -> None:
        """Bounded wait until reliable subscribers acknowledged everything published.

        Up to ACK_TIMEOUT_S at the end of the take, STOP_ACK_TIMEOUT_S once stopped
        (Ctrl-C), so that what was published before a stop still arrives.
        """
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

    def _log_info(self, text: str) -> None:
        """A log line, with the terminal's status line out of its way."""
        self._status_line.clear()
        self.get_logger().info(text)

    def close(self) -> int:
        """Stop the threads, finish the recording, log the summary; the exit code.

        Calling it again returns the same exit code.
        """
        if self._closed:
            return self.exit_code
        self._closed = True
        self._stop.set()
        self._wake.set()
        if self._keyboard is not None:
            self._keyboard.stop()
        if self._player.is_alive():
            self._player.join()
        self._status_line.clear()
        self.get_logger().info(self.stats.summary(self._resolve(self.config.pace_topic)
                                                  if self.config.pace_topic else ''))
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
            meaning = {'decode': 'decoding and serialising', 'publish': 'rclpy and Fast DDS',
                       'record': 'the MCAP writer'}
            self.get_logger().info('CPU per frame: ' + ', '.join(
                f'{phase} {ms:.2f} ms' for phase, ms in cpu.items()) + ' (' + '; '.join(
                f'{phase}: {meaning[phase]}' for phase in cpu) + ')')
        return self.exit_code
