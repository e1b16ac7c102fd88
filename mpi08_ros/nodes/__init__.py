"""The package's ROS nodes, one subpackage each: ``playback`` and ``visual_hull``.

``playback`` plays a take as live topics; ``visual_hull`` is a downstream consumer, written
as a tracker would be. Nodes import the shared ROS glue (:mod:`mpi08_ros.ros`) and the
layers below it, never each other.
"""
