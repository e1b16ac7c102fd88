"""A take at a glance: one PNG of one frame (``mpi08 preview``).

The PNG shows the frame's silhouettes with the reprojected visual hull, the camera rig,
the IMU quaternions and the take's facts.

No ROS: dataset, geometry and matplotlib's Agg canvas only (:mod:`.figure`).
"""

from mpi08_ros.preview.figure import (
    DPI,
    FIGURE_SIZE,
    STEPS,
    PanelBox,
    Preview,
    check_frame,
    middle_frame,
    render_preview,
    save_png,
    write_preview,
)

__all__ = ['DPI', 'FIGURE_SIZE', 'PanelBox', 'Preview', 'STEPS', 'check_frame', 'middle_frame',
           'render_preview', 'save_png', 'write_preview']
