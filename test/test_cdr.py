"""Our CDR encoder: equal to rclpy's deserialisation, byte-equal where rclpy has no padding."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Imu
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from mpi08_ros.messages import cdr


def examples():
    stamp = Time(sec=1_275_350_400, nanosec=25_000_000)
    imu = Imu(header=Header(stamp=stamp, frame_id='imu_lknee_lankle'))
    imu.orientation.x, imu.orientation.w = 0.25, 0.75
    imu.angular_velocity_covariance[0] = -1.0
    info = CameraInfo(header=Header(stamp=stamp, frame_id='cam00'), width=1004, height=1004,
                      distortion_model='plumb_bob', d=[0.0] * 5)
    info.k = np.arange(9, dtype=float)
    image = Image(header=Header(stamp=stamp, frame_id='cam07'), height=3, width=5,
                  encoding='mono8', step=5, data=bytes(range(15)))
    marker = Marker(header=Header(stamp=stamp, frame_id='mpi08_world'), ns='x', id=3,
                    type=Marker.TRIANGLE_LIST, points=[Point(x=float(i), y=-1.5, z=2.0 ** -i)
                                                       for i in range(9)],
                    colors=[ColorRGBA(r=0.5, g=0.25, b=1.0, a=1.0)], text='héllo')
    transform = TransformStamped(header=Header(stamp=stamp, frame_id='w'), child_frame_id='c')
    return [imu, info, image, marker, MarkerArray(markers=[marker, Marker()]),
            PoseStamped(header=Header(stamp=stamp, frame_id='mpi08_world')), transform,
            Clock(clock=stamp), Imu(), Image(), CameraInfo()]


@pytest.mark.parametrize('msg', examples(), ids=lambda m: type(m).__name__)
def test_round_trip_through_rclpy(msg):
    ours = cdr.serialize(msg)
    theirs = serialize_message(msg)
    assert len(ours) == len(theirs) + (-len(theirs) % 4)  # padded as on the wire
    assert ours[len(theirs):] == bytes(len(ours) - len(theirs))
    assert deserialize_message(ours, type(msg)) == deserialize_message(theirs, type(msg))


def defined_bytes(data: bytes, padding: list[tuple[int, int]]) -> bytes:
    """``data`` with its alignment padding cut out."""
    kept, position = [], 0
    for start, end in padding:
        kept.append(data[position:start])
        position = end
    kept.append(data[position:])
    return b''.join(kept)


@pytest.mark.parametrize('msg', examples(), ids=lambda m: type(m).__name__)
def test_byte_equal_to_rclpy_in_every_defined_byte(msg):
    # rclpy leaves alignment padding uninitialised (it held 0x7f once, in CameraInfo
    # with frame_id 'cam00'); every other byte must be the same.
    theirs = serialize_message(msg)
    ours = cdr.serialize(msg)
    padding = cdr.padding_ranges(msg)
    assert ours[len(theirs):] == bytes(len(ours) - len(theirs))
    assert defined_bytes(ours[:len(theirs)], padding) == defined_bytes(theirs, padding)
    assert all(ours[start:end] == bytes(end - start) for start, end in padding)


def test_padding_ranges_are_where_alignment_needs_them():
    # CameraInfo: header (stamp 8 bytes, 'cam00' = 4 + 6 bytes) ends at payload byte 18,
    # so 2 bytes pad the uint32 height to 20.
    ranges = cdr.padding_ranges(CameraInfo(header=Header(frame_id='cam00')))
    assert ranges[0] == (4 + 18, 4 + 20)
    assert cdr.padding_ranges(Clock()) == []


def test_padding_is_zero_and_output_deterministic():
    imu = Imu(header=Header(frame_id='imu_lankle_0'))  # 7 bytes of padding before orientation
    data = cdr.serialize(imu)
    assert data == cdr.serialize(imu)
    assert data[4 + 8 + 4 + 13:4 + 8 + 4 + 13 + 7] == bytes(7)


def test_marked_offsets_point_at_field_data():
    imu = Imu(header=Header(frame_id='imu_x'))
    imu.orientation.x = 0.5
    data, offsets = cdr.serialize_marked(imu, ['orientation'])
    assert np.frombuffer(data, '<f8', count=4, offset=offsets['orientation'])[0] == 0.5
    image = Image(data=b'\x01\x02')
    data, offsets = cdr.serialize_marked(image, ['data'])
    assert data[offsets['data']:] == b'\x02\x00\x00\x00\x01\x02\x00\x00'
