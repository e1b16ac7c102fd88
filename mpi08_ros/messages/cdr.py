"""A small deterministic CDR encoder for ROS 2 message instances.

``rclpy.serialization.serialize_message`` leaves CDR alignment padding
uninitialised, so the same message can serialise to different bytes in two
processes. This encoder writes exactly the same layout (XCDR1, little endian,
as Fast DDS does) with zeroed padding, driven by the generated classes' own
type introspection (``SLOT_TYPES``), so any message type is covered. The tests
prove it against ``deserialize_message`` and, where a message has no padding,
byte for byte against ``serialize_message``.

Output is padded with zeros to a multiple of 4 bytes, as Fast DDS puts a
serialised payload on the wire (a 357-byte CameraInfo arrives as 360 bytes), so
the bytes we publish, the bytes a subscriber receives and the bytes we record
are the same.
"""

from __future__ import annotations

import array
import struct
import sys
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from rosidl_parser import definition as idl

#: CDR little-endian encapsulation header (representation id 0x0001, options 0).
ENCAPSULATION = b'\x00\x01\x00\x00'
_HEADER = len(ENCAPSULATION)

_PRIMITIVES: dict[str, tuple[str, int]] = {
    'boolean': ('?', 1), 'octet': ('B', 1), 'char': ('B', 1), 'uint8': ('B', 1),
    'int8': ('b', 1), 'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4),
    'uint32': ('I', 4), 'int64': ('q', 8), 'uint64': ('Q', 8), 'float': ('f', 4),
    'double': ('d', 8),
}
_NUMPY = {'f': '<f4', 'd': '<f8', 'i': '<i4', 'I': '<u4', 'q': '<i8', 'Q': '<u8',
          'h': '<i2', 'H': '<u2', 'b': 'i1', 'B': 'u1', '?': '?'}
#: array.array type codes with the same layout as a CDR primitive (this host is
#: little endian, as CDR-LE is; elsewhere the numpy path converts).
_ARRAY_CODES = {'B': 'B', 'b': 'b', 'f': 'f', 'd': 'd', 'h': 'h', 'H': 'H', 'i': 'i',
                'I': 'I', 'q': 'q', 'Q': 'Q'} if sys.byteorder == 'little' else {}


class CdrWriter:
    """Append-only CDR buffer; alignment is relative to the end of the header."""

    __slots__ = ('buffer', 'padding')

    def __init__(self, track_padding: bool = False) -> None:
        self.buffer = bytearray(ENCAPSULATION)
        #: (start, end) byte ranges of alignment padding, when tracked.
        self.padding: list[tuple[int, int]] | None = [] if track_padding else None

    def align(self, size: int) -> None:
        """Zero-pad to a multiple of ``size`` bytes from the start of the payload."""
        pad = -(len(self.buffer) - _HEADER) % size
        if pad:
            if self.padding is not None:
                self.padding.append((len(self.buffer), len(self.buffer) + pad))
            self.buffer += bytes(pad)

    def primitive(self, fmt: str, size: int, value) -> None:
        """One aligned primitive."""
        self.align(size)
        self.buffer += struct.pack('<' + fmt, value)

    def primitives(self, fmt: str, size: int, values) -> None:
        """Consecutive primitives of one type (an array's elements)."""
        if size > 1:
            self.align(size)
        if isinstance(values, (bytes, bytearray, memoryview)) and fmt in 'Bb':
            self.buffer += values
        elif isinstance(values, array.array) and values.typecode == _ARRAY_CODES.get(fmt):
            self.buffer += values  # native little-endian buffer, no per-element work
        else:
            self.buffer += np.asarray(values, dtype=_NUMPY[fmt]).tobytes()

    def string(self, value: str) -> None:
        """A CDR string: uint32 length including the NUL, the UTF-8 bytes, NUL."""
        data = value.encode('utf-8')
        self.align(4)
        self.buffer += struct.pack('<I', len(data) + 1) + data + b'\x00'


Encoder = Callable[[CdrWriter, Any], None]
_PLANS: dict[type, list[tuple[str, Encoder, int]]] = {}


def _message_class(slot_type: idl.NamespacedType) -> type:
    import importlib

    module = importlib.import_module('.'.join(slot_type.namespaces))
    return getattr(module, slot_type.name)


def _first_alignment(slot_type) -> int:
    """The alignment of a type's first primitive (where its data starts)."""
    if isinstance(slot_type, idl.BasicType):
        return _PRIMITIVES[slot_type.typename][1]
    if isinstance(slot_type, idl.Array):
        return _first_alignment(slot_type.value_type)
    if isinstance(slot_type, idl.NamespacedType):
        plan = _plan(_message_class(slot_type))
        return plan[0][2] if plan else 1
    return 4  # strings and sequences start with a uint32


def _flat(cls: Any) -> tuple[str, int, tuple[str, ...]] | None:
    """(fmt, size, fields) if a type is only same-size primitives (Point, ColorRGBA)."""
    fields = tuple(cls.get_fields_and_field_types())
    types = cls.SLOT_TYPES
    if not types or not all(isinstance(t, idl.BasicType) for t in types):
        return None
    formats = {_PRIMITIVES[t.typename] for t in types}
    if len(formats) != 1:
        return None
    fmt, size = formats.pop()
    return fmt, size, fields


def _encoder(slot_type) -> Encoder:
    if isinstance(slot_type, idl.BasicType):
        fmt, size = _PRIMITIVES[slot_type.typename]
        if slot_type.typename == 'char':
            return lambda w, v: w.primitive(fmt, size, ord(v) if isinstance(v, str) else v)
        return lambda w, v: w.primitive(fmt, size, v)
    if isinstance(slot_type, idl.AbstractString):
        if isinstance(slot_type, idl.AbstractWString):
            raise NotImplementedError('wstring fields are not supported')
        return lambda w, v: w.string(v)
    if isinstance(slot_type, idl.NamespacedType):
        cls = _message_class(slot_type)
        return lambda w, v: _encode_into(w, v, _plan(cls))
    if isinstance(slot_type, (idl.Array, idl.AbstractSequence)):
        bounded = isinstance(slot_type, idl.Array)
        element = slot_type.value_type
        if isinstance(element, idl.BasicType):
            fmt, size = _PRIMITIVES[element.typename]

            def encode_primitives(w: CdrWriter, values) -> None:
                if not bounded:
                    w.primitive('I', 4, len(values))
                if len(values):
                    w.primitives(fmt, size, values)
            return encode_primitives
        if isinstance(element, idl.NamespacedType):
            cls = _message_class(element)
            flat = _flat(cls)
            if flat is not None:
                fmt, size, fields = flat

                def encode_flat(w: CdrWriter, values) -> None:
                    if not bounded:
                        w.primitive('I', 4, len(values))
                    if len(values):
                        w.align(size)
                        w.buffer += struct.pack(f'<{len(values) * len(fields)}{fmt}',
                                                *(getattr(v, f) for v in values for f in fields))
                return encode_flat
        encode_element = _encoder(element)

        def encode_each(w: CdrWriter, values) -> None:
            if not bounded:
                w.primitive('I', 4, len(values))
            for value in values:
                encode_element(w, value)
        return encode_each
    raise NotImplementedError(f'unsupported field type {slot_type!r}')


def _plan(cls: Any) -> list[tuple[str, Encoder, int]]:
    # cls: a rosidl-generated message class (no type stubs: SLOT_TYPES and friends).
    plan = _PLANS.get(cls)
    if plan is None:
        plan = [(name, _encoder(slot_type), 0) for name, slot_type in
                zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES)]
        _PLANS[cls] = plan  # provisional, for recursive types
        plan = [(name, encoder, _first_alignment(slot_type)) for (name, encoder, _), slot_type in
                zip(plan, cls.SLOT_TYPES)]
        _PLANS[cls] = plan
    return plan


def _encode_into(writer: CdrWriter, msg, plan, marks: Iterable[str] = (),
                 offsets: dict[str, int] | None = None) -> None:
    for name, encode, alignment in plan:
        if offsets is not None and name in marks:
            writer.align(alignment)
            offsets[name] = len(writer.buffer)
        encode(writer, getattr(msg, name))


def wire_length(length: int) -> int:
    """Serialised payloads travel padded with zeros to a multiple of 4 bytes."""
    return length + (-length % 4)


def _pad_to_wire(buffer: bytearray) -> bytes:
    buffer += bytes(wire_length(len(buffer)) - len(buffer))
    return bytes(buffer)


def serialize(msg) -> bytes:
    """CDR bytes of a ROS 2 message instance, padding zeroed (deterministic).

    The length is a multiple of 4 (as on the wire).
    """
    writer = CdrWriter()
    _encode_into(writer, msg, _plan(type(msg)))
    return _pad_to_wire(writer.buffer)


def padding_ranges(msg) -> list[tuple[int, int]]:
    """The (start, end) byte ranges of a message's CDR alignment padding.

    The header is included in the offsets. These are the bytes
    ``rclpy.serialization.serialize_message`` leaves uninitialised, so a comparison with
    its output must skip them.
    """
    writer = CdrWriter(track_padding=True)
    _encode_into(writer, msg, _plan(type(msg)))
    assert writer.padding is not None
    return writer.padding


def serialize_marked(msg, marks: Iterable[str]) -> tuple[bytes, dict[str, int]]:
    """CDR bytes plus the byte offset at which each named top-level field's data begins.

    Offsets count from the start, header included, and point after the field's
    alignment.
    """
    writer = CdrWriter()
    offsets: dict[str, int] = {}
    marks = tuple(marks)
    _encode_into(writer, msg, _plan(type(msg)), marks, offsets)
    return _pad_to_wire(writer.buffer), offsets


#: Header.stamp is the first field of every stamped message: int32 sec at byte 4,
#: uint32 nanosec at byte 8 (after the 4-byte encapsulation header).
_STAMP_OFFSET = _HEADER
_STAMP = struct.Struct('<iI')
_COUNT = struct.Struct('<I')
NS_PER_S = 1_000_000_000


def _pack_stamp(buffer: bytearray | memoryview, stamp_ns: int) -> None:
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    _STAMP.pack_into(buffer, _STAMP_OFFSET, sec, nanosec)


def _check_stamped(msg: Any) -> None:
    names = list(type(msg).get_fields_and_field_types())
    if not names or names[0] != 'header':
        raise ValueError(f'{type(msg).__name__} has no header first: not a stamped message')


class MessageTemplate:
    """The CDR bytes of one stamped message, re-used with per-use values patched in.

    Owns the layout knowledge callers would otherwise repeat: where the header's
    stamp sits, where named top-level fields start, and the wire padding.

    Args:
        msg: a message instance whose first field is ``header``.
        fields: top-level fields whose byte offsets :meth:`set` may patch; each
            must have a fixed size (e.g. ``orientation``: 4 float64).
    """

    __slots__ = ('_buffer', '_offsets')

    def __init__(self, msg: Any, fields: Iterable[str] = ()) -> None:
        _check_stamped(msg)
        data, self._offsets = serialize_marked(msg, fields)
        self._buffer = bytearray(data)

    def set_stamp(self, stamp_ns: int) -> None:
        """Set ``header.stamp`` (integer nanoseconds since the epoch)."""
        _pack_stamp(self._buffer, stamp_ns)

    def set(self, field: str, packer: struct.Struct, *values: Any) -> None:
        """Overwrite a marked field's bytes with ``packer.pack(*values)``."""
        packer.pack_into(self._buffer, self._offsets[field], *values)

    def to_bytes(self) -> bytes:
        """The message's current bytes (a copy)."""
        return bytes(self._buffer)


class BlobTemplate:
    """A stamped message ending in a ``uint8[]`` of fixed length (``Image.data``).

    It is written straight into a caller's buffer (e.g. a reserved MCAP chunk region).

    Args:
        msg: the message with ``field`` empty; ``field`` must be its last field.
        field: the byte-sequence field.
        length: the number of bytes it will hold.

    Attributes:
        size: the message's wire length in bytes (padded).
    """

    __slots__ = ('_prefix', 'length', 'size')

    def __init__(self, msg: Any, field: str, length: int) -> None:
        _check_stamped(msg)
        names = list(type(msg).get_fields_and_field_types())
        if names[-1] != field or len(getattr(msg, field)):
            raise ValueError(f'{field} must be the last field of {type(msg).__name__} and empty')
        data, offsets = serialize_marked(msg, [field])
        self._prefix = data[:offsets[field]] + _COUNT.pack(length)
        self.length = length
        self.size = wire_length(len(self._prefix) + length)

    def fill(self, buffer: bytearray | memoryview, stamp_ns: int) -> np.ndarray:
        """Write the message into ``buffer`` (``size`` bytes) but for the blob's bytes.

        The result is a (length,) uint8 view of those bytes for the caller to fill. Delete
        the view before releasing ``buffer``.
        """
        head = len(self._prefix)
        buffer[:head] = self._prefix
        _pack_stamp(buffer, stamp_ns)
        buffer[head + self.length:self.size] = bytes(self.size - head - self.length)
        return np.frombuffer(buffer, dtype=np.uint8, count=self.length, offset=head)


class TailTemplate:
    """A stamped message ending in a ``uint8[]`` of any length (``CompressedImage.data``).

    The bytes before the sequence are serialised once; each message is those bytes with
    its stamp, the sequence's length, the payload and the wire padding.

    Args:
        msg: the message with ``field`` empty; ``field`` must be its last field.
        field: the byte-sequence field.
    """

    __slots__ = ('_prefix',)

    def __init__(self, msg: Any, field: str) -> None:
        _check_stamped(msg)
        names = list(type(msg).get_fields_and_field_types())
        if names[-1] != field or len(getattr(msg, field)):
            raise ValueError(f'{field} must be the last field of {type(msg).__name__} and empty')
        data, offsets = serialize_marked(msg, [field])
        self._prefix = bytearray(data[:offsets[field]])

    def to_bytes(self, stamp_ns: int, payload: bytes) -> bytes:
        """The message stamped ``stamp_ns`` (integer ns) with ``payload`` as its bytes."""
        _pack_stamp(self._prefix, stamp_ns)
        length = len(self._prefix) + 4 + len(payload)
        return b''.join((self._prefix, _COUNT.pack(len(payload)), payload,
                         bytes(wire_length(length) - length)))


class SequenceTemplate:
    """A message whose only field is a sequence of stamped messages, encoded without its class.

    The message is tf2_msgs/TFMessage (``geometry_msgs/TransformStamped[] transforms``),
    encoded without its generated class, which a pip-only install does not have: a uint32
    count, then the elements, aligned from the payload start as CDR requires.

    Args:
        elements: the stamped elements (all of one type).
        field: a top-level field of the elements whose offset :meth:`set` patches
            (``transform``: seven float64, translation then rotation).
    """

    __slots__ = ('_buffer', '_stamps', '_fields')

    def __init__(self, elements: list[Any], field: str | None = None) -> None:
        writer = CdrWriter()
        writer.primitive('I', 4, len(elements))
        self._stamps: list[int] = []
        self._fields: list[int] = []
        for element in elements:
            _check_stamped(element)
            writer.align(4)  # header.stamp.sec, an int32, is each element's first datum
            self._stamps.append(len(writer.buffer))
            offsets: dict[str, int] = {}
            _encode_into(writer, element, _plan(type(element)), (field,) if field else (),
                         offsets)
            if field:
                self._fields.append(offsets[field])
        self._buffer = bytearray(_pad_to_wire(writer.buffer))

    def set_stamp(self, stamp_ns: int) -> None:
        """Set every element's ``header.stamp``."""
        sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
        for offset in self._stamps:
            _STAMP.pack_into(self._buffer, offset, sec, nanosec)

    def set(self, element: int, packer: struct.Struct, *values: Any, skip: int = 0) -> None:
        """Overwrite element ``element``'s marked field, from ``skip`` bytes into it."""
        packer.pack_into(self._buffer, self._fields[element] + skip, *values)

    def to_bytes(self) -> bytes:
        """The message's current bytes (a copy)."""
        return bytes(self._buffer)
