"""Silhouettes as image_transport's ``compressed`` transport carries them: PNG that every
reader decodes to exactly the raw mask, on ``silhouette/compressed``, made only while read
or recorded, and written to MCAP on request."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from PIL import Image
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CompressedImage

from mpi08_ros.messages import png
from mpi08_ros.messages.take_stream import TakeStream
from mpi08_ros.recording import schemas

BIN = Path(sys.executable).parent
MPI08 = str(BIN / 'mpi08')


def decoded_by_both(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    with_opencv = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    with_pillow = np.asarray(Image.open(io.BytesIO(data)))
    return with_opencv, with_pillow


def test_the_format_is_what_compressed_image_transport_writes_for_mono8_png():
    # compressed_publisher.cpp: format = encoding, then += "; png compressed " (no target
    # encoding is appended for a mono image); its subscriber splits at the first ';'.
    assert png.MONO8_PNG_FORMAT == 'mono8; png compressed '
    assert png.MONO8_PNG_FORMAT.split(';')[0] == 'mono8'


@pytest.mark.parametrize('shape', [(120, 160), (1004, 1004), (37, 53), (1, 1)])
def test_any_mask_decodes_exactly_with_pillow_and_opencv(shape):
    rng = np.random.default_rng(sum(shape))
    masks = [np.zeros(shape, np.uint8), np.full(shape, 255, np.uint8),
             rng.integers(0, 2, shape, dtype=np.uint8) * 255,
             rng.integers(0, 256, shape, dtype=np.uint8)]
    encoder = png.Mono8Png(shape[1], shape[0])
    for mask in masks:
        data = encoder.encode(mask)
        assert data.startswith(b'\x89PNG\r\n\x1a\n')
        for decoded in decoded_by_both(data):
            assert decoded.dtype == np.uint8 and decoded.shape == shape
            np.testing.assert_array_equal(decoded, mask)
    with pytest.raises(ValueError, match='encoder is for'):
        encoder.encode(np.zeros((shape[0] + 1, shape[1]), np.uint8))


def test_every_frame_and_view_of_a_stream_decodes_to_its_raw_mask(take):
    stream = TakeStream(take, compressed_images=True)
    kinds = {i: t.type_name for i, t in enumerate(stream.topics)}
    for frame in range(take.num_frames):
        raw, compressed = {}, {}
        for topic, data in stream.frame_messages(frame):
            view = int(stream.topics[topic].name.split('/')[1][3:]) \
                if 'silhouette' in stream.topics[topic].name else None
            if kinds[topic] == 'sensor_msgs/msg/Image':
                raw[view] = data
            elif kinds[topic] == 'sensor_msgs/msg/CompressedImage':
                compressed[view] = deserialize_message(data, CompressedImage)
        assert set(compressed) == set(raw) == set(take.views)
        for view, msg in compressed.items():
            assert msg.format == png.MONO8_PNG_FORMAT
            assert msg.header.frame_id == f'mpi08_cam{view:02d}_optical'
            assert msg.header.stamp.nanosec == stream.stamp_ns(frame) % 10**9
            for decoded in decoded_by_both(bytes(msg.data)):
                np.testing.assert_array_equal(decoded, take.mask(view, frame))


def test_a_png_is_small_for_a_silhouette(demo_dir):
    from mpi08_ros import open_take

    take = open_take(demo_dir)  # 1004 x 1004, as MPI08
    encoder = png.Mono8Png(*take.image_size())
    sizes = [len(encoder.encode(take.mask(view, frame))) for view in take.views
             for frame in (0, 40, 79)]
    assert max(sizes) <= 16 * 1024  # the transport's point: ~1 MB raw, kilobytes as PNG


def channels(path: Path) -> dict[str, tuple[str, str, int]]:
    """topic -> (schema name, schema text, messages) of an MCAP file."""
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counts = summary.statistics.channel_message_counts
    return {c.topic: (summary.schemas[c.schema_id].name,
                      summary.schemas[c.schema_id].data.decode(), counts.get(c.id, 0))
            for c in summary.channels.values()}


@pytest.mark.parametrize('images', ['raw', 'compressed', 'both'])
def test_convert_writes_the_silhouettes_asked_for(images, take_dir, take, tmp_path):
    out = tmp_path / f'{images}.mcap'
    result = subprocess.run([MPI08, 'convert', str(take_dir), '-o', str(out), '--images',
                             images, '--quiet'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    found = channels(out)
    raw = {t for t, (kind, _, _) in found.items() if kind == 'sensor_msgs/msg/Image'}
    compressed = {t for t, (kind, _, _) in found.items()
                  if kind == 'sensor_msgs/msg/CompressedImage'}
    assert bool(raw) == (images != 'compressed') and bool(compressed) == (images != 'raw')
    for topic in compressed:
        name, text, count = found[topic]
        assert topic.endswith('/silhouette/compressed') and count == take.num_frames
        assert text == schemas.message_definition('sensor_msgs/msg/CompressedImage')
    with open(out, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for channel in reader.get_summary().channels.values():
            hashes = channel.metadata['topic_type_hash']
            assert hashes == schemas.type_hash(found[channel.topic][0])
        frames = 0
        for _, _, _, msg in reader.iter_decoded_messages(
                topics=['/mpi08/cam01/silhouette/compressed']):
            for decoded in decoded_by_both(bytes(msg.data)):
                np.testing.assert_array_equal(decoded, take.mask(1, frames))
            frames += 1
        assert frames == (take.num_frames if images != 'raw' else 0)
