"""A publisher of already serialised messages, without a copy."""

from __future__ import annotations

from typing import Any

from rclpy.publisher import Publisher


class SerializedPublisher(Publisher):
    """An rclpy Publisher that also publishes an already serialised message held in a bytearray.

    Made by ``Node.create_publisher(..., publisher_class=...)``.

    ``Publisher.publish`` takes ``bytes`` only, which would cost a 1 MB copy (and its
    page faults) per image; rclpy's binding takes bytes-like data as it is.
    """

    def __init__(self, publisher_impl: Any, *args: Any, **kwargs: Any) -> None:
        super().__init__(publisher_impl, *args, **kwargs)
        self._impl = publisher_impl
        self._takes_bytearray = True

    def publish_serialized(self, data: bytes | bytearray) -> None:
        """Publish CDR bytes (with their 4-byte encapsulation header)."""
        with self.handle:
            if self._takes_bytearray or isinstance(data, bytes):
                try:
                    self._impl.publish_raw(data)
                    return
                except TypeError:  # a binding that takes bytes only: copy from now on
                    if isinstance(data, bytes):
                        raise
                    self._takes_bytearray = False
            self._impl.publish_raw(bytes(data))
