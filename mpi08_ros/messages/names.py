"""Topic names and frame ids: one place for the naming rules.

Topic names are relative (``mpi08/...``) so that ``__ns`` and remapping work;
with the default namespace they resolve to ``/mpi08/...``. The image and the
camera_info of a view share the namespace ``mpi08/cam<NN>`` so that
image_transport camera subscribers (and Foxglove) pair them. ``/tf``,
``/tf_static`` and ``/clock`` are absolute, as tf2 and use_sim_time expect.

Frame ids carry a prefix (``frame_prefix``, default ``mpi08_``) so that two takes
played side by side never publish conflicting transforms; camera frames are the
optical frames of REP-103 (``..._optical``: z forward, x right, y down).
"""

from __future__ import annotations

from dataclasses import dataclass

from mpi08_ros.options import StreamOptions

MESH_TOPIC = 'mpi08/mesh'
SKELETON_TOPIC = 'mpi08/skeleton'
CAMERAS_TOPIC = 'mpi08/cameras'
TAKE_INFO_TOPIC = 'mpi08/take_info'
CLOCK_TOPIC = '/clock'
TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'


@dataclass(frozen=True)
class FrameIds:
    """The frame ids of a stream.

    Attributes:
        prefix: prepended to every frame id (``mpi08_``).
        world: the world frame (``<prefix>world`` unless overridden, e.g. ``map``).
    """

    prefix: str
    world: str

    @classmethod
    def of(cls, options: StreamOptions) -> FrameIds:
        """The frame ids a stream's options give."""
        return cls(options.frame_prefix, options.world_frame or f'{options.frame_prefix}world')

    def camera(self, view: int) -> str:
        """``<prefix>cam<NN>_optical``: the view's optical frame (z forward, x right, y down)."""
        return f'{self.prefix}{camera_name(view)}_optical'

    def imu(self, sensor: str) -> str:
        """``<prefix>imu_<sensor>``."""
        return f'{self.prefix}imu_{sensor}'


def camera_name(view: int) -> str:
    """``cam<NN>``: a view's name in topics and labels."""
    return f'cam{view:02d}'


def imu_topic(sensor: str) -> str:
    """``mpi08/imu/<sensor>``."""
    return f'mpi08/imu/{sensor}'


def camera_info_topic(view: int) -> str:
    """``mpi08/cam<NN>/camera_info``."""
    return f'mpi08/{camera_name(view)}/camera_info'


def silhouette_topic(view: int) -> str:
    """``mpi08/cam<NN>/silhouette``."""
    return f'mpi08/{camera_name(view)}/silhouette'


def compressed_silhouette_topic(view: int) -> str:
    """``mpi08/cam<NN>/silhouette/compressed``: image_transport's ``compressed`` transport."""
    return silhouette_topic(view) + '/compressed'


def pose_topic(view: int) -> str:
    """``mpi08/cam<NN>/pose``."""
    return f'mpi08/{camera_name(view)}/pose'


def absolute(topic: str, namespace: str = '/') -> str:
    """A topic name as a node in ``namespace`` resolves it (no remapping)."""
    if topic.startswith('/'):
        return topic
    namespace = namespace.rstrip('/')
    return f'{namespace}/{topic}'
