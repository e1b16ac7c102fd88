"""Consumers of the stream, written as a tracker would be: the ``visual_hull`` node.

- :mod:`.sync`: :class:`ExactTimeSync` (messages of several topics paired by
  identical stamp, bounded, pure Python) and :class:`Newest` (a one-slot mailbox:
  a slow worker always gets the newest complete frame).
- :mod:`.messages`: camera pose -> world-to-camera ``M``, CameraInfo -> ``K``,
  mono8 Image -> mask, points <-> ``sensor_msgs/PointCloud2``.
- :mod:`.visual_hull`: :class:`VisualHullNode` (imports rclpy; import it directly).
"""

from .sync import ExactTimeSync, Newest, Synced

__all__ = ['ExactTimeSync', 'Newest', 'Synced']
