"""A tracker that sets the pace: it echoes each frame's header once it is done with it.

    mpi08 playback --ros-args -p pace_topic:=tracker/done -p wait_for_subscribers:=1
    python3 lock_step_tracker.py [FRAMES]     # stops after FRAMES frames (default: Ctrl-C)
"""
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Header

rclpy.init()
node = Node('lock_step_tracker')
reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
done = node.create_publisher(Header, 'tracker/done', reliable)
stamps = []


def track(image: Image) -> None:
    time.sleep(0.1)  # the tracker's work on this frame: slower than 40 Hz
    stamps.append(image.header.stamp.sec * 10**9 + image.header.stamp.nanosec)
    done.publish(image.header)  # playback publishes the next frame now


node.create_subscription(Image, 'mpi08/cam00/silhouette', track, reliable)
wanted = int(sys.argv[1]) if len(sys.argv) > 1 else None
while rclpy.ok() and (wanted is None or len(stamps) < wanted):
    rclpy.spin_once(node, timeout_sec=1.0)
print(len(stamps), 'frames', *stamps, flush=True)
