"""Silhouettes as PNG, the way image_transport's ``compressed`` transport carries mono8 images.

A mask (0 = background, 255 = person) is written as an 8-bit greyscale PNG: every PNG
reader (libpng, OpenCV's ``imdecode``, Pillow, a browser) gives back exactly the mask,
0/255, at its size. The rows are not filtered and the zlib stream is ISA-L's level 1
(``isal``): long runs of one value, which is what a silhouette is, compress to a few
kilobytes that way, at a small fraction of zlib's cost (``make bench`` measures both).

Pure numpy and the standard library (isal where installed; zlib otherwise, the same
bytes on the wire in meaning though not in length).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

try:  # ISA-L's deflate: the same zlib format as zlib's, several times faster
    from isal.isal_zlib import compress as _deflate
    _LEVEL = 1
except ImportError:  # pragma: no cover - isal is in requirements.txt
    from zlib import compress as _deflate
    _LEVEL = 1

#: The ``format`` of sensor_msgs/CompressedImage that image_transport's compressed plugin
#: writes for a mono8 image compressed as PNG (image_transport_plugins, Jazzy:
#: compressed_image_transport/src/compressed_publisher.cpp: ``compressed.format =
#: message.encoding;`` then ``compressed.format += "; png compressed ";``, and nothing more
#: for a non-colour encoding). Its subscriber takes the encoding before the ';' and lets
#: ``cv::imdecode`` find the codec in the bytes.
MONO8_PNG_FORMAT = 'mono8; png compressed '
#: The topic of a compressed transport: ``<base topic>/compressed`` (image_transport).
COMPRESSED_SUFFIX = '/compressed'

_SIGNATURE = b'\x89PNG\r\n\x1a\n'
_IEND = struct.pack('>I', 0) + b'IEND' + struct.pack('>I', zlib.crc32(b'IEND'))


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack('>I', len(data)) + kind + data + struct.pack(
        '>I', zlib.crc32(data, zlib.crc32(kind)))


class Mono8Png:
    """Encodes (H, W) uint8 masks of one size as PNG, reusing its row buffer.

    Args:
        width, height: the image size in pixels.

    Not thread-safe: one encoder per thread (the buffer is reused).
    """

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self._head = _SIGNATURE + _chunk(b'IHDR', struct.pack('>IIBBBBB', width, height, 8,
                                                               0, 0, 0, 0))
        # Each PNG row is a filter byte (0: none) and the row's pixels.
        self._rows = np.zeros((height, width + 1), np.uint8)

    def encode(self, mask: np.ndarray) -> bytes:
        """The PNG file of ``mask`` ((H, W) uint8, any values), as bytes."""
        if mask.shape != (self.height, self.width):
            raise ValueError(f'mask of {mask.shape[1]}x{mask.shape[0]}, the encoder is for '
                             f'{self.width}x{self.height}')
        self._rows[:, 1:] = mask
        return self._head + _chunk(b'IDAT', _deflate(self._rows, _LEVEL)) + _IEND


def encode_mono8(mask: np.ndarray) -> bytes:
    """A mask ((H, W) uint8) as an 8-bit greyscale PNG file."""
    height, width = mask.shape
    return Mono8Png(width, height).encode(mask)
