"""A take: the mesh, the cameras, one IMU stream and the silhouettes, tied together."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from mpi08_ros.dataset._text import describe_os_error
from mpi08_ros.dataset.cameras import Camera, read_camera
from mpi08_ros.dataset.discovery import Inventory, TakeFiles, scan, select_take
from mpi08_ros.dataset.errors import DatasetError, DatasetWarning
from mpi08_ros.dataset.mesh import Mesh, read_mesh
from mpi08_ros.dataset.rle import fill_mask
from mpi08_ros.dataset.sensors import SensorStream, read_sensor_stream
from mpi08_ros.dataset.silhouettes import Silhouettes, read_silhouettes
from mpi08_ros.dataset.world import LengthUnit, WorldConvention, decide_length_unit
from mpi08_ros.errors import OptionError
from mpi08_ros.geometry.consistency import OrderDecision, decide_rle_order, sample_frames
from mpi08_ros.geometry.projection import camera
from mpi08_ros.options import SENSOR_NAMES, VIEWS, TakeOptions

#: The frame rate of the MPI08 recordings, used if a file states none.
DEFAULT_FPS = 40.0
#: MPI08's five sensors in the order the format description gives (left shin, right
#: shin, upper back, left hand, right hand): their names whatever the labels say (the
#: description's own example labels have typos, e.g. "rknee lankle" for the right shin).
MPI08_SENSOR_NAMES = ('left_shin', 'right_shin', 'upper_back', 'left_hand', 'right_hand')
#: Quaternions further than this from unit norm are normalised (silently below the
#: reader's warning threshold): every orientation handed on is unit to 1e-9.
UNIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Frame:
    """One frame's data.

    Attributes:
        index: 0-based frame index in the take.
        time: seconds since the take's first frame, ``index / fps``.
        orientations: (S, 4) float64 (w, x, y, z) sensor orientations in the
            dataset world (y-up), as read (renormalised where needed).
        masks: view -> (H, W) uint8 silhouette, 255 = person.
    """

    index: int
    time: float
    orientations: np.ndarray
    masks: dict[int, np.ndarray]


@dataclass(frozen=True)
class SourceFile:
    """Provenance of one file the take was read from."""

    role: str
    path: Path
    size: int
    sha256: str


@dataclass(frozen=True)
class Take:
    """An MPI08 take, read and checked.

    Geometry (mesh, joints, camera centres) is kept in the file's length unit and
    the dataset's y-up world; :attr:`world` converts it to ROS metres and axes.

    Attributes:
        files: which files were used.
        mesh: the actor's mesh and skeleton.
        cameras: view -> camera calibration.
        silhouettes: view -> silhouette sequence.
        sensors: the IMU stream of the chosen orientation variant.
        orientation_variant: ``calibrated``, ``global`` or ``aligned``.
        views: the usable views, sorted.
        fps: frames per second.
        num_frames: frames in the take (the shortest stream).
        length_unit: the length unit decision.
        world: dataset world to ROS world conversion (metres, up axis).
        warnings: everything suspicious found while reading.
        options: the options the take was opened with.
        inputs: every database file found under the searched directory (and the
            overrides): what no output may overwrite.
        rle_order_decision: with ``rle_order: auto``, how the pixel order was decided
            (both orders' hull consistency), else None.
    """

    files: TakeFiles
    mesh: Mesh
    cameras: dict[int, Camera]
    silhouettes: dict[int, Silhouettes]
    sensors: SensorStream
    orientation_variant: str
    views: tuple[int, ...]
    fps: float
    num_frames: int
    length_unit: LengthUnit
    world: WorldConvention
    warnings: tuple[DatasetWarning, ...]
    options: TakeOptions = field(default_factory=TakeOptions)
    inputs: tuple[Path, ...] = ()
    rle_order_decision: OrderDecision | None = None

    @property
    def take_id(self) -> str:
        """``<actor>_<seq>_<take>``."""
        return self.files.take_id

    def image_size(self, view: int | None = None) -> tuple[int, int]:
        """(width, height) in pixels of one view (default: the first)."""
        silhouettes = self.silhouettes[self.views[0] if view is None else view]
        return silhouettes.width, silhouettes.height

    def orientations(self, frame: int) -> np.ndarray:
        """(S, 4) (w, x, y, z) sensor orientations of one frame, dataset world."""
        self._check(frame)
        return self.sensors.quaternions[frame]

    def mask(self, view: int, frame: int, out: np.ndarray | None = None) -> np.ndarray:
        """(H, W) uint8 silhouette of one view and frame (255 = person)."""
        self._check(frame)
        return self.silhouettes[view].mask(frame, out)

    def frames(self, start: int = 0, end: int | None = None) -> Iterator[Frame]:
        """Frames ``start..end`` (inclusive; None = last), decoded one at a time."""
        last = self.num_frames - 1 if end is None else end
        self._check(start)
        self._check(last)
        for index in range(start, last + 1):
            yield Frame(index=index, time=index / self.fps, orientations=self.orientations(index),
                        masks={view: self.mask(view, index) for view in self.views})

    def source_files(self) -> list[SourceFile]:
        """Every file read for this take, with size and sha256 (for provenance)."""
        return source_files(self.files, self.orientation_variant, self.views)

    def sensor_positions(self) -> np.ndarray:
        """(S, 3) rest-pose position of each sensor's joint, file units, dataset world.

        The mesh's centroid stands for a joint id that names no listed joint (warned at
        open).
        """
        index = {int(joint): k for k, joint in enumerate(self.mesh.joint_ids)}
        centroid = self.mesh.vertices.mean(axis=0)
        return np.array([self.mesh.joint_positions[index[int(joint)]] if int(joint) in index
                         else centroid for joint in self.sensors.joint_ids])

    def _check(self, frame: int) -> None:
        if not 0 <= frame < self.num_frames:
            raise IndexError(f'frame {frame} out of range 0..{self.num_frames - 1}')


def source_files(files: TakeFiles, orientations: str, views: tuple[int, ...] | list[int]
                 ) -> list[SourceFile]:
    """The files a take of ``files`` with these orientations and views reads.

    They come in a fixed order (mesh, sensors, projections, silhouettes), each with its
    size and sha256.
    """
    entries = [('mesh', files.mesh), (f'sensors_{orientations}', files.sensors[orientations])]
    entries += [(f'projection_{view:02d}', files.projections[view]) for view in views]
    entries += [(f'silhouettes_{view:02d}', files.silhouettes[view]) for view in views]
    out = []
    for role, path in entries:
        digest = hashlib.sha256()
        try:
            with open(path, 'rb') as stream:
                for block in iter(lambda: stream.read(1 << 20), b''):
                    digest.update(block)
            size = os.path.getsize(path)
        except OSError as exc:
            raise DatasetError(path, describe_os_error(exc)) from None
        out.append(SourceFile(role, path, size, digest.hexdigest()))
    return out


def take_source_files(path: Path | str, options: TakeOptions | None = None,
                      **changes: Any) -> list[SourceFile]:
    """What :meth:`Take.source_files` of ``open_take(path, options, **changes)`` would return.

    The files are found and hashed without reading them as data (for deciding whether an
    existing conversion is up to date).

    Raises:
        DatasetError: the take's files cannot be found or read.
        OptionError: an option outside its allowed values.
    """
    options = options or TakeOptions()
    if changes:
        options = replace(options, **changes)
    files = select_files(scan(Path(path)), options)
    return source_files(files, options.orientations, selected_views(files, options.views,
                                                                    Path(path)))


def select_files(inventory: Inventory, options: TakeOptions) -> TakeFiles:
    """The files of the take ``options`` select (:func:`select_take` with its options)."""
    return select_take(inventory, options.take, orientations=options.orientations,
                       mesh_file=options.mesh_file, sensor_file=options.sensor_file,
                       projection_dir=options.projection_dir,
                       silhouette_files=list(options.silhouette_files) or None)


class FrameRangeError(OptionError):
    """A frame range outside the take; ``name`` is ``start_frame`` or ``end_frame``."""


def frame_range(num_frames: int, start: int, end: int) -> tuple[int, int]:
    """Validate an inclusive frame range against a take's length; returns (start, last).

    An ``end`` of -1 stands for the last frame.

    Raises:
        FrameRangeError: naming the bound that is wrong.
    """
    last = num_frames - 1 if end == -1 else end
    if start < 0:
        raise FrameRangeError('start_frame', f'{start} is negative')
    if start > num_frames - 1:
        raise FrameRangeError('start_frame', f'{start} is past the last frame {num_frames - 1}')
    if end < -1 or last > num_frames - 1:
        raise FrameRangeError('end_frame', f'{end} is outside the take (frames '
                              f'0..{num_frames - 1}, or -1 for the last)')
    if last < start:
        raise FrameRangeError('end_frame', f'{end} is before start frame {start}')
    return start, last


def open_take(path: Path | str, options: TakeOptions | None = None, **changes: Any) -> Take:
    """Find, read and check a take under ``path`` (a take folder or the database root).

    Args:
        path: directory to search recursively.
        options: how to find and read the take (default :class:`TakeOptions`()).
        **changes: :class:`TakeOptions` fields replacing those of ``options``, e.g.
            ``open_take(root, take='ab_walk_01', orientations='global')``:
            ``take`` (``<actor>_<seq>_<take>``, needed when several takes exist),
            ``orientations`` (``calibrated`` = SensorOrisTaSa, default; ``global`` =
            SensorOrisTaSaOnlyGlobal; ``aligned`` = SensorOrisTa), ``views``,
            ``rle_order``, ``rle_layout``, ``length_unit``, ``up_axis``, ``fps`` and the
            file overrides ``mesh_file``, ``sensor_file``, ``projection_dir``,
            ``silhouette_files``.

    Raises:
        DatasetError: a subclass naming the file and line or frame.
        OptionError: an option outside its allowed values, naming it.
    """
    options = options or TakeOptions()
    if changes:
        options = replace(options, **changes)  # validates the changed values
    root = Path(path)
    inventory = scan(root)
    files = select_files(inventory, options)
    warnings = list(files.warnings)
    usable = selected_views(files, options.views, root)

    mesh = read_mesh(files.mesh)
    warnings += mesh.warnings
    sensors = read_sensor_stream(files.sensors[options.orientations])
    warnings += sensors.warnings
    sensors = _named_unit_sensors(sensors, options.sensor_names)
    warnings += _unplaced_sensors(sensors, mesh)
    cameras = {}
    silhouettes = {}
    read_order = 'column' if options.rle_order == 'auto' else options.rle_order
    # The silhouette files are read two at a time (inflating and numpy release the GIL);
    # results, warnings and the first error come in view order, as if read one by one.
    with ThreadPoolExecutor(max_workers=2) as pool:
        reading = {view: pool.submit(read_silhouettes, files.silhouettes[view],
                                     layout=options.rle_layout, order=read_order,
                                     view=view) for view in usable}
        try:
            for view in usable:
                cameras[view] = read_camera(files.projections[view], view=view)
                warnings += cameras[view].warnings
                silhouettes[view] = reading[view].result()
                warnings += silhouettes[view].warnings
        except BaseException:
            for future in reading.values():
                future.cancel()
            raise

    counts = {f'view {view}': s.num_frames for view, s in silhouettes.items()}
    counts[sensors.path.name] = sensors.num_frames
    num_frames = common_length(counts, sensors.path, root, warnings)
    fps = options.fps or _frame_rate(silhouettes, root, warnings)
    sizes = {view: (silhouettes[view].width, silhouettes[view].height) for view in usable}
    if len(set(sizes.values())) > 1:
        warnings.append(DatasetWarning(root, f'views have different image sizes {sizes}'))

    unit = decide_length_unit(mesh.bounding_box_extent(), options.length_unit)
    if unit.guessed:
        warnings.append(DatasetWarning(files.mesh, f'length unit: {unit.reason}'))
    decision = None
    if options.rle_order == 'auto':
        decision = _decide_rle_order(cameras, silhouettes, mesh, unit, num_frames)
        order = decision.order or 'column'
        if decision.order is None:
            warnings.append(DatasetWarning(root, f'rle_order auto: {decision.reason}; using '
                                           f'column (set rle_order to be sure)'))
        silhouettes = {view: replace(s, order=order) for view, s in silhouettes.items()}
    return Take(
        files=files, mesh=mesh, cameras=cameras, silhouettes=silhouettes, sensors=sensors,
        orientation_variant=options.orientations, views=tuple(usable), fps=float(fps),
        num_frames=num_frames, length_unit=unit,
        world=WorldConvention(unit.scale, options.up_axis), warnings=tuple(warnings),
        options=options, inputs=_input_files(inventory, files), rle_order_decision=decision,
    )


#: Frames sampled to decide the RLE pixel order (``rle_order: auto``): 3 frames of 8
#: views at 1004x1004 take about 0.1-0.2 s on the project's 2-core machine.
ORDER_SAMPLE_FRAMES = 3


def _decide_rle_order(cameras: dict[int, Camera], silhouettes: dict[int, Silhouettes],
                      mesh: Mesh, unit: LengthUnit, num_frames: int) -> OrderDecision:
    """The pixel order under which silhouettes and calibrations agree (visual hull)."""
    views = sorted(cameras)
    pinholes = {view: camera(cameras[view].K, cameras[view].M,
                             (silhouettes[view].width, silhouettes[view].height))
                for view in views}

    def masks(view: int, frame: int, order: str) -> np.ndarray:
        s = silhouettes[view]
        return fill_mask(s.foreground_runs(frame), s.height, s.width, order)
    return decide_rle_order(pinholes, masks, sample_frames(num_frames, ORDER_SAMPLE_FRAMES),
                            mesh.vertices, unit.scale)


def _named_unit_sensors(sensors: SensorStream, given: tuple[str, ...]) -> SensorStream:
    """The stream with its final names and every quaternion unit to :data:`UNIT_TOLERANCE`.

    The final names are the given ones, MPI08's five, or the sanitised labels.
    """
    if given:
        if len(given) != sensors.num_sensors:
            raise SENSOR_NAMES.error(
                f'{len(given)} names given, but {sensors.path.name} has {sensors.num_sensors} '
                f'sensors (labels: {", ".join(repr(p) for p in sensors.body_parts)})')
        names = tuple(given)
    elif sensors.num_sensors == len(MPI08_SENSOR_NAMES):
        names = MPI08_SENSOR_NAMES
    else:
        names = sensors.names
    quaternions = sensors.quaternions
    norms = np.linalg.norm(quaternions, axis=-1, keepdims=True)
    off = np.abs(norms - 1.0) > UNIT_TOLERANCE
    if np.any(off):
        quaternions = np.where(off, quaternions / norms, quaternions)
    return replace(sensors, names=names, quaternions=quaternions)


def _unplaced_sensors(sensors: SensorStream, mesh: Mesh) -> list[DatasetWarning]:
    listed = {int(joint) for joint in mesh.joint_ids}
    return [DatasetWarning(sensors.path, f'sensor {name}: joint id {int(joint)} is not a listed '
                           f'joint of the mesh; its TF frame is placed at the mesh centroid')
            for name, joint in zip(sensors.names, sensors.joint_ids) if int(joint) not in listed]


def selected_views(files: TakeFiles, views: tuple[int, ...], root: Path) -> list[int]:
    """The views to read: every usable view of ``files``, or those of ``views``.

    Raises:
        OptionError: ``views`` names a view that is not usable.
    """
    usable = sorted(files.silhouettes)
    if not views:
        return usable
    unknown = sorted(set(views) - set(usable))
    if unknown:
        raise VIEWS.error(f'{unknown} are not usable views of take {files.take_id} under '
                          f'{root} (usable: {usable})')
    return sorted(set(views))


def common_length(counts: dict[str, int], sensor_path: Path, root: Path,
                  warnings: list[DatasetWarning]) -> int:
    """The take's length: the shortest of its streams' frame ``counts`` (by stream name).

    A warning is added when the counts differ.

    Raises:
        DatasetError: the take has no frames.
    """
    num_frames = min(counts.values())
    if len(set(counts.values())) > 1:
        listed = ', '.join(f'{name}: {count}' for name, count in counts.items())
        warnings.append(DatasetWarning(root, f'streams differ in length ({listed}); using the '
                                       f'shortest, {num_frames} frames'))
    if num_frames == 0:
        raise DatasetError(sensor_path, 'the take has no frames')
    return num_frames


def _frame_rate(silhouettes: dict[int, Silhouettes], root: Path,
                warnings: list[DatasetWarning]) -> float:
    """The files' samplingRate (MPI08: 40), with a warning when views disagree."""
    rates = {view: s.sampling_rate for view, s in silhouettes.items()}
    fps = next(iter(rates.values())) or DEFAULT_FPS
    if len(set(rates.values())) > 1:
        warnings.append(DatasetWarning(root, f'views disagree on samplingRate {rates}; '
                                       f'using {fps:g} fps'))
    return fps


def _input_files(inventory: Inventory, files: TakeFiles) -> tuple[Path, ...]:
    """Every database file found under the root, and the take's (override) files."""
    found = list(inventory.meshes) + [p for paths in inventory.sensors.values() for p in paths]
    found += [p for paths in inventory.projections.values() for p in paths]
    found += [p for p, _ in inventory.silhouettes]
    found += [files.mesh, *files.sensors.values(), *files.projections.values(),
              *files.silhouettes.values()]
    return tuple(sorted(set(found)))
