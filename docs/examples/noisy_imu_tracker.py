"""A stand-in tracker to score: it echoes the IMU orientations, off by a fixed rotation per
bone and a few degrees of noise, as a video tracker's bone orientations would be.

    mpi08 evaluate --ros-args -p take_dir:=TAKE -p align:=offset \
        -p pose_topics:="[tracker/left_shin, ...]"         # one per sensor, in sensor order
    python3 noisy_imu_tracker.py TAKE [--offset-deg 10] [--noise-deg 3] [--frames N]
    mpi08 playback --ros-args -p take_dir:=TAKE -p wait_for_subscribers:=5

Publishes geometry_msgs/PoseStamped on tracker/<sensor> with the IMU message's stamp (a
pip-only install has no tf2_msgs; with it, --tf publishes the same as /tf transforms
world -> <prefix>trk_<sensor>). It subscribes to the IMUs only once every output has
a subscriber, prints one JSON line then ({"ready": ...}), and with --frames N exits after N
frames of every sensor, once they are acknowledged.
"""
import argparse
import json

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu

from mpi08_ros import open_take

parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
parser.add_argument('take_dir')
parser.add_argument('--offset-deg', type=float, default=10.0,
                    help='angle of each bone\'s fixed offset (its axis differs per bone)')
parser.add_argument('--noise-deg', type=float, default=3.0,
                    help='RMS angle of the random rotation added to every orientation')
parser.add_argument('--seed', type=int, default=0)
parser.add_argument('--frames', type=int, default=0, help='exit after this many frames')
parser.add_argument('--tf', action='store_true', help='publish /tf instead of pose topics')
parser.add_argument('--prefix', default='mpi08_', help='the stream\'s frame_prefix')
parser.add_argument('--world', default='mpi08_world',
                    help='the stream\'s world frame (world_frame, else <frame_prefix>world)')
args = parser.parse_args()

sensors = list(open_take(args.take_dir).sensors.names)
rng = np.random.default_rng(args.seed)
axes = rng.normal(size=(len(sensors), 3))
offsets = Rotation.from_rotvec(np.radians(args.offset_deg) * axes /
                               np.linalg.norm(axes, axis=1, keepdims=True))

rclpy.init()
node = Node('noisy_imu_tracker')
reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
if args.tf:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    tf = node.create_publisher(TFMessage, '/tf', reliable)
    outputs = [tf]
else:
    poses = [node.create_publisher(PoseStamped, f'tracker/{s}', reliable) for s in sensors]
    outputs = poses
published = [0] * len(sensors)


def on_imu(sensor: int):
    def track(imu: Imu) -> None:
        q = imu.orientation
        noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(args.noise_deg) / np.sqrt(3),
                                                3))
        x, y, z, w = (Rotation.from_quat([q.x, q.y, q.z, q.w]) * offsets[sensor] *
                      noise).as_quat()
        if args.tf:
            out = TransformStamped()
            out.header.stamp = imu.header.stamp
            out.header.frame_id = args.world
            out.child_frame_id = f'{args.prefix}trk_{sensors[sensor]}'
            rotation = out.transform.rotation
        else:
            out = PoseStamped()
            out.header = imu.header
            rotation = out.pose.orientation
        rotation.x, rotation.y, rotation.z, rotation.w = x, y, z, w
        if args.tf:
            tf.publish(TFMessage(transforms=[out]))
        else:
            poses[sensor].publish(out)
        published[sensor] += 1
    return track


while rclpy.ok() and not all(p.get_subscription_count() for p in outputs):
    rclpy.spin_once(node, timeout_sec=0.05)  # the scorer must hear the first frame
for s, sensor in enumerate(sensors):
    node.create_subscription(Imu, f'mpi08/imu/{sensor}', on_imu(s), reliable)
print(json.dumps({'ready': True, 'subscriptions': len(sensors)}), flush=True)
while rclpy.ok() and not (args.frames and min(published) >= args.frames):
    rclpy.spin_once(node, timeout_sec=0.5)
for output in outputs:
    output.wait_for_all_acked(Duration(seconds=30))
print(json.dumps({'published': published}), flush=True)
