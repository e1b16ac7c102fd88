"""A small synthetic MPI08 take, geometrically consistent, in the real formats.

A humanoid made of ellipsoid body parts (a triangle mesh with a 14-joint
skeleton and 2 skinning weights per vertex) walks in place; calibrated cameras
on a ring look at it; each silhouette is the projection of the posed mesh; five
IMUs on the shins, chest and hands report the orientation of their bones in
all three calibration variants. Units are millimetres, the world is y-up, as in
MPI08. The same generator writes the variants the tests need.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mpi08_ros.dataset.world import matrix_to_quaternion_wxyz, quat_multiply
from mpi08_ros.demo import writers

#: Listed joints: name, id, parent id, rest position (mm), rotation axis, ball.
#: The root (id 0, the pelvis at (0, 950, 0)) is not listed, as in MPI08.
JOINTS = (
    ('spine', 1, 0, (0, 1050, 0), (1, 0, 0), 0),
    ('neck', 2, 1, (0, 1450, 0), (1, 0, 0), 0),
    ('lshoulder', 3, 1, (185, 1410, 0), (1, 0, 0), 1),
    ('lelbow', 4, 3, (200, 1130, 0), (1, 0, 0), 0),
    ('lwrist', 5, 4, (210, 880, 0), (1, 0, 0), 0),
    ('rshoulder', 6, 1, (-185, 1410, 0), (1, 0, 0), 1),
    ('relbow', 7, 6, (-200, 1130, 0), (1, 0, 0), 0),
    ('rwrist', 8, 7, (-210, 880, 0), (1, 0, 0), 0),
    ('lhip', 9, 0, (95, 930, 0), (1, 0, 0), 1),
    ('lknee', 10, 9, (100, 500, 0), (1, 0, 0), 0),
    ('lankle', 11, 10, (105, 85, 0), (1, 0, 0), 0),
    ('rhip', 12, 0, (-95, 930, 0), (1, 0, 0), 1),
    ('rknee', 13, 12, (-100, 500, 0), (1, 0, 0), 0),
    ('rankle', 14, 13, (-105, 85, 0), (1, 0, 0), 0),
)
ROOT_ID = 0
ROOT_POSITION = np.array([0.0, 950.0, 0.0])

#: Body parts: primary joint id, blend joint id, start, end (mm), radius (mm).
PARTS = (
    (ROOT_ID, 1, (0, 880, 0), (0, 1040, 0), 150),
    (1, ROOT_ID, (0, 1040, 0), (0, 1440, 0), 160),
    (2, 1, (0, 1490, 0), (0, 1720, 0), 105),
    (3, 1, (185, 1410, 0), (200, 1130, 0), 52),
    (4, 3, (200, 1130, 0), (210, 880, 0), 42),
    (5, 4, (210, 880, 0), (215, 730, 0), 38),
    (6, 1, (-185, 1410, 0), (-200, 1130, 0), 52),
    (7, 6, (-200, 1130, 0), (-210, 880, 0), 42),
    (8, 7, (-210, 880, 0), (-215, 730, 0), 38),
    (9, ROOT_ID, (95, 930, 0), (100, 500, 0), 78),
    (10, 9, (100, 500, 0), (105, 85, 0), 58),
    (11, 10, (105, 40, -40), (110, 40, 190), 45),
    (12, ROOT_ID, (-95, 930, 0), (-100, 500, 0), 78),
    (13, 12, (-100, 500, 0), (-105, 85, 0), 58),
    (14, 13, (-105, 40, -40), (-110, 40, 190), 45),
)

#: Sensors as in the format description's figure: body-part text and joint id.
SENSORS = (('lknee lankle', 10), ('rknee rankle', 13), ('chest neck', 1),
           ('lwrist lhand', 5), ('rwrist rhand', 8))


@dataclass(frozen=True)
class DemoOptions:
    """What to generate; the defaults are the built-in demo take.

    Attributes:
        frames: number of frames.
        views: camera views (numbered from 00, as in MPI08).
        width, height: image size in pixels (MPI08: 1004 x 1004).
        fps: frame rate.
        actor, sequence, take: name components of the take.
        rle_layout: ``A``, ``B`` or ``C``; rle_order: ``column`` or ``row``.
        mat_version: ``5``, ``7.3``, or None for no .mat (only the .dat twin).
        write_dat: also write the ``.dat`` text twins.
        face_base: vertex numbering in faces, 1 (MATLAB) or 0.
        sensor_entries: the sensor line's (text, joint id) entries.
        newline, separator: text layout.
        uncalibrated_view: also write silhouettes for this view without a proj file.
        scale: file length unit per millimetre (1 = mm, 0.001 = m).
    """

    frames: int = 80
    views: tuple[int, ...] = (0, 1, 2, 3)
    width: int = 1004
    height: int = 1004
    fps: float = 40.0
    actor: str = 'demo'
    sequence: str = 'walk'
    take: str = '01'
    rle_layout: str = 'A'
    rle_order: str = 'column'
    mat_version: str | None = '5'
    write_dat: bool = True
    face_base: int = 1
    sensor_entries: tuple[tuple[str, int], ...] = SENSORS
    newline: str = '\n'
    separator: str = ' '
    uncalibrated_view: int | None = None
    scale: float = 1.0

    @property
    def take_id(self) -> str:
        """``<actor>_<seq>_<take>``."""
        return f'{self.actor}_{self.sequence}_{self.take}'


# --- geometry --------------------------------------------------------------------------

def _frame_for(direction: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal columns (a, b, u) with u along ``direction``."""
    u = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a = np.cross(helper, u)
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(u, a), u], axis=1)


def _ellipsoid(start, end, radius, n_lat: int = 9, n_lon: int = 14):
    """Vertices, 0-based faces and bone parameter t in [0, 1] of one body part."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    half = np.linalg.norm(axis) / 2 + radius * 0.35
    frame = _frame_for(axis)
    centre = (start + end) / 2
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = [np.array([0.0, 0.0, -1.0])]
    for phi in lat:
        for theta in lon:
            ring.append(np.array([np.cos(phi) * np.cos(theta), np.cos(phi) * np.sin(theta),
                                  np.sin(phi)]))
    ring.append(np.array([0.0, 0.0, 1.0]))
    unit = np.array(ring)
    local = unit * np.array([radius, radius, half])
    vertices = centre + local @ frame.T
    faces = []
    rows = len(lat)
    for k in range(n_lon):  # bottom cap
        faces.append((0, 1 + (k + 1) % n_lon, 1 + k))
    for r in range(rows - 1):
        for k in range(n_lon):
            a = 1 + r * n_lon + k
            b = 1 + r * n_lon + (k + 1) % n_lon
            c = a + n_lon
            d = b + n_lon
            faces += [(a, b, d), (a, d, c)]
    top = len(unit) - 1
    base = 1 + (rows - 1) * n_lon
    for k in range(n_lon):
        faces.append((top, base + k, base + (k + 1) % n_lon))
    t = np.clip(((vertices - start) @ (axis / np.linalg.norm(axis))) / np.linalg.norm(axis), 0, 1)
    return vertices, np.array(faces), t


@dataclass(frozen=True)
class Humanoid:
    """The rest-pose mesh and skeleton (mm, y-up)."""

    vertices: np.ndarray
    faces: np.ndarray
    skin_ids: np.ndarray
    skin_weights: np.ndarray
    part_of_vertex: np.ndarray


def build_humanoid() -> Humanoid:
    """The demo actor: ellipsoid parts with 2 skinning weights per vertex."""
    vertices, faces, ids, weights, parts = [], [], [], [], []
    offset = 0
    for index, (primary, blend, start, end, radius) in enumerate(PARTS):
        v, f, t = _ellipsoid(start, end, radius)
        # Full weight on the part's own joint, blended with the neighbour near
        # the proximal end so the mesh bends smoothly at joints.
        own = np.where(t < 0.2, 0.6 + 0.4 * (t / 0.2), 1.0)
        vertices.append(v)
        faces.append(f + offset)
        ids.append(np.stack([np.full(len(v), primary), np.full(len(v), blend)], axis=1))
        weights.append(np.stack([own, 1.0 - own], axis=1))
        parts.append(np.full(len(v), index))
        offset += len(v)
    return Humanoid(np.concatenate(vertices), np.concatenate(faces), np.concatenate(ids),
                    np.concatenate(weights), np.concatenate(parts))


def _rotation(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    cross = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return c * np.eye(3) + s * cross + (1 - c) * np.outer(axis, axis)


def _about(point, rotation) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = np.asarray(point, float) - rotation @ np.asarray(point, float)
    return transform


def joint_angles(time: float) -> dict[int, float]:
    """Walking in place at 1 Hz: joint id -> angle (rad) about the joint's axis."""
    phase = 2 * np.pi * 1.0 * time
    swing = np.sin(phase)
    return {
        1: 0.08 * np.sin(2 * phase), 2: 0.1 * np.sin(phase + 0.5),
        3: 0.45 * swing, 4: -0.35 - 0.2 * swing, 5: 0.15 * np.sin(phase + 1.0),
        6: -0.45 * swing, 7: -0.35 + 0.2 * swing, 8: 0.15 * np.sin(phase + 2.0),
        9: -0.5 * swing, 10: 0.35 * (1 + np.sin(phase - 1.2)), 11: 0.15 * np.sin(phase),
        12: 0.5 * swing, 13: 0.35 * (1 - np.sin(phase - 1.2)), 14: -0.15 * np.sin(phase),
    }


def pose(time: float) -> dict[int, np.ndarray]:
    """Global 4x4 transforms (mm) of the root and every listed joint at ``time``."""
    transforms = {ROOT_ID: _about(ROOT_POSITION, _rotation((0, 1, 0), 0.35 * np.sin(
        2 * np.pi * 0.25 * time)))}
    angles = joint_angles(time)
    for _, joint_id, parent, position, axis, _ in JOINTS:  # parents come first
        local = _about(position, _rotation(axis, angles[joint_id]))
        transforms[joint_id] = transforms[parent] @ local
    return transforms


def posed_vertices(body: Humanoid, transforms: dict[int, np.ndarray]) -> np.ndarray:
    """(V, 3) linear blend skinned vertices."""
    homogeneous = np.hstack([body.vertices, np.ones((len(body.vertices), 1))])
    out = np.zeros((len(body.vertices), 3))
    for k in range(body.skin_ids.shape[1]):
        for joint_id in np.unique(body.skin_ids[:, k]):
            rows = body.skin_ids[:, k] == joint_id
            moved = homogeneous[rows] @ transforms[int(joint_id)].T
            out[rows] += body.skin_weights[rows, k:k + 1] * moved[:, :3]
    return out


def camera_matrices(view_index: int, count: int, width: int, height: int):
    """K, M (mm) of a camera on a ring around the actor, looking at its centre."""
    angle = 2 * np.pi * view_index / count + 0.3
    centre = np.array([3300 * np.sin(angle), 1500 + 150 * np.cos(3 * angle),
                       3300 * np.cos(angle)])
    target = np.array([0.0, 950.0, 0.0])
    forward = (target - centre) / np.linalg.norm(target - centre)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    A = np.stack([right, down, forward])
    M = np.eye(4)
    M[:3, :3] = A
    M[:3, 3] = -A @ centre
    focal = 1.15 * max(width, height)
    K = np.array([[focal, 0.0, (width - 1) / 2 + 3.5], [0.0, focal * 1.002, (height - 1) / 2 - 2.0],
                  [0.0, 0.0, 1.0]])
    return K, M


def _fill_convex(mask: np.ndarray, points: np.ndarray) -> None:
    """Set the pixels whose centres lie in the convex hull of 2-D points to 255.

    A centre (x, y) is inside a counter-clockwise polygon when it is left of (or on)
    every edge a -> b: ``(bx - ax) * (y - ay) >= (by - ay) * (x - ax)``. The right side
    is monotone in x, so each edge bounds every row to a prefix or a suffix of the
    columns, found by binary search with the same floating-point comparisons as the
    per-pixel test (the masks are bit-identical to it): O(rows x edges), not
    O(rows x columns x edges).
    """
    from scipy.spatial import ConvexHull

    hull = points[ConvexHull(points).vertices]
    height, width = mask.shape
    top = max(int(np.ceil(hull[:, 1].min())), 0)
    bottom = min(int(np.floor(hull[:, 1].max())), height - 1)
    left = max(int(np.ceil(hull[:, 0].min())), 0)
    right = min(int(np.floor(hull[:, 0].max())), width - 1)
    if top > bottom or left > right:
        return
    ys = np.arange(top, bottom + 1, dtype=float)
    xs = np.arange(left, right + 1, dtype=float)
    first = np.zeros(len(ys), dtype=np.intp)  # per row: the columns [first, end) are inside
    end = np.full(len(ys), len(xs), dtype=np.intp)
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        row_side = (b[0] - a[0]) * (ys - a[1])
        column_side = (b[1] - a[1]) * (xs - a[0])  # monotone in x
        if b[1] > a[1]:  # non-decreasing: a prefix of the columns
            end = np.minimum(end, np.searchsorted(column_side, row_side, side='right'))
        elif b[1] < a[1]:  # non-increasing: a suffix
            first = np.maximum(first, np.searchsorted(-column_side, -row_side, side='left'))
        else:  # a horizontal edge: all columns or none
            end = np.where(row_side >= column_side[0], end, 0)
    columns = np.arange(len(xs))
    inside = (columns >= first[:, None]) & (columns < end[:, None])
    np.copyto(mask[top:bottom + 1, left:right + 1], 255, where=inside)


def render_silhouette(body: Humanoid, vertices: np.ndarray, P: np.ndarray, width: int,
                      height: int) -> np.ndarray:
    """(H, W) uint8 mask of the posed mesh seen through P (each part is convex)."""
    mask = np.zeros((height, width), dtype=np.uint8)
    homogeneous = np.hstack([vertices, np.ones((len(vertices), 1))]) @ P.T
    pixels = homogeneous[:, :2] / homogeneous[:, 2:3]
    for index in range(len(PARTS)):
        _fill_convex(mask, pixels[body.part_of_vertex == index])
    return mask


def sensor_orientations(times: np.ndarray, joint_ids) -> dict[str, np.ndarray]:
    """(N, S, 4) (w, x, y, z) per variant: calibrated, global and aligned."""
    offsets = [matrix_to_quaternion_wxyz(_rotation(axis, angle)) for axis, angle in
               (((0, 1, 0), 0.4), ((1, 0, 0), -0.3), ((0, 0, 1), 0.2), ((1, 1, 0), 0.5),
                ((0, 1, 1), -0.6))]
    inertial = matrix_to_quaternion_wxyz(_rotation((0, 1, 0), np.deg2rad(30)))
    inertial_inverse = inertial * np.array([1, -1, -1, -1])
    out = {name: np.zeros((len(times), len(joint_ids), 4)) for name in
           ('calibrated', 'global', 'aligned')}
    for frame, time in enumerate(times):
        transforms = pose(time)
        for s, joint in enumerate(joint_ids):
            bone = matrix_to_quaternion_wxyz(transforms[joint][:3, :3])
            sensor = quat_multiply(bone, offsets[s % len(offsets)])
            out['calibrated'][frame, s] = bone
            out['global'][frame, s] = sensor
            out['aligned'][frame, s] = quat_multiply(inertial_inverse, sensor)
    for array in out.values():
        array /= np.linalg.norm(array, axis=2, keepdims=True)
    return out


def write_demo_take(out_dir: Path | str, options: DemoOptions = DemoOptions(), *,
                    progress: Callable[[str], None] | None = None) -> Path:
    """Write the synthetic take under ``out_dir`` in the database's folder layout.

    ``progress(what)`` is called after each file and each rendered silhouette frame; an
    exception it raises (e.g. :class:`~mpi08_ros.errors.Interrupted`) stops the writing
    (the caller removes the partly written directory).

    Layout::

        InputFiles/MeshModel.dat
        InputFiles/ProjectionMatrices/proj00.dat ...
        PriorFiles/SensorOrisTa_<take>.dat, SensorOrisTaSa_..., SensorOrisTaSaOnlyGlobal_...
        Silhouettes/MPI_<actor>_<seq>_<take>_<fps>_<view>.mat (and .dat)

    Returns:
        ``out_dir``.
    """
    out = Path(out_dir)
    done = progress or (lambda what: None)
    style = writers.TextStyle(options.newline, options.separator)
    inputs = out / 'InputFiles'
    projections = inputs / 'ProjectionMatrices'
    priors = out / 'PriorFiles'
    silhouettes = out / 'Silhouettes'
    for folder in (projections, priors, silhouettes):
        folder.mkdir(parents=True, exist_ok=True)

    body = build_humanoid()
    s = options.scale
    joints = [(joint_id, np.asarray(position) * s, axis, parent, ball)
              for _, joint_id, parent, position, axis, ball in JOINTS]
    writers.write_mesh(inputs / 'MeshModel.dat', body.vertices * s, body.faces, body.skin_ids,
                       body.skin_weights, joints, face_base=options.face_base, style=style)
    done('mesh')

    times = np.arange(options.frames) / options.fps
    joint_ids = [joint for _, joint in SENSORS]
    variants = sensor_orientations(times, [joint_ids[k % len(joint_ids)] for k in
                                           range(len(options.sensor_entries))])
    for prefix, variant in (('SensorOrisTa', 'aligned'), ('SensorOrisTaSa', 'calibrated'),
                            ('SensorOrisTaSaOnlyGlobal', 'global')):
        writers.write_sensors(priors / f'{prefix}_{options.take_id}.dat',
                              list(options.sensor_entries), variants[variant], style=style)
        done(prefix)

    poses = [posed_vertices(body, pose(t)) * s for t in times]
    all_views = list(options.views) + ([options.uncalibrated_view]
                                       if options.uncalibrated_view is not None else [])
    for index, view in enumerate(all_views):
        K, M = camera_matrices(index, len(all_views), options.width, options.height)
        M = M.copy()
        M[:3, 3] *= s
        P = np.hstack([K, np.zeros((3, 1))]) @ M
        if view in options.views:
            writers.write_projection(projections / f'proj{view:02d}.dat', P, K, M, style=style)
        masks = []
        for vertices in poses:
            masks.append(render_silhouette(body, vertices, P, options.width, options.height))
            done(f'view {view:02d} frame {len(masks) - 1}')
        streams = writers.encode_masks(masks, options.rle_layout, options.rle_order)
        stem = f'MPI_{options.take_id}_{int(options.fps)}_{view:02d}'
        if options.mat_version is not None:
            writers.write_silhouettes_mat(silhouettes / f'{stem}.mat', streams, options.height,
                                          options.width, options.fps,
                                          version=options.mat_version)
        if options.write_dat:
            writers.write_silhouettes_dat(silhouettes / f'{stem}.dat', streams, options.height,
                                          options.width, options.fps, style=style)
        done(f'view {view:02d}')
    return out


def small_options(**changes) -> DemoOptions:
    """A quick variant for tests: small images, few frames."""
    return replace(DemoOptions(frames=24, width=160, height=120), **changes)
