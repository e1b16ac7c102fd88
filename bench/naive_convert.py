"""The naive baseline converter, kept for comparison: the straightforward pipeline.

Single-threaded: decode each mask with ``np.repeat`` in MATLAB column order and
transpose it to row-major, build the rclpy messages, ``serialize_message``, and
write with ``mcap.writer.Writer`` (default zstd chunks). Same topics as ours.

Usage: ``python bench/naive_convert.py TAKE_DIR OUT.mcap``
"""

from __future__ import annotations

import sys

import numpy as np
from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message

from mpi08_ros import StreamOptions, open_take
from mpi08_ros.messages import build, names
from mpi08_ros.messages.stamps import DEFAULT_ORIGIN_NS, frame_stamp_ns, time_msg
from mpi08_ros.recording import schemas


def naive_mask(stream: np.ndarray, height: int, width: int) -> np.ndarray:
    """Layout A, column-major: repeat 0/255 by the run lengths, then transpose."""
    values = np.zeros(len(stream), dtype=np.uint8)
    values[1::2] = 255
    return np.repeat(values, stream).reshape(width, height).T.copy()


def convert(take_dir: str, out: str) -> None:
    take = open_take(take_dir)
    frame_ids = names.FrameIds.of(StreamOptions())
    with open(out, 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='naive')
        channels = {}

        def channel(topic: str, type_name: str) -> int:
            if topic not in channels:
                schema = writer.register_schema(type_name, 'ros2msg',
                                                schemas.message_definition(type_name).encode())
                channels[topic] = writer.register_channel(topic, 'cdr', schema)
            return channels[topic]

        for index in range(take.num_frames):
            stamp_ns = frame_stamp_ns(DEFAULT_ORIGIN_NS, index, take.fps)
            stamp = time_msg(stamp_ns)
            for s, sensor in enumerate(take.sensors.names):
                msg = build.imu_message(take.sensors.quaternions[index, s], stamp,
                                           frame_ids.imu(sensor))
                writer.add_message(channel(names.absolute(names.imu_topic(sensor)),
                                           'sensor_msgs/msg/Imu'), stamp_ns,
                                   serialize_message(msg), stamp_ns)
            for view in take.views:
                silhouettes = take.silhouettes[view]
                frame_id = frame_ids.camera(view)
                info = build.camera_info_message(take.cameras[view], silhouettes.width,
                                                    silhouettes.height, stamp, frame_id)
                writer.add_message(channel(names.absolute(names.camera_info_topic(view)),
                                           'sensor_msgs/msg/CameraInfo'), stamp_ns,
                                   serialize_message(info), stamp_ns)
                mask = naive_mask(np.asarray(silhouettes.stream(index), dtype=np.int64),
                                  silhouettes.height, silhouettes.width)
                image = build.silhouette_message(mask, stamp, frame_id)
                writer.add_message(channel(names.absolute(names.silhouette_topic(view)),
                                           'sensor_msgs/msg/Image'), stamp_ns,
                                   serialize_message(image), stamp_ns)
        writer.finish()


if __name__ == '__main__':
    convert(sys.argv[1], sys.argv[2])
