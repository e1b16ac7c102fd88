"""Topic names and frame ids: one place for the naming rules.

Topic names are relative (``mpi08/...``) so that ``__ns`` and remapping work;
with the default namespace they resolve to ``/mpi08/...``. The image and the
camera_info of a view share the namespace ``mpi08/cam<NN>`` so that
image_transport camera subscribers pair them.
"""

from __future__ import annotations

MESH_TOPIC = 'mpi08/mesh'
SKELETON_TOPIC = 'mpi08/skeleton'
CLOCK_TOPIC = '/clock'
TF_STATIC_TOPIC = '/tf_static'


def camera_frame_id(view: int) -> str:
    """``cam<NN>``: the view's optical frame (z forward, x right, y down)."""
    return f'cam{view:02d}'


def imu_frame_id(sensor: str) -> str:
    """``imu_<sensor>``."""
    return f'imu_{sensor}'


def imu_topic(sensor: str) -> str:
    """``mpi08/imu/<sensor>``."""
    return f'mpi08/imu/{sensor}'


def camera_info_topic(view: int) -> str:
    """``mpi08/cam<NN>/camera_info``."""
    return f'mpi08/{camera_frame_id(view)}/camera_info'


def silhouette_topic(view: int) -> str:
    """``mpi08/cam<NN>/silhouette``."""
    return f'mpi08/{camera_frame_id(view)}/silhouette'


def pose_topic(view: int) -> str:
    """``mpi08/cam<NN>/pose``."""
    return f'mpi08/{camera_frame_id(view)}/pose'


def absolute(topic: str, namespace: str = '/') -> str:
    """A topic name as a node in ``namespace`` resolves it (no remapping)."""
    if topic.startswith('/'):
        return topic
    namespace = namespace.rstrip('/')
    return f'{namespace}/{topic}'
