"""The ``visual_hull`` node: carves each frame's visual hull from a playing stream."""
