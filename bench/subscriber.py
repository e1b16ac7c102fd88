"""A subscriber process for the benchmark: receives topics, reports what arrived.

Usage: ``python bench/subscriber.py TAKE_DIR EXPECTED_FRAMES [TOPIC_SUBSTRING ...]``
Subscribes (reliable, deep history) to every per-frame topic of the take whose
name contains one of the substrings (default: all), prints a JSON line
``{"ready": true, "subscriptions": N}``, exits when every topic has EXPECTED_FRAMES
messages or after 10 s without traffic, and prints one JSON line: per-topic counts
and the arrival times (time.time()) of the first topic.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mpi08_ros import open_take
from mpi08_ros.mapping import names
from mpi08_ros.mapping.stream import TakeStream
from mpi08_ros.mapping.topics import FRAME


def main() -> None:
    take_dir, expected = sys.argv[1], int(sys.argv[2])
    wanted = sys.argv[3:]
    take = open_take(take_dir)
    stream = TakeStream(take)
    topics = [(names.absolute(t.name), t.msg_class) for t in stream.topics
              if t.role == FRAME and t.msg_class is not None and
              (not wanted or any(w in t.name for w in wanted))]
    rclpy.init()
    node = Node('bench_subscriber')
    counts = {name: 0 for name, _ in topics}
    arrivals: list[float] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def callback(name: str):
        def on_message(_data) -> None:
            counts[name] += 1
            if name == topics[0][0]:
                arrivals.append(time.time())
        return on_message
    for name, msg_class in topics:
        node.create_subscription(msg_class, name, callback(name), qos, raw=True)
    # The node's wait_for_subscribers counts subscriptions: say how many we hold.
    print(json.dumps({'ready': True, 'subscriptions': len(topics)}), flush=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    last_traffic = time.monotonic()
    seen = 0
    while True:
        executor.spin_once(timeout_sec=0.05)
        total = sum(counts.values())
        if total != seen:
            seen, last_traffic = total, time.monotonic()
        if all(count >= expected for count in counts.values()):
            break
        if time.monotonic() - last_traffic > 10.0:
            break
    print(json.dumps({'counts': counts, 'arrivals': arrivals}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
