"""Geometry on plain arrays (numpy + scipy, no ROS).

It covers projection, the voxel visual hull, silhouette consistency and the RLE
pixel-order decision.

Everything is in the dataset's own units and frames: world points in the file's
length unit (y-up world), ``M`` (4, 4) world to camera, ``P = [K | 0] M``, pixel
coordinates (u = column, v = row) with [0, 0] the centre of the top-left pixel.
Arrays in, arrays out: nothing here imports the package beyond :mod:`mpi08_ros.errors`
and :mod:`mpi08_ros.options`, so the dataset layer can call geometry while it opens a
take (:mod:`mpi08_ros.dataset.take_geometry` applies these functions to a whole take).

- :mod:`.projection`: :func:`project` (pixels, depth, in-image), :class:`PinholeCamera`,
  :func:`common_view_centre`.
- :mod:`.hull`: :func:`hull_bounds`, :func:`plan_grid` (capped: :class:`GridTooLarge`),
  :func:`carve` (coarse to fine), :func:`reproject`, :func:`silhouette_iou`.
- :mod:`.consistency`: :func:`check_consistency` (:class:`ConsistencyReport`),
  :func:`decide_rle_order` (:class:`OrderDecision`).
"""

from mpi08_ros.geometry.consistency import (
    IOU_WARN,
    ORDER_MARGIN,
    ORDER_MIN_IOU,
    ConsistencyReport,
    OrderDecision,
    ViewConsistency,
    check_consistency,
    decide_rle_order,
    mesh_projection,
    sample_frames,
)
from mpi08_ros.geometry.hull import (
    DEFAULT_VOXEL_SIZE_M,
    MAX_CANDIDATES,
    MAX_VOXELS,
    Bounds,
    GridTooLarge,
    Hull,
    Overlap,
    VoxelGrid,
    carve,
    default_grid,
    hull_bounds,
    plan_grid,
    reproject,
    silhouette_iou,
    silhouette_overlap,
)
from mpi08_ros.geometry.projection import (
    PinholeCamera,
    Projection,
    camera,
    common_view_centre,
    in_image,
    pixel_indices,
    project,
    projection_matrix,
)

__all__ = [
    'Bounds', 'ConsistencyReport', 'DEFAULT_VOXEL_SIZE_M', 'GridTooLarge', 'Hull', 'IOU_WARN',
    'MAX_CANDIDATES', 'MAX_VOXELS', 'ORDER_MARGIN', 'ORDER_MIN_IOU', 'OrderDecision', 'Overlap',
    'PinholeCamera', 'Projection', 'ViewConsistency', 'VoxelGrid', 'camera', 'carve',
    'check_consistency', 'common_view_centre', 'decide_rle_order', 'default_grid', 'hull_bounds',
    'in_image', 'mesh_projection', 'pixel_indices', 'plan_grid', 'project', 'projection_matrix',
    'reproject', 'sample_frames', 'silhouette_iou', 'silhouette_overlap',
]
