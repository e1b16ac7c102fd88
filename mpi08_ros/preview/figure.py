"""A take at a glance: one PNG of one frame's silhouettes, the rig and the IMUs.

The picture (:data:`FIGURE_SIZE`, always the same size):

- every view's silhouette at the frame (light = person), with the outline of the
  frame's voxel visual hull reprojected into that view over it and the view's
  reprojection IoU in its title (:mod:`mpi08_ros.geometry`: the same carve and
  the same IoU as ``mpi08 info``'s geometry check);
- the camera rig from above and from the side, in metres in the world handed to
  ROS (``up_axis``): camera centres, optical axes and frustum edges, the rest-pose
  mesh's footprint, the frame's hull, the world axes;
- each IMU's orientation quaternion (w, x, y, z) over the whole take as the Imu
  messages carry it (in the ROS world: ``WorldConvention.quaternions_wxyz``), with
  the frame marked;
- the take's facts: id, frames, fps, length unit, up axis, orientation variant.

matplotlib's object-oriented API on the Agg canvas: no pyplot, no global state, no
display. No ROS imports: dataset, geometry and matplotlib only.
"""

from __future__ import annotations

import math
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mpi08_ros.dataset import Take
from mpi08_ros.dataset.take_geometry import FrameHull, frame_hull, take_cameras
from mpi08_ros.geometry import (
    DEFAULT_VOXEL_SIZE_M,
    IOU_WARN,
    PinholeCamera,
    common_view_centre,
)
from mpi08_ros.options import FRAME
from mpi08_ros.outputs import atomic_output

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: The PNG's size in pixels (width, height) and its resolution.
FIGURE_SIZE = (1600, 1000)
DPI = 100
#: Silhouette colours (background, person) and the hull outline's.
BACKGROUND_RGB = (24, 24, 24)
PERSON_RGB = (225, 225, 225)
HULL_COLOR = '#ff6a13'
#: Colours of x, y, z (world axes; quaternion x, y, z) and of w, as RViz draws axes.
AXIS_COLORS = {'x': '#d62728', 'y': '#2ca02c', 'z': '#1f77b4', 'w': '#222222'}
CAMERA_COLOR = '#7b3fb5'
WARN_COLOR = '#b00020'
MESH_COLOR = '#9aa5b1'
#: World axes drawn in the rig plots, metres.
WORLD_AXIS_M = 0.5
#: The steps reported to ``progress``: :func:`render_preview` reports all but the
#: last, :func:`write_preview` all.
STEPS = ('masks', 'hull', 'silhouettes', 'rig', 'imu', 'render', 'write')

Progress = Callable[[str], None]


def _rgb(colour: tuple[int, int, int]) -> tuple[float, float, float]:
    return (colour[0] / 255, colour[1] / 255, colour[2] / 255)


def middle_frame(num_frames: int) -> int:
    """The default frame: the middle one (the first is often a still start pose)."""
    return max(num_frames - 1, 0) // 2


def check_frame(frame: int, num_frames: int) -> int:
    """``frame`` if it is one of the take's frames.

    Raises:
        OptionError: naming ``frame`` (negative, not an integer, or past the end).
    """
    frame = FRAME.check(frame)
    if frame > num_frames - 1:
        raise FRAME.error(f'{frame} is past the last frame {num_frames - 1} (the take has '
                          f'{num_frames} frames, 0..{num_frames - 1})')
    return frame


@dataclass(frozen=True)
class PanelBox:
    """Where one view's image landed in the PNG.

    Attributes:
        view: the view.
        left, top, right, bottom: PNG pixel coordinates (x = column, y = row, origin
            at the PNG's top-left corner) of the image's outer edges.
        width, height: the view's image size in pixels.
    """

    view: int
    left: float
    top: float
    right: float
    bottom: float
    width: int
    height: int

    def to_png(self, row: float, col: float) -> tuple[int, int]:
        """(PNG row, PNG column) of the centre of image pixel (row, col)."""
        x = self.left + (col + 0.5) / self.width * (self.right - self.left)
        y = self.top + (row + 0.5) / self.height * (self.bottom - self.top)
        return int(y), int(x)


@dataclass
class Preview:
    """A drawn preview.

    Attributes:
        image: (H, W, 3) uint8 RGB pixels, H x W = :data:`FIGURE_SIZE` reversed.
        panels: view -> where its image is in ``image``.
        hull: the frame's hull and its figures.
        frame: the frame drawn.
        seconds: drawing time (hull included).
    """

    image: np.ndarray
    panels: dict[int, PanelBox]
    hull: FrameHull
    frame: int
    seconds: float


@dataclass(frozen=True)
class _Box:
    """A rectangle in figure pixels, origin at the top-left (as the PNG's rows)."""

    x: float
    y: float
    w: float
    h: float

    def rect(self) -> tuple[float, float, float, float]:
        """The box as matplotlib's (left, bottom, width, height) figure fractions."""
        width, height = FIGURE_SIZE
        return (self.x / width, 1.0 - (self.y + self.h) / height, self.w / width,
                self.h / height)


# The layout, in figure pixels (FIGURE_SIZE): the top band holds the silhouettes
# (as wide as they need, at most SILHOUETTES_MAX_W), the rig (what is left) and
# the facts (FACTS_W, at the right); the bottom band the IMUs.
MARGIN = 14
TOP_Y, TOP_H = 48, 600
IMU_BOTTOM = 952  # the IMU band starts below what the top band used (IMU_ROOM above it)
IMU_ROOM = 64
FACTS_FONT = 8.5
FACTS_LINE_SPACING = 1.35
SILHOUETTES_MAX_W = 900
FACTS_W = 290
TITLE_H = 24  # a panel's title
GAP = 12


def _silhouette_boxes(count: int, aspect: float) -> list[_Box]:
    """The views' image boxes: the grid that draws them largest in the top band."""
    best: list[_Box] = []
    best_w = 0.0
    for rows in range(1, count + 1):
        cols = math.ceil(count / rows)
        w = min((SILHOUETTES_MAX_W - (cols - 1) * GAP) / cols,
                ((TOP_H - rows * TITLE_H - (rows - 1) * GAP) / rows) * aspect)
        if w > best_w:
            h = w / aspect
            best_w = w
            best = [_Box(MARGIN + (k % cols) * (w + GAP),
                         TOP_Y + TITLE_H + (k // cols) * (h + TITLE_H + GAP), w, h)
                    for k in range(count)]
    return best


def _area_mean(mask: np.ndarray, factor: int) -> tuple[np.ndarray, int]:
    """The mask averaged over ``factor`` x ``factor`` blocks (uint8), and the factor.

    The last blocks are padded with background.

    Drawing a 1004-pixel mask in a 250-pixel panel: block means keep thin limbs as
    grey (plain subsampling could drop them) and leave matplotlib a sixteenth of
    the pixels to colour and resample, which saves time on every view (figure:
    bench/README.md).
    """
    if factor <= 1:
        return mask, 1
    height, width = mask.shape
    rows, cols = -(-height // factor), -(-width // factor)
    padded = np.zeros((rows * factor, cols * factor), dtype=np.uint8)
    padded[:height, :width] = mask
    sums = padded.reshape(rows, factor, cols, factor).sum(axis=(1, 3), dtype=np.uint32)
    return ((sums + factor * factor // 2) // (factor * factor)).astype(np.uint8), factor


def _silhouette_panels(figure: Figure, boxes: list[_Box], take: Take, masks: dict[int, np.ndarray],
                       hull: FrameHull) -> dict[int, Axes]:
    from matplotlib.colors import LinearSegmentedColormap

    colormap = LinearSegmentedColormap.from_list(
        'silhouette', [_rgb(BACKGROUND_RGB), _rgb(PERSON_RGB)])
    axes = {}
    for box, view in zip(boxes, take.views):
        ax = figure.add_axes(box.rect())
        w, h = take.image_size(view)
        shown, factor = _area_mean(masks[view], max(1, int(min(w / box.w, h / box.h))))
        rows, cols = shown.shape
        ax.imshow(shown, cmap=colormap, vmin=0, vmax=255, interpolation='antialiased',
                  extent=(-0.5, cols * factor - 0.5, rows * factor - 0.5, -0.5), aspect='auto')
        outline = hull.outlines.get(view)
        if outline is not None and outline.any():
            offset = (hull.step - 1) // 2
            xs = offset + hull.step * np.arange(outline.shape[1])
            ys = offset + hull.step * np.arange(outline.shape[0])
            ax.contour(xs, ys, outline.astype(np.uint8), levels=[0.5], colors=HULL_COLOR,
                       linewidths=1.4)
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_xticks([])
        ax.set_yticks([])
        iou = hull.iou.get(view)
        if iou is None:
            text, colour = f'cam{view:02d}   no hull', WARN_COLOR
        else:
            text, colour = f'cam{view:02d}   IoU {iou:.2f}', (WARN_COLOR if iou < IOU_WARN
                                                             else 'black')
        ax.set_title(text, fontsize=11, color=colour, pad=4)
        axes[view] = ax
    return axes


def _frustum_edges(cam: PinholeCamera, depth: float) -> np.ndarray:
    """(4, 3) world points (file unit) of the image corners at ``depth`` along the optical axis.

    The corners are the corner pixels' outer edges, clockwise from top-left.
    """
    pixels = np.array([[-0.5, -0.5, 1.0], [cam.width - 0.5, -0.5, 1.0],
                       [cam.width - 0.5, cam.height - 0.5, 1.0], [-0.5, cam.height - 0.5, 1.0]])
    rays = np.linalg.solve(cam.K, pixels.T).T * depth  # optical frame, z = depth
    rotation, translation = cam.M[:3, :3], cam.M[:3, 3]
    return np.linalg.solve(rotation, (rays - translation).T).T


def _footprint(ax: Axes, points: np.ndarray, **style) -> None:
    """The convex hull of 2-D points as a filled polygon (a scatter if degenerate)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        polygon = points[ConvexHull(points).vertices]
    except (QhullError, ValueError):  # fewer than 3 points, or all on a line
        ax.scatter(points[:, 0], points[:, 1], s=2, color=style.get('facecolor'))
        return
    ax.fill(polygon[:, 0], polygon[:, 1], **style)


@dataclass(frozen=True)
class _Rig:
    """The rig in metres in the ROS world.

    It holds the (V, 3) camera centres, optical-axis tips, (V, 4, 3) frustum corners, the
    (M, 3) mesh and the (N, 3) hull's surface voxels.
    """

    views: list[int]
    centres: np.ndarray
    tips: np.ndarray
    corners: np.ndarray
    mesh: np.ndarray
    voxels: np.ndarray

    @classmethod
    def of(cls, take: Take, hull: FrameHull) -> _Rig:
        world = take.world
        cams = take_cameras(take)
        views = list(take.views)
        stored = np.stack([cams[v].centre for v in views])
        focus, _ = common_view_centre([cams[v] for v in views])
        # Axes and frusta reach a third of the way to where the cameras look.
        depth = 0.35 * float(np.median(np.linalg.norm(stored - focus, axis=1)))
        return cls(
            views=views, centres=world.points(stored),
            tips=world.points(np.stack([cams[v].centre + depth * cams[v].axis
                                        for v in views])),
            corners=np.stack([world.points(_frustum_edges(cams[v], depth)) for v in views]),
            mesh=world.points(take.mesh.vertices),
            voxels=(world.points(hull.hull.grid.centres(hull.hull.surface()))
                    if hull.hull is not None else np.zeros((0, 3))))

    def extent(self, axis: int) -> tuple[float, float]:
        """(low, high) along a world axis of everything drawn, with a margin, metres."""
        values = np.concatenate([self.centres[:, axis], self.tips[:, axis],
                                 self.corners[:, :, axis].ravel(), self.mesh[:, axis], [0.0]])
        low, high = float(values.min()), float(values.max())
        margin = 0.06 * (high - low) + 0.25
        return low - margin, high + margin


def _rig_views(up_axis: str) -> tuple[tuple[int, int, int], tuple[str, str], tuple[bool, bool]]:
    """The axes, titles and vertical directions of the plan and side views for ``up_axis``.

    They are (horizontal axis, plan's vertical axis, side's vertical axis), the titles of
    plan and side, and whether their vertical axes point down the page.
    """
    if up_axis == 'z_up':
        return (0, 1, 2), ('rig from above (looking down -z)', 'rig from the side (from -y)'), \
            (False, False)
    # y up: seen from above with x to the right, z points down the page.
    return (0, 2, 1), ('rig from above (looking down -y)', 'rig from the side (from +z)'), \
        (True, False)


# Room in a rig block for the y tick labels (left) and the x tick labels (bottom).
_RIG_LEFT, _RIG_BOTTOM = 52, 40


def _rig_scale(rig: _Rig, up_axis: str, width: float, height: float) -> float:
    """Pixels per metre that fit plan over elevation in ``width`` x ``height`` pixels."""
    (a, b, c), _, _ = _rig_views(up_axis)
    spans = [high - low for low, high in (rig.extent(axis) for axis in (a, b, c))]
    return min((width - _RIG_LEFT) / spans[0],
               (height - 2 * TITLE_H - _RIG_BOTTOM - GAP) / (spans[1] + spans[2]))


def _rig_width(rig: _Rig, up_axis: str, scale: float) -> float:
    """The block width the rig needs at ``scale``, pixels."""
    (a, _, _), _, _ = _rig_views(up_axis)
    low, high = rig.extent(a)
    return _RIG_LEFT + scale * (high - low)


def _rig_panels(figure: Figure, area: _Box, rig: _Rig, take: Take, hull: FrameHull) -> float:
    """Draw plan over elevation at one scale, sharing the horizontal axis, in ``area``.

    It returns the lowest pixel row used.
    """
    (a, b, c), titles, flips = _rig_views(take.world.up_axis)
    names = 'xyz'
    ranges = [rig.extent(axis) for axis in (a, b, c)]
    scale = _rig_scale(rig, take.world.up_axis, area.w, area.h)
    x = area.x + _RIG_LEFT
    width = scale * (ranges[0][1] - ranges[0][0])
    plan = _Box(x, area.y + TITLE_H, width, scale * (ranges[1][1] - ranges[1][0]))
    side = _Box(x, plan.y + plan.h + GAP + TITLE_H, width, scale * (ranges[2][1] - ranges[2][0]))
    plan_ax = figure.add_axes(plan.rect())
    side_ax = figure.add_axes(side.rect(), sharex=plan_ax)
    for ax, vertical, (low, high), title, flip in ((plan_ax, b, ranges[1], titles[0], flips[0]),
                                                   (side_ax, c, ranges[2], titles[1], flips[1])):
        _footprint(ax, rig.mesh[:, [a, vertical]], facecolor=MESH_COLOR, edgecolor='#5f6b78',
                   linewidth=0.8, alpha=0.85, zorder=2)
        if len(rig.voxels):
            _footprint(ax, rig.voxels[:, [a, vertical]], facecolor='none',
                       edgecolor=HULL_COLOR, linewidth=1.2, zorder=3)
        for k, view in enumerate(rig.views):
            apex = rig.centres[k]
            for corner in rig.corners[k]:
                ax.plot([apex[a], corner[a]], [apex[vertical], corner[vertical]],
                        color=CAMERA_COLOR, linewidth=0.5, alpha=0.45, zorder=1)
            ax.annotate('', xy=(rig.tips[k, a], rig.tips[k, vertical]),
                        xytext=(apex[a], apex[vertical]), zorder=4,
                        arrowprops=dict(arrowstyle='-|>', color=CAMERA_COLOR, linewidth=1.4,
                                        mutation_scale=10))
            ax.plot(apex[a], apex[vertical], 'o', color=CAMERA_COLOR, markersize=4, zorder=5)
            # Alternating above and below: side by side cameras keep their labels apart.
            ax.annotate(f'cam{view:02d}', (apex[a], apex[vertical]), textcoords='offset points',
                        xytext=(4, 3 if k % 2 == 0 or ax is plan_ax else -10), fontsize=8,
                        color=CAMERA_COLOR, zorder=6)
        for axis, end in ((a, (WORLD_AXIS_M, 0.0)), (vertical, (0.0, WORLD_AXIS_M))):
            colour = AXIS_COLORS[names[axis]]
            ax.annotate('', xy=end, xytext=(0.0, 0.0), zorder=7,
                        arrowprops=dict(arrowstyle='-|>', color=colour, linewidth=1.6,
                                        mutation_scale=10))
            ax.annotate(names[axis], end, textcoords='offset points', xytext=(2, 2), zorder=7,
                        fontsize=9, color=colour, fontweight='bold')
        ax.set_xlim(*ranges[0])
        ax.set_ylim((high, low) if flip else (low, high))
        ax.set_aspect('equal', adjustable='box')
        ax.set_ylabel(f'{names[vertical]} (m)', fontsize=9, labelpad=1)
        ax.tick_params(labelsize=8)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.set_title(title, fontsize=11, pad=4)
    plan_ax.tick_params(labelbottom=False)
    side_ax.set_xlabel(f'{names[a]} (m)', fontsize=9, labelpad=1)
    return side.y + side.h + _RIG_BOTTOM


def _imu_panels(figure: Figure, area: _Box, take: Take, frame: int) -> None:
    sensors = take.sensors
    count = len(sensors.names)
    if count == 0:
        return
    # As the Imu messages carry them: in the ROS world (see WorldConvention).
    quaternions = take.world.quaternions_wxyz(sensors.quaternions[:take.num_frames])
    cols = min(count, 6)
    rows = math.ceil(count / cols)
    left, bottom, width, height = area.rect()
    grid = figure.add_gridspec(rows, cols, left=left, right=left + width, bottom=bottom,
                               top=bottom + height, wspace=0.08, hspace=0.6)
    frames = np.arange(take.num_frames)
    first = None
    for k, (name, label) in enumerate(zip(sensors.names, sensors.body_parts)):
        ax = figure.add_subplot(grid[k // cols, k % cols], sharey=first)
        first = first or ax
        for c, component in enumerate('wxyz'):
            ax.plot(frames, quaternions[:, k, c], color=AXIS_COLORS[component], linewidth=1.0,
                    label=component)
            ax.plot(frame, quaternions[frame, k, c], 'o', color=AXIS_COLORS[component],
                    markersize=3.5)
        ax.axvline(frame, color='#555555', linewidth=0.9, linestyle='--')
        ax.set_xlim(0, max(take.num_frames - 1, 1))
        ax.set_ylim(-1.08, 1.08)
        ax.set_title(f'{name}  ({label})' if label and label != name else name, fontsize=10,
                     pad=3)
        ax.set_xlabel('frame', fontsize=8, labelpad=1)
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.4, alpha=0.5)
        if k % cols:
            ax.tick_params(labelleft=False)
        else:
            ax.set_ylabel('quaternion', fontsize=8)
        if k == 0:
            ax.legend(loc='lower left', ncol=4, fontsize=7, handlelength=1.2,
                      columnspacing=0.8, framealpha=0.8)


def _facts(take: Take, frame: int, hull: FrameHull) -> list[tuple[str, str]]:
    width, height = take.image_size()
    views = ' '.join(f'{v:02d}' for v in take.views)
    facts = [
        ('take', take.take_id),
        ('frame', f'{frame} ({frame / take.fps:.3f} s)'),
        ('frames', f'{take.num_frames} ({take.num_frames / take.fps:.2f} s)'),
        ('fps', f'{take.fps:g}'),
        ('views', f'{views} ({width}x{height})'),
        ('sensors', f'{len(take.sensors.names)}'),
        ('orientations', take.orientation_variant),
        ('up axis', take.world.up_axis),
        ('length unit', take.length_unit.reason),
        ('mesh', f'{take.mesh.num_vertices} vertices, '
                 f'{take.mesh.height() * take.length_unit.scale:.2f} m tall'),
    ]
    if hull.hull is not None:
        mean = hull.mean_iou
        facts.append(('hull', f'{hull.hull.count} voxels of {100 * hull.voxel_size_m:g} cm, '
                              f'mean IoU {"-" if mean is None else format(mean, ".2f")}'))
    else:
        facts.append(('hull', hull.problem or 'none'))
    facts.append(('warnings', str(len(take.warnings))))
    return facts


def _text_panel(figure: Figure, area: _Box, take: Take, frame: int, hull: FrameHull) -> float:
    """The facts and the key, top-aligned in ``area``; returns their height, pixels."""
    ax = figure.add_axes(area.rect())
    ax.set_axis_off()
    key = 13
    lines = []
    for name, value in _facts(take, frame, hull):
        wrapped = textwrap.wrap(value, 40 - key) or ['']
        lines.append(f'{name:<{key}}{wrapped[0]}')
        lines += [' ' * key + more for more in wrapped[1:]]
    shown = take.warnings[:4]
    for warning in shown:
        lines += textwrap.wrap(f'! {warning}', 40, subsequent_indent='  ', max_lines=3)
    if len(take.warnings) > len(shown):
        lines.append(f'  ... {len(take.warnings) - len(shown)} more (see info)')
    up = take.world.up_axis.replace('_', '-')
    lines += ['', 'silhouettes: light = person; orange', f'outline: the visual hull of frame '
              f'{frame}', f'reprojected; IoU in red below {IOU_WARN:g}', '',
              'rig: grey = rest-pose mesh, orange', f'outline = the hull of frame {frame};',
              'arrows: optical axes; thin lines:', 'frustum edges; x y z: world axes', '',
              'rig and IMUs: metres and (w, x, y, z)', f'as published, in the {up} world']
    ax.text(0.0, 1.0, '\n'.join(lines), family='monospace', fontsize=FACTS_FONT, va='top',
            ha='left', transform=ax.transAxes, linespacing=FACTS_LINE_SPACING)
    return len(lines) * FACTS_FONT * FACTS_LINE_SPACING * DPI / 72


def render_preview(take: Take, frame: int | None = None, *,
                   voxel_size_m: float = DEFAULT_VOXEL_SIZE_M,
                   progress: Progress | None = None) -> Preview:
    """Draw one frame of a take (see the module's description).

    Args:
        take: the take.
        frame: the frame to draw (None: :func:`middle_frame`).
        voxel_size_m: the hull's fine voxel edge, metres.
        progress: called with each name of :data:`STEPS` but ``write`` as it is done.

    Raises:
        OptionError: ``frame`` is not one of the take's frames.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    began = time.perf_counter()
    frame = middle_frame(take.num_frames) if frame is None else check_frame(frame,
                                                                            take.num_frames)
    done = progress or (lambda step: None)
    masks = {view: take.mask(view, frame) for view in take.views}
    done('masks')
    hull = frame_hull(take, frame, masks, voxel_size_m=voxel_size_m)
    done('hull')

    width, height = FIGURE_SIZE
    figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor='white')
    canvas = FigureCanvasAgg(figure)
    figure.suptitle(f'{take.take_id}   frame {frame} of 0..{take.num_frames - 1}   '
                    f'({frame / take.fps:.3f} s at {take.fps:g} fps)', fontsize=14, y=0.985)
    image_w, image_h = take.image_size()
    boxes = _silhouette_boxes(len(take.views), image_w / image_h)
    axes = _silhouette_panels(figure, boxes, take, masks, hull)
    done('silhouettes')
    # The rig at the largest scale that fits; what the three blocks leave of the
    # width is shared out between them.
    rig = _Rig.of(take, hull)
    used = max(box.x + box.w for box in boxes)
    room = width - MARGIN - FACTS_W - used - 2 * GAP
    rig_w = min(room, _rig_width(rig, take.world.up_axis,
                                 _rig_scale(rig, take.world.up_axis, room, TOP_H)))
    slack = (room - rig_w) / 2
    rig_x = used + GAP + slack
    facts_x = rig_x + rig_w + GAP + slack
    rig_bottom = _rig_panels(figure, _Box(rig_x, TOP_Y, rig_w, TOP_H), rig, take, hull)
    done('rig')
    facts_h = _text_panel(figure, _Box(facts_x, TOP_Y + TITLE_H, FACTS_W, TOP_H - TITLE_H),
                          take, frame, hull)
    # The IMUs get what the top band leaves.
    imu_y = IMU_ROOM + max(max(box.y + box.h for box in boxes), rig_bottom,
                           TOP_Y + TITLE_H + facts_h)
    _imu_panels(figure, _Box(60, imu_y, width - 60 - MARGIN, IMU_BOTTOM - imu_y), take, frame)
    up = take.world.up_axis.replace('_', '-')
    figure.text(60 / width, 1 - (imu_y - 38) / height,
                f'IMU orientations over the take: (w, x, y, z) as published, in the {up} '
                f'world ({take.orientation_variant} variant); dashed: frame {frame}',
                fontsize=11)
    done('imu')

    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    panels = {}
    for view, ax in axes.items():
        w, h = take.image_size(view)
        (x0, y0), (x1, y1) = ax.transData.transform([(-0.5, -0.5), (w - 0.5, h - 0.5)])
        panels[view] = PanelBox(view=view, left=float(x0), top=float(rgba.shape[0] - y0),
                                right=float(x1), bottom=float(rgba.shape[0] - y1), width=w,
                                height=h)
    image = np.ascontiguousarray(rgba[:, :, :3])
    done('render')
    return Preview(image=image, panels=panels, hull=hull, frame=frame,
                   seconds=time.perf_counter() - began)


def save_png(image: np.ndarray, path: Path | str, metadata: dict[str, str] | None = None) -> None:
    """Write (H, W, 3) uint8 RGB pixels as a PNG, with ``metadata`` as its text chunks.

    The file is a PNG whatever the file name's suffix; matplotlib writes RGBA, opaque.
    """
    from matplotlib.image import imsave

    imsave(path, image, format='png', dpi=DPI, metadata=metadata)


def write_preview(take: Take, out: Path | str, frame: int | None = None, *,
                  voxel_size_m: float = DEFAULT_VOXEL_SIZE_M,
                  progress: Progress | None = None) -> Preview:
    """Draw a take's preview and write it to ``out`` as a PNG, atomically.

    The output is checked first (it may not be a file of the take; its directory
    must exist), written as ``OUT.partial`` and renamed, so a failure never leaves a
    half-written file.

    Raises:
        OptionError: a bad ``frame``.
        OutputError: a refused or failed output, naming the path.
    """
    out = Path(out)
    frame = middle_frame(take.num_frames) if frame is None else check_frame(frame,
                                                                            take.num_frames)
    with atomic_output(out, take.inputs) as partial:
        preview = render_preview(take, frame, voxel_size_m=voxel_size_m, progress=progress)
        save_png(preview.image, partial, {'Title': f'{take.take_id} frame {preview.frame}',
                                          'Software': 'mpi08_ros preview'})
    if progress is not None:
        progress('write')
    return preview
