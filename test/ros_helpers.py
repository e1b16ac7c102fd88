"""Real DDS: the playback node in-process or as a process, heard by rclpy subscribers.

Every test that waits for subscribers uses what the *publisher* reports: the node's
``wait_for_subscribers`` (subscriptions matched on its per-frame topics), never a
fixed sleep nor the subscriber's view of the graph.
"""

from __future__ import annotations

import itertools
import json
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

from shm import clean_stale_fastdds_files

BIN = Path(sys.executable).parent
#: The one command: ``mpi08 <verb> ...``.
MPI08 = str(BIN / 'mpi08')
NODE = '/mpi08_playback'
_names = itertools.count()


class NodeProcess:
    """``playback --ros-args -p ...`` (or ``command --ros-args -p ...``) as a subprocess
    with its own domain."""

    def __init__(self, env: dict, tmp_path: Path, command: list[str] | None = None,
                 params_file: Path | None = None, **parameters) -> None:
        args = list(command or [MPI08, 'playback']) + ['--ros-args']
        if params_file is not None:
            args += ['--params-file', str(params_file)]
        for name, value in parameters.items():
            if isinstance(value, bool):
                value = 'true' if value else 'false'
            elif isinstance(value, (list, tuple)):
                value = '[' + ','.join(str(v) for v in value) + ']'
            args += ['-p', f'{name}:={value}']
        number = next(_names)
        self.stdout_path = tmp_path / f'node_{number}.out'
        self.stderr_path = tmp_path / f'node_{number}.err'
        self._out = open(self.stdout_path, 'w')
        self._err = open(self.stderr_path, 'w')
        self.process = subprocess.Popen(args, env=env, stdout=self._out, stderr=self._err)

    def wait(self, timeout: float = 60.0) -> int:
        try:
            return self.process.wait(timeout)
        finally:
            self._out.flush()
            self._err.flush()

    def signal(self, signum: int = signal.SIGINT) -> None:
        self.process.send_signal(signum)

    @property
    def log(self) -> str:
        self._out.flush()
        self._err.flush()
        return self.stdout_path.read_text() + self.stderr_path.read_text()

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)
        self._out.close()
        self._err.close()


def child_line(process: subprocess.Popen, prefix: str = '{') -> str:
    """The next line a child process writes of its own (starting with ``prefix``).

    Fast DDS logs its errors on stdout too, e.g. "Failed init_port ...: open_and_lock_file
    failed" when the shared-memory port it tried is held by another participant (it then
    takes another): such lines are not the child's and are skipped.
    """
    logged = []
    for line in process.stdout:
        if line.startswith(prefix):
            return line
        logged.append(line)
    stderr = process.stderr.read() if process.stderr else ''
    raise AssertionError(f'the process ended before its line: {"".join(logged)}{stderr}')


def child_json(process: subprocess.Popen) -> dict:
    """The next JSON line of a child process (see :func:`child_line`)."""
    return json.loads(child_line(process))


def frame_qos(depth: int = 2000) -> QoSProfile:
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Graph:
    """A private rclpy context on one domain, with an executor spinning in a thread."""

    def __init__(self, domain_id: int, args: list[str] | None = None) -> None:
        clean_stale_fastdds_files()  # see test/shm.py
        self.context = Context()
        rclpy.init(args=args, context=self.context, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def add(self, node: Node) -> Node:
        self.executor.add_node(node)
        return node

    def close(self) -> None:
        self._running = False
        self._thread.join(5)
        for node in list(self.executor.get_nodes()):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def nodes_started_in(graph: Graph, build) -> Iterator:
    """The body of a fixture that starts nodes in ``graph``: yields ``start(**parameters)``,
    which builds a node with those parameter overrides (``build(overrides, **options)``;
    options are the keywords that are not parameters), adds it to the graph and starts it;
    afterwards every node started is closed."""
    started = []

    def start(**parameters):
        options = {name: parameters.pop(name) for name in list(parameters)
                   if name.startswith('use_')}
        node = build([Parameter(name, value=value) for name, value in parameters.items()],
                     **options)
        graph.add(node)
        node.start()
        started.append(node)
        return node
    yield start
    for node in started:
        node.close()


class Listener:
    """An rclpy node that records raw messages of the topics it subscribes.

    Args:
        graph: where it lives, or an environment dict whose ROS_DOMAIN_ID to join
            with a graph of its own (closed with the listener).
        topics: (absolute name, message class, role) to subscribe to.
    """

    def __init__(self, graph: Graph | dict, topics, name: str = 'listener') -> None:
        self._own_graph = not isinstance(graph, Graph)
        self.graph = Graph(int(graph['ROS_DOMAIN_ID'])) if self._own_graph else graph
        self.node = Node(f'{name}_{next(_names)}', context=self.graph.context)
        self.received: dict[str, list[tuple[float, bytes]]] = defaultdict(list)
        self.classes = {}
        self.roles = {}
        self._lock = threading.Lock()
        self.subscriptions = {}
        for topic, msg_class, role in topics:
            self.roles[topic] = role
            qos = latched_qos() if role == 'latched' else frame_qos()
            if role == 'clock':
                qos = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)
            self.classes[topic] = msg_class
            self.subscriptions[topic] = self.node.create_subscription(
                msg_class, topic, self._callback(topic), qos, raw=True)
        self.graph.add(self.node)

    @property
    def frame_subscriptions(self) -> int:
        """How many per-frame subscriptions this listener holds: what the node's
        ``wait_for_subscribers`` counts."""
        return sum(1 for role in self.roles.values() if role == 'frame')

    def _callback(self, topic: str):
        def store(data: bytes) -> None:
            with self._lock:
                self.received[topic].append((time.monotonic(), bytes(data)))
        return store

    def wait_for(self, predicate, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if predicate(self.received):
                    return True
            time.sleep(0.01)
        return False

    def count(self, topic: str) -> int:
        with self._lock:
            return len(self.received[topic])

    def messages(self, topic: str) -> list:
        with self._lock:
            raw = [data for _, data in self.received[topic]]
        return [deserialize_message(data, self.classes[topic]) for data in raw]

    def raw(self, topic: str) -> list[bytes]:
        with self._lock:
            return [data for _, data in self.received[topic]]

    def times(self, topic: str) -> list[float]:
        with self._lock:
            return [t for t, _ in self.received[topic]]

    def call(self, service: str, timeout: float = 20.0, service_type=Trigger, request=None):
        client = self.node.create_client(service_type, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f'service {service} not available')
            future = client.call_async(request if request is not None else
                                       service_type.Request())
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.005)
            if not future.done():
                raise AssertionError(f'service {service} did not answer')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        if self._own_graph:
            self.graph.close()
        else:
            self.graph.executor.remove_node(self.node)
            self.node.destroy_node()


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def env_with(env: dict, **extra) -> dict:
    out = dict(env)
    out.update({k: str(v) for k, v in extra.items()})
    return out


def make_topics(take, publish_clock: bool = False, **stream_options):
    """(absolute topic, class, role) of a take's stream, as the node publishes them (the
    topics whose type is installed here: /tf and /tf_static need tf2_msgs)."""
    from mpi08_ros.messages import names
    from mpi08_ros.messages.take_stream import TakeStream
    from mpi08_ros.options import StreamOptions

    stream = TakeStream(take, StreamOptions(**stream_options), publish_clock=publish_clock)
    return stream, [(names.absolute(t.name), t.msg_class, t.role) for t in stream.topics
                    if t.msg_class is not None]


def frame_topic_names(topics) -> list[str]:
    """The per-frame topics of a (name, class, role) list."""
    return [name for name, _, role in topics if role == 'frame']


__all__ = ['BIN', 'NODE', 'Graph', 'Listener', 'NodeProcess', 'env_with',
           'frame_topic_names', 'make_topics', 'nodes_started_in', 'stamp_ns']
