"""A subscriber process for the benchmarks and tests: receives topics, reports what arrived.

Usage: ``python bench/subscriber.py TAKE_DIR EXPECTED_FRAMES [TOPIC_SUBSTRING ...]
[--slow SECONDS] [--depth N]``

Subscribes (raw bytes, reliable, keep last ``--depth``) to every per-frame topic of
the take whose name contains one of the substrings (default: all) and prints a JSON
line ``{"ready": true, "subscriptions": N}``. It exits when every topic has
EXPECTED_FRAMES distinct frames, after 10 s without traffic once traffic has begun
(120 s before the first message: a node may take long to start under load), or, with
EXPECTED_FRAMES = 0 (a looping node), when a number arrives on stdin: the frames
the node played, to wait for. When the first message arrives it prints
``{"first": true}``. Its last line is a JSON report: per-topic ``counts``
(messages) and ``lost`` (EXPECTED_FRAMES minus the distinct header stamps seen),
and ``arrivals``, the arrival times (``time.time()``) of the first topic's
messages.

``--slow S`` sleeps S seconds in every callback: a subscriber that falls behind
(its reader history, not the publisher's, takes the backlog). ``--compressed`` also
subscribes the ``silhouette/compressed`` topics (not by default); ``--verify`` decodes
every PNG received (OpenCV) and compares it with the take's mask of that frame (the report
gets ``mismatches``); ``--clean-exit`` leaves the graph properly after the report (else the
process exits at once, as a killed one would, for DDS); the report's ``delays`` are arrival
time minus header stamp (s) of the first topic's messages.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mpi08_ros import open_take
from mpi08_ros.messages import names
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.messages.topics import PER_FRAME

#: Every per-frame message starts with a std_msgs/Header: after the 4-byte CDR
#: encapsulation header come stamp.sec (int32) and stamp.nanosec (uint32).
_STAMP = struct.Struct('<iI')
IDLE_S = 10.0
START_S = 120.0


def _executor():
    """rclpy's C++ events executor where this rclpy has it (much less overhead per
    callback than the Python executors), else the single-threaded one."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # pragma: no cover - rclpy before 7.1
        return SingleThreadedExecutor()
    return EventsExecutor()


def parser() -> argparse.ArgumentParser:
    result = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    result.add_argument('take_dir')
    result.add_argument('expected', type=int, help='frames to wait for (0: told on stdin)')
    result.add_argument('topics', nargs='*', help='substrings of the topics to subscribe')
    result.add_argument('--slow', type=float, default=0.0, help='seconds slept per callback')
    result.add_argument('--depth', type=int, default=1000, help='reader history depth')
    result.add_argument('--compressed', action='store_true',
                        help='include the silhouette/compressed topics')
    result.add_argument('--verify', action='store_true',
                        help='decode every PNG and compare it with the take\'s mask')
    result.add_argument('--clean-exit', action='store_true',
                        help='leave the graph properly after the report (destroy the node, '
                        'shut rclpy down: DDS announces it) instead of exiting at once')
    return result


def main() -> None:
    args = parser().parse_args()
    take = open_take(args.take_dir)
    stream = TakeStream(take, compressed_images=args.compressed)
    topics = [(names.absolute(t.name), t.msg_class) for t in stream.topics
              if t.role == PER_FRAME and t.msg_class is not None and
              (not args.topics or any(w in t.name for w in args.topics))]
    pngs: list[tuple[str, bytes]] = []  # (topic, raw message) of each PNG, to verify
    rclpy.init()
    node = Node('bench_subscriber')
    counts = {name: 0 for name, _ in topics}
    stamps: dict[str, set[tuple[int, int]]] = {name: set() for name, _ in topics}
    arrivals: list[float] = []
    delays: list[float] = []
    expected = [args.expected]
    traffic: list[float | None] = [None]  # monotonic time of the last message
    started = time.monotonic()
    done = threading.Event()
    qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)

    def check_done() -> None:
        if expected[0] and all(len(seen) >= expected[0] for seen in stamps.values()):
            done.set()

    def callback(name: str):
        first = name == topics[0][0]
        seen = stamps[name]

        def on_message(data: bytes) -> None:
            counts[name] += 1
            seen.add(_STAMP.unpack_from(data, 4))
            traffic[0] = time.monotonic()
            if first:
                if not arrivals:  # the harness starts its clock (and stalls) from here
                    print(json.dumps({'first': True}), flush=True)
                now = time.time()
                arrivals.append(now)
                sec, nanosec = _STAMP.unpack_from(data, 4)
                delays.append(now - (sec + nanosec * 1e-9))
            if args.verify and name.endswith('/compressed'):
                pngs.append((name, bytes(data)))
            if args.slow:
                time.sleep(args.slow)
            if expected[0] and len(seen) >= expected[0]:
                check_done()
        return on_message
    for name, msg_class in topics:
        node.create_subscription(msg_class, name, callback(name), qos, raw=True)

    if not args.expected:
        def read_expected() -> None:
            line = sys.stdin.readline()
            expected[0] = int(line) if line.strip() else -1
            if expected[0] < 0:
                done.set()
            check_done()
        threading.Thread(target=read_expected, daemon=True).start()

    # The node's wait_for_subscribers counts subscriptions: say how many we hold.
    print(json.dumps({'ready': True, 'subscriptions': len(topics)}), flush=True)
    executor = _executor()
    executor.add_node(node)
    while not done.is_set():
        executor.spin_once(timeout_sec=0.1)
        last, now = traffic[0], time.monotonic()
        if expected[0] and (now - last > IDLE_S if last is not None else now - started > START_S):
            break
    total = expected[0] if expected[0] > 0 else 0
    lost = {name: max(total - len(seen), 0) for name, seen in stamps.items()}
    report = {'counts': dict(counts), 'lost': lost, 'arrivals': arrivals, 'delays': delays}
    if args.verify:
        report['mismatches'] = verify(take, pngs)
    print(json.dumps(report), flush=True)
    # Exit at once: the report is out and nothing else is owed. rclpy's shutdown of the
    # executor and the DDS participant has hung here under load (report printed, process
    # still alive a minute later), which would only make the harness wait.
    sys.stderr.flush()
    if args.clean_exit:  # a viewer closed: its participant says goodbye (10 s at most)
        threading.Timer(10.0, os._exit, (0,)).start()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    os._exit(0)


def verify(take, pngs: list[tuple[str, bytes]]) -> int:
    """How many of the received PNGs differ from the take's mask of their frame.

    The frame comes from the stamp: the take is played from frame 0 and the earliest stamp
    received is frame 0's (a reliable subscriber matched before the start); frames are
    1/fps apart, and a looping playback starts over after the last.
    """
    import cv2
    import numpy as np
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import CompressedImage

    if not pngs:
        return 0
    stamps = sorted({_STAMP.unpack_from(data, 4) for _, data in pngs})
    first = stamps[0][0] * 10**9 + stamps[0][1]
    mismatches = 0
    for name, data in pngs:
        msg = deserialize_message(data, CompressedImage)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        frame = round((stamp - first) * take.fps / 1e9) % take.num_frames
        view = int(name.split('/cam')[1][:2])
        decoded = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_UNCHANGED)
        if decoded is None or not np.array_equal(decoded, take.mask(view, frame)):
            mismatches += 1
    return mismatches


if __name__ == '__main__':
    main()
