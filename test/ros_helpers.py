"""Real processes, real DDS: start the playback node and listen to it with rclpy."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

BIN = Path(sys.executable).parent
NODE = '/mpi08_playback'


class NodeProcess:
    """``playback --ros-args -p ...`` as a subprocess with its own domain."""

    def __init__(self, env: dict, tmp_path: Path, **parameters) -> None:
        args = [str(BIN / 'playback'), '--ros-args']
        for name, value in parameters.items():
            if isinstance(value, bool):
                value = 'true' if value else 'false'
            elif isinstance(value, (list, tuple)):
                value = '[' + ','.join(str(v) for v in value) + ']'
            args += ['-p', f'{name}:={value}']
        self.stdout_path = tmp_path / f'node_{id(self)}.out'
        self.stderr_path = tmp_path / f'node_{id(self)}.err'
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


def frame_qos(depth: int = 2000) -> QoSProfile:
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Listener:
    """An rclpy node in its own context (the test's domain) that records raw messages.

    Args:
        env: the environment whose ROS_DOMAIN_ID to use.
        topics: (absolute name, message class, role) to subscribe to.
    """

    def __init__(self, env: dict, topics, name: str = 'listener') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = Node(name, context=self.context)
        self.received: dict[str, list[tuple[float, bytes]]] = defaultdict(list)
        self.classes = {}
        self._lock = threading.Lock()
        self.subscriptions = {}
        for topic, msg_class, role in topics:
            qos = latched_qos() if role == 'latched' else frame_qos()
            if role == 'clock':
                qos = QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT)
            self.classes[topic] = msg_class
            self.subscriptions[topic] = self.node.create_subscription(
                msg_class, topic, self._callback(topic), qos, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _callback(self, topic: str):
        def store(data: bytes) -> None:
            with self._lock:
                self.received[topic].append((time.monotonic(), bytes(data)))
        return store

    def _spin(self) -> None:
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_matched(self, topics=None, timeout: float = 20.0) -> None:
        topics = list(self.subscriptions) if topics is None else topics
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(self.subscriptions[t].get_publisher_count() > 0 for t in topics):
                return
            time.sleep(0.05)
        missing = [t for t in topics if self.subscriptions[t].get_publisher_count() == 0]
        raise AssertionError(f'no publisher matched {missing}')

    def wait_for(self, predicate, timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if predicate(self.received):
                    return True
            time.sleep(0.02)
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

    def call(self, service: str, timeout: float = 10.0) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f'service {service} not available')
            future = client.call_async(Trigger.Request())
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not future.done():
                raise AssertionError(f'service {service} did not answer')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._running = False
        self._thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def env_with(env: dict, **extra) -> dict:
    out = dict(env)
    out.update({k: str(v) for k, v in extra.items()})
    return out


def make_topics(take, publish_clock: bool = False):
    """(absolute topic, class, role) of a take's stream, as the node publishes them."""
    from mpi08_ros.mapping import names
    from mpi08_ros.mapping.stream import TakeStream

    stream = TakeStream(take, publish_clock=publish_clock)
    return stream, [(names.absolute(t.name), t.msg_class, t.role) for t in stream.topics]


__all__ = ['NODE', 'Listener', 'NodeProcess', 'env_with', 'make_topics', 'stamp_ns']
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
