"""The MPI08 dataset layer: pure Python + numpy readers, no ROS imports.

``open_take`` finds a take's files under a directory (a take folder or the whole
database root), reads and checks them, and returns a :class:`Take`.
"""

from .cameras import Camera, read_camera
from .discovery import Inventory, TakeFiles, scan, select_take
from .errors import (
    CameraFormatError,
    DatasetError,
    DatasetWarning,
    DiscoveryError,
    MeshFormatError,
    SensorFormatError,
    SilhouetteError,
)
from .mesh import Mesh, read_mesh
from .sensors import (
    VARIANTS,
    SensorStream,
    read_sensor_header,
    read_sensor_stream,
    sanitize_sensor_names,
)
from .silhouettes import (
    SilhouetteHeader,
    Silhouettes,
    parse_silhouette_name,
    read_silhouette_header,
    read_silhouettes,
)
from ..options import TakeOptions
from .take import (
    Frame,
    FrameRangeError,
    SourceFile,
    Take,
    frame_range,
    open_take,
    take_source_files,
)
from .listing import TakeListing, list_takes, take_listing, take_listings
from .world import LengthUnit, WorldConvention, decide_length_unit

__all__ = [
    'Camera', 'CameraFormatError', 'DatasetError', 'DatasetWarning', 'DiscoveryError', 'Frame',
    'FrameRangeError', 'frame_range',
    'Inventory', 'LengthUnit', 'Mesh', 'MeshFormatError', 'SensorFormatError', 'SensorStream',
    'SilhouetteError', 'SilhouetteHeader', 'Silhouettes', 'SourceFile', 'Take', 'TakeFiles',
    'TakeListing', 'TakeOptions', 'list_takes', 'read_silhouette_header', 'take_listing',
    'take_listings', 'take_source_files',
    'VARIANTS',
    'WorldConvention', 'decide_length_unit', 'open_take', 'parse_silhouette_name',
    'read_camera', 'read_mesh', 'read_sensor_header', 'read_sensor_stream', 'read_silhouettes',
    'sanitize_sensor_names', 'scan', 'select_take',
]
