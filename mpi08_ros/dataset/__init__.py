"""The MPI08 dataset layer: pure Python + numpy readers, no ROS imports.

``open_take`` finds a take's files under a directory (a take folder or the whole
database root), reads and checks them, and returns a :class:`Take`.
"""

from mpi08_ros.dataset.cameras import Camera, read_camera
from mpi08_ros.dataset.discovery import Inventory, TakeFiles, scan, select_take
from mpi08_ros.dataset.errors import (
    CameraFormatError,
    DatasetError,
    DatasetWarning,
    DiscoveryError,
    MeshFormatError,
    SensorFormatError,
    SilhouetteError,
)
from mpi08_ros.dataset.listing import TakeListing, list_takes, take_listing, take_listings
from mpi08_ros.dataset.mesh import Mesh, read_mesh
from mpi08_ros.dataset.sensors import (
    VARIANTS,
    SensorStream,
    read_sensor_header,
    read_sensor_stream,
    sanitize_sensor_names,
)
from mpi08_ros.dataset.silhouettes import (
    SilhouetteHeader,
    Silhouettes,
    parse_silhouette_name,
    read_silhouette_header,
    read_silhouettes,
)
from mpi08_ros.dataset.take import (
    Frame,
    FrameRangeError,
    SourceFile,
    Take,
    frame_range,
    open_take,
    take_source_files,
)
from mpi08_ros.dataset.take_geometry import (
    FrameHull,
    frame_hull,
    take_cameras,
    take_consistency,
    take_rle_order,
)
from mpi08_ros.dataset.world import LengthUnit, WorldConvention, decide_length_unit
from mpi08_ros.options import TakeOptions

__all__ = [
    'Camera', 'CameraFormatError', 'DatasetError', 'DatasetWarning', 'DiscoveryError', 'Frame',
    'FrameHull', 'FrameRangeError', 'Inventory', 'LengthUnit', 'Mesh', 'MeshFormatError',
    'SensorFormatError', 'SensorStream', 'SilhouetteError', 'SilhouetteHeader', 'Silhouettes',
    'SourceFile', 'Take', 'TakeFiles', 'TakeListing', 'TakeOptions', 'VARIANTS',
    'WorldConvention', 'decide_length_unit', 'frame_hull', 'frame_range', 'list_takes',
    'open_take', 'parse_silhouette_name', 'read_camera', 'read_mesh', 'read_sensor_header',
    'read_sensor_stream', 'read_silhouette_header', 'read_silhouettes', 'sanitize_sensor_names',
    'scan', 'select_take', 'take_cameras', 'take_consistency', 'take_listing', 'take_listings',
    'take_rle_order', 'take_source_files',
]
