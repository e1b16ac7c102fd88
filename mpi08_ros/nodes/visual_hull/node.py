"""The ``visual_hull`` node: a downstream consumer of the stream, written as a tracker would be.

It finds the views (every ``mpi08/cam<NN>`` whose ``silhouette``, ``camera_info``
and ``pose`` topics are in the graph, or the ``views`` parameter), reads each
camera's latched pose (Transient Local: the extrinsics, since ``/tf_static``
needs tf2_msgs) and the latched ``mpi08/mesh`` (the size of the carving box),
plans one voxel grid, and only then subscribes to the per-frame topics. It pairs
every view's camera_info and silhouette by identical stamp
(:class:`~mpi08_ros.ros.sync.ExactTimeSync`), carves the frame's visual hull
with :func:`mpi08_ros.geometry.carve` on a worker thread, and publishes the kept
voxel centres as ``mpi08/visual_hull`` (``sensor_msgs/PointCloud2``, x y z float32,
metres, the poses' world frame, the frame's stamp). Callbacks never block: when
carving is slower than the stream, the worker takes the newest complete frame and
the ones it never took are counted as skipped.

Startup order, so that no frame is lost to discovery: the cloud publisher exists
from the start; the camera subscriptions are made once the geometry is known and
(with ``wait_for_subscribers``) once that many subscriptions are matched on the
cloud topic, so a playback node with ``wait_for_subscribers`` = 2 x views starts
only when this node and its own subscribers are ready.
"""

from __future__ import annotations

import collections
import functools
import re
import statistics
import threading
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from visualization_msgs.msg import Marker

from mpi08_ros.errors import Mpi08Error, OptionError
from mpi08_ros.geometry import (
    Bounds,
    GridTooLarge,
    PinholeCamera,
    VoxelGrid,
    camera,
    carve,
    common_view_centre,
    hull_bounds,
    plan_grid,
)
from mpi08_ros.messages import names, read
from mpi08_ros.messages.stamps import time_msg
from mpi08_ros.messages.topics import LATCHED, PER_FRAME
from mpi08_ros.options import (
    BOX_SIZE,
    HULL_QOS_DEPTH,
    HULL_VIEWS,
    HULL_WAIT_FOR_SUBSCRIBERS,
    VISUAL_HULL_PARAMETERS,
    VOXEL_SIZE,
    WAIT_FOR_SUBSCRIBERS_TIMEOUT,
    check_fields,
)
from mpi08_ros.ros.parameters import declare_options, unknown_overrides
from mpi08_ros.ros.qos import qos_profile
from mpi08_ros.ros.sync import ExactTimeSync, Newest, Synced

NODE_NAME = 'mpi08_visual_hull'
CLOUD_TOPIC = 'mpi08/visual_hull'
#: Graph polling and start-up bookkeeping period, seconds (a steady-clock timer, so it
#: runs under use_sim_time too).
TICK_S = 0.1
#: Found views must stay the same this long before they are used: a publisher's
#: topics are announced one by one, and a poll can fall between two of them.
DISCOVERY_SETTLE_S = 0.5
#: How often "still waiting for ..." is logged, seconds.
WAITING_LOG_S = 5.0
#: Per-frame durations kept for the summary's median.
DURATIONS_KEPT = 10_000
#: Rejected frames logged one by one before the rest are only counted.
REJECTIONS_LOGGED = 5
_TOPIC_TYPES = {'silhouette': 'sensor_msgs/msg/Image',
                'camera_info': 'sensor_msgs/msg/CameraInfo',
                'pose': 'geometry_msgs/msg/PoseStamped'}


@dataclass(frozen=True)
class HullConfig:
    """The node's parameters, read once (meanings in :data:`VISUAL_HULL_PARAMETERS`).

    Attributes:
        voxel_size: voxel edge, metres.
        views: views to carve from; () = every view found in the graph.
        qos_depth: history depth of the camera subscriptions and the cloud publisher,
            and the most incomplete stamps the synchroniser buffers.
        box_size: edge of the carving cube, metres; 0 = from the latched mesh.
        wait_for_subscribers: subscriptions on the cloud topic to wait for before
            subscribing to the cameras.
        wait_for_subscribers_timeout: seconds to wait for them.
    """

    voxel_size: float = VOXEL_SIZE.default
    views: tuple[int, ...] = ()
    qos_depth: int = HULL_QOS_DEPTH.default
    box_size: float = BOX_SIZE.default
    wait_for_subscribers: int = HULL_WAIT_FOR_SUBSCRIBERS.default
    wait_for_subscribers_timeout: float = WAIT_FOR_SUBSCRIBERS_TIMEOUT.default

    def __post_init__(self) -> None:
        check_fields(self, VISUAL_HULL_PARAMETERS)
        if len(set(self.views)) != len(self.views):
            raise HULL_VIEWS.error(f'{list(self.views)} names a view more than once')

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> HullConfig:
        """From a name -> value mapping holding the parameters' names."""
        return cls(**{option.name: values[option.name] for option in VISUAL_HULL_PARAMETERS
                      if option.name in values})


class HullStats:
    """What the summary reports; written by the worker, read after it stopped.

    Attributes:
        carved: frames carved and published.
        rejected: complete frames whose messages could not be used, or whose carve
            was refused (e.g. all-foreground masks).
        carve_s: per frame (the last :data:`DURATIONS_KEPT`), seconds in
            :func:`~mpi08_ros.geometry.carve` (wall time).
        carve_cpu_s: the same, CPU time of the carving thread (steadier under load).
        frame_s: per frame, seconds from the synced messages to the published cloud.
        points: total points published.
    """

    def __init__(self) -> None:
        self.carved = 0
        self.rejected = 0
        self.carve_s: collections.deque[float] = collections.deque(maxlen=DURATIONS_KEPT)
        self.carve_cpu_s: collections.deque[float] = collections.deque(maxlen=DURATIONS_KEPT)
        self.frame_s: collections.deque[float] = collections.deque(maxlen=DURATIONS_KEPT)
        self._carve_total = 0.0
        self._carve_cpu_total = 0.0
        self._frame_total = 0.0
        self.points = 0

    def record(self, carve_s: float, carve_cpu_s: float, frame_s: float, points: int) -> None:
        """One published frame (seconds)."""
        self.carved += 1
        self.carve_s.append(carve_s)
        self.carve_cpu_s.append(carve_cpu_s)
        self.frame_s.append(frame_s)
        self._carve_total += carve_s
        self._carve_cpu_total += carve_cpu_s
        self._frame_total += frame_s
        self.points += points

    def summary(self, complete: int, skipped: int, incomplete: int, late: int) -> str:
        """One line: frames carved, skipped, rejected, incomplete; carve times in ms."""
        text = (f'carved {self.carved} of {complete} complete frames (skipped {skipped}, '
                f'rejected {self.rejected}; {incomplete} incomplete, {late} late messages)')
        if self.carved:
            text += (f', carve {1000 * self._carve_total / self.carved:.1f} ms average '
                     f'(p50 {1000 * statistics.median(self.carve_s):.1f}, max '
                     f'{1000 * max(self.carve_s):.1f}; CPU '
                     f'{1000 * self._carve_cpu_total / self.carved:.1f} ms average, p50 '
                     f'{1000 * statistics.median(self.carve_cpu_s):.1f}), '
                     f'{1000 * self._frame_total / self.carved:.1f} ms a frame from messages '
                     f'to cloud, {self.points // self.carved} points a cloud')
        return text


class VisualHullNode(Node):
    """Carves and publishes the visual hull of every frame it can; see the module docstring.

    Args:
        config: parameter defaults (overrides still apply); None = the options'.
        context: the rclpy context (None = the default context).
        stop: an event that stops the node when set (e.g. by a signal handler).
        **node_kwargs: passed on to :class:`rclpy.node.Node`.

    Attributes:
        done: set when the node failed (``exit_code`` 1) and should be closed.

    Raises (from the constructor):
        OptionError: a parameter value is not allowed.
    """

    def __init__(self, config: HullConfig | None = None, *, context: Any = None,
                 stop: threading.Event | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, context=context, **node_kwargs)
        defaults = config or HullConfig()
        self.config = HullConfig.from_values(declare_options(
            self, VISUAL_HULL_PARAMETERS,
            {option.name: getattr(defaults, option.name) for option in
             VISUAL_HULL_PARAMETERS}))
        for unknown in unknown_overrides(self, VISUAL_HULL_PARAMETERS):
            self.get_logger().warning(unknown)
        self._stop = stop or threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self._closed = False
        self.stats = HullStats()
        self.publisher = self.create_publisher(PointCloud2, CLOUD_TOPIC,
                                               qos_profile(PER_FRAME, self.config.qos_depth))
        self.views: tuple[int, ...] = ()
        self.world_frame = ''
        self.grid: VoxelGrid | None = None
        self._world_to_camera: dict[int, np.ndarray] = {}
        self._poses: dict[int, PoseStamped] = {}
        self._mesh: Marker | None = None
        self._sync: ExactTimeSync | None = None
        self._mailbox: Newest[Synced] = Newest()
        self._found: tuple[int, ...] = ()
        self._found_since = 0.0
        self._state = ''
        self._waiting_since = self._last_waiting_log = 0.0
        self._enter('discovering')
        self._worker = threading.Thread(target=self._work, name='carve', daemon=True)
        self._timer = self.create_timer(TICK_S, self._tick,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        views = list(self.config.views) or 'every view found'
        self.get_logger().info(
            f'visual hull of {views} at {self.config.voxel_size:g} m voxels on '
            f'{self.resolve_topic_name(CLOUD_TOPIC)}')

    @property
    def state(self) -> str:
        """Where start-up is: ``discovering``, ``calibrating``, ``waiting``, then ``running``.

        ``discovering`` finds the views, ``calibrating`` awaits their poses and the mesh,
        ``waiting`` awaits subscribers of the cloud.
        """
        return self._state

    def start(self) -> None:
        """Start the carving worker (the start-up runs in the executor's timer)."""
        self._worker.start()

    # --- start-up, on the executor's thread ---------------------------------------------

    def _tick(self) -> None:
        try:
            if self._state == 'discovering':
                self._discover()
            if self._state == 'calibrating':
                self._calibrate()
            if self._state == 'waiting':
                self._wait_for_subscribers()
        except Mpi08Error as exc:
            self._fail(f'parameter {exc.name}: {exc.problem}' if isinstance(exc, OptionError)
                       else str(exc))

    def _enter(self, state: str) -> None:
        self._state = state
        self._waiting_since = self._last_waiting_log = time.monotonic()

    def _fail(self, message: str) -> None:
        self.get_logger().error(message)
        self.exit_code = 1
        self._timer.cancel()
        self.done.set()

    def _waiting(self, what: str) -> None:
        now = time.monotonic()
        if now - self._last_waiting_log >= WAITING_LOG_S:
            self._last_waiting_log = now
            self.get_logger().info(f'still waiting for {what} '
                                   f'({now - self._waiting_since:.0f} s)')

    def find_views(self) -> tuple[int, ...]:
        """Views whose silhouette, camera_info and pose topics are all in the graph.

        The topics must have the expected types and be under this node's namespace.
        """
        prefix = self.resolve_topic_name('mpi08')
        pattern = re.compile(re.escape(prefix) + r'/cam(\d{2,})/(silhouette|camera_info|pose)')
        kinds: dict[int, set[str]] = collections.defaultdict(set)
        for topic, types in self.get_topic_names_and_types():
            match = pattern.fullmatch(topic)
            if match and _TOPIC_TYPES[match[2]] in types:
                view = int(match[1])
                if names.camera_name(view) == f'cam{match[1]}':  # cam007 is not view 7
                    kinds[view].add(match[2])
        return tuple(sorted(view for view, found in kinds.items() if len(found) == 3))

    def _discover(self) -> None:
        if self.config.views:
            self._watch(self.config.views)
            return
        now = time.monotonic()
        found = self.find_views()
        if found != self._found:
            self._found, self._found_since = found, now
        elif found and now - self._found_since >= DISCOVERY_SETTLE_S:
            self.get_logger().info(f'found views {list(found)}')
            self._watch(found)
            return
        self._waiting('mpi08/cam<NN>/silhouette, camera_info and pose topics')

    def _watch(self, views: Sequence[int]) -> None:
        """Subscribe to the latched poses (and mesh) of ``views``."""
        self.views = tuple(views)
        latched = qos_profile(LATCHED, 1)
        for view in self.views:
            self.create_subscription(PoseStamped, names.pose_topic(view),
                                     functools.partial(self._on_pose, view), latched)
        if not self.config.box_size:
            self.create_subscription(Marker, names.MESH_TOPIC, self._on_mesh, latched)
        self._enter('calibrating')

    def _on_pose(self, view: int, msg: PoseStamped) -> None:
        self._poses[view] = msg

    def _on_mesh(self, msg: Marker) -> None:
        self._mesh = msg

    def _calibrate(self) -> None:
        missing = [names.pose_topic(view) for view in self.views if view not in self._poses]
        if not self.config.box_size and self._mesh is None:
            missing.append(f'{names.MESH_TOPIC} (or set {BOX_SIZE.name})')
        if missing:
            self._waiting('the latched ' + ', '.join(missing))
            return
        self._plan()
        self._enter('waiting')

    def _plan(self) -> None:
        """The world frame, each camera's world -> camera transform, and the grid."""
        frames = {self._poses[view].header.frame_id for view in self.views}
        if len(frames) != 1:
            raise read.MessageError(f'the camera poses are in different frames: '
                                        f'{sorted(frames)}')
        self.world_frame = frames.pop()
        for view in self.views:
            try:
                self._world_to_camera[view] = read.world_to_camera(self._poses[view].pose)
            except read.MessageError as exc:
                raise read.MessageError(
                    f'{self.resolve_topic_name(names.pose_topic(view))}: {exc}') from None
        # Where the optical axes meet depends on the extrinsics alone: K is a placeholder.
        cameras = [camera(np.eye(3), self._world_to_camera[view], (1, 1)) for view in self.views]
        bounds = self._bounds(cameras)
        try:
            self.grid = plan_grid(bounds, self.config.voxel_size)
        except GridTooLarge as exc:
            raise VOXEL_SIZE.error(str(exc)) from None
        edge = self.grid.side * self.grid.voxel_size
        centre = ', '.join(f'{c:.2f}' for c in bounds.centre)
        self.get_logger().info(
            f'views {list(self.views)} in {self.world_frame}: a {self.grid.side}^3 grid of '
            f'{self.grid.voxel_size:g} m voxels, a {edge:.2f} m cube centred at ({centre})')

    def _bounds(self, cameras: Sequence[PinholeCamera]) -> Bounds:
        if self.config.box_size:
            centre, rms = common_view_centre(cameras)
            return Bounds(centre=centre, half_size=self.config.box_size / 2.0, axis_rms=rms,
                          mesh_extent=0.0)
        assert self._mesh is not None
        mesh = self.resolve_topic_name(names.MESH_TOPIC)
        if self._mesh.header.frame_id != self.world_frame:
            raise read.MessageError(f'{mesh} is in {self._mesh.header.frame_id!r}, the '
                                        f'camera poses in {self.world_frame!r}')
        points = read.marker_points(self._mesh)
        if len(points) == 0:
            raise read.MessageError(f'{mesh} has no points: set {BOX_SIZE.name}')
        # The geometry package's rule: half the box's edge is the mesh's largest side.
        return hull_bounds(cameras, points)

    def _wait_for_subscribers(self) -> None:
        wanted = self.config.wait_for_subscribers
        matched = self.publisher.get_subscription_count()
        if matched < wanted:
            waited = time.monotonic() - self._waiting_since
            if waited <= self.config.wait_for_subscribers_timeout:
                self._waiting(f'{wanted} subscriptions on {self.publisher.topic_name} '
                              f'({matched} matched)')
                return
            self.get_logger().warning(
                f'only {matched} of {wanted} subscriptions matched on '
                f'{self.publisher.topic_name} after {waited:.0f} s; subscribing anyway')
        self._subscribe()
        self._timer.cancel()
        self._enter('running')

    def _subscribe(self) -> None:
        """The per-frame subscriptions: camera_info and silhouette of every view."""
        keys = [(view, kind) for view in self.views for kind in ('camera_info', 'silhouette')]
        # As deep as the subscriptions' history: on a loaded machine the small camera_info
        # messages run many frames ahead of the 1 MB images of their frame.
        self._sync = ExactTimeSync(keys, max_pending=self.config.qos_depth)
        qos = qos_profile(PER_FRAME, self.config.qos_depth)
        for view, kind in keys:
            msg_class, topic = ((CameraInfo, names.camera_info_topic(view)) if kind ==
                                'camera_info' else (Image, names.silhouette_topic(view)))
            self.create_subscription(msg_class, topic,
                                     functools.partial(self._on_message, (view, kind)), qos)
        self.get_logger().info(f'subscribed to camera_info and silhouette of '
                               f'{len(self.views)} views')

    def _on_message(self, key: tuple[int, str], msg: CameraInfo | Image) -> None:
        assert self._sync is not None
        synced = self._sync.add(key, read.stamp_ns(msg.header.stamp), msg)
        if synced is not None:
            self._mailbox.put(synced)

    # --- the worker ---------------------------------------------------------------------

    def _work(self) -> None:
        try:
            while True:
                synced = self._mailbox.take()
                if synced is None:
                    return
                try:
                    self._carve(synced)
                except (read.MessageError, GridTooLarge) as exc:
                    self.stats.rejected += 1
                    if self.stats.rejected <= REJECTIONS_LOGGED:
                        self.get_logger().warning(
                            f'frame stamped {synced.stamp_ns} ns not carved: {exc}'
                            + (' (further rejections are only counted)'
                               if self.stats.rejected == REJECTIONS_LOGGED else ''))
        except Exception:  # a bug: keep its traceback, and stop
            self.get_logger().error('carving failed:\n' + traceback.format_exc())
            self.exit_code = 1
            self.done.set()

    def _carve(self, synced: Synced) -> None:
        """Carve one frame and publish its cloud."""
        assert self.grid is not None
        began = time.perf_counter()
        masks, cameras = [], []
        for view in self.views:
            info = synced.messages[(view, 'camera_info')]
            image = synced.messages[(view, 'silhouette')]
            try:
                K, size = read.intrinsics(info)
                mask = read.mask(image)
                if mask.shape != (size[1], size[0]):
                    raise read.MessageError(
                        f'the silhouette is {mask.shape[1]}x{mask.shape[0]} pixels, its '
                        f'camera_info says {size[0]}x{size[1]}')
            except read.MessageError as exc:
                raise read.MessageError(f'{names.camera_name(view)}: {exc}') from None
            masks.append(mask)
            cameras.append(camera(K, self._world_to_camera[view], size))
        carve_began, cpu_began = time.perf_counter(), time.thread_time()
        hull = carve(masks, cameras, self.grid)
        carved, cpu = time.perf_counter(), time.thread_time() - cpu_began
        self.publisher.publish(read.point_cloud(hull.centres, time_msg(synced.stamp_ns),
                                                    self.world_frame))
        self.stats.record(carved - carve_began, cpu, time.perf_counter() - began, hull.count)

    # --- the end ------------------------------------------------------------------------

    def summary(self) -> str:
        """The one-line summary (valid once :meth:`close` stopped the worker)."""
        sync = self._sync
        return self.stats.summary(
            complete=sync.emitted if sync else 0, skipped=self._mailbox.replaced,
            incomplete=sync.dropped if sync else 0, late=sync.late if sync else 0)

    def close(self) -> int:
        """Stop the worker (after the frame it is carving), log the summary; the exit code.

        Calling it again returns the same exit code.
        """
        if self._closed:
            return self.exit_code
        self._closed = True
        self._stop.set()
        self._timer.cancel()
        self._mailbox.close()
        if self._worker.is_alive():
            self._worker.join()
        self.get_logger().info(self.summary())
        return self.exit_code
