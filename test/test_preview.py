"""``preview`` as a user runs it: one PNG of the known size whose silhouette panels
show the masks with the hull's outline; one-line errors; nothing half-written."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from scipy import ndimage

from mpi08_ros import open_take
from mpi08_ros.preview.figure import (
    BACKGROUND_RGB,
    FIGURE_SIZE,
    HULL_COLOR,
    PERSON_RGB,
    STEPS,
    render_preview,
)

from terminal import run_on_a_terminal

# The console script exists only once the package is reinstalled: run the module.
PREVIEW = [sys.executable, '-m', 'mpi08_ros', 'preview']
FRAME = 7


def preview(*args, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    return subprocess.run([*PREVIEW, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


def read_png(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PNG file."""
    pixels = imread(path, format='png')
    assert pixels.dtype == np.float32  # matplotlib decodes PNG to floats in [0, 1]
    return np.round(pixels[..., :3] * 255).astype(np.uint8)


def hex_rgb(colour: str) -> np.ndarray:
    return np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)])


def close_to(pixels: np.ndarray, rgb, tolerance: int = 12) -> np.ndarray:
    """(N,) bool: pixels (N, 3) within ``tolerance`` of a colour in every channel."""
    return np.all(np.abs(pixels.astype(int) - np.asarray(rgb)) <= tolerance, axis=-1)


@pytest.fixture(scope='module')
def written(small_dir, tmp_path_factory):
    """The CLI's preview of frame FRAME of the small take: (result, path)."""
    out = tmp_path_factory.mktemp('preview') / 'preview.png'
    return preview(small_dir, '--frame', FRAME, '-o', out), out


def test_writes_a_png_of_the_known_size(written):
    result, out = written
    assert result.returncode == 0, result.stderr
    # Not a terminal: no progress bar, nothing on stderr (no matplotlib chatter either).
    assert result.stderr == ''
    assert re.fullmatch(rf'wrote {re.escape(str(out))}: demo_walk_01 frame {FRAME}, 4 views, '
                        r'mean IoU 0\.\d\d \([\d.]+ s\)\n', result.stdout), result.stdout
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    width, height = FIGURE_SIZE
    assert read_png(out).shape == (height, width, 3)
    assert not out.with_name(out.name + '.partial').exists()


def test_silhouette_panels_show_the_masks_with_the_hull_outline(written, small_dir):
    result, out = written
    assert result.returncode == 0, result.stderr
    png = read_png(out)
    take = open_take(small_dir)
    drawn = render_preview(take, FRAME)
    # The drawing is deterministic: the panel boxes of this drawing are the file's.
    assert np.array_equal(drawn.image, png)
    assert sorted(drawn.panels) == list(take.views)
    orange = hex_rgb(HULL_COLOR)
    for view in take.views:
        mask = take.mask(view, FRAME) > 0
        box = drawn.panels[view]
        scale = (box.right - box.left) / box.width  # PNG pixels per image pixel
        assert scale > 1.5 and abs((box.bottom - box.top) / box.height - scale) < 1e-6
        # Deep inside the person and far from it, clear of antialiasing and outline.
        inside = ndimage.distance_transform_edt(mask) * scale >= 6
        outside = ndimage.distance_transform_edt(~mask) * scale >= 10
        assert inside.sum() > 20 and outside.sum() > 1000
        for where, colour, share in ((inside, PERSON_RGB, 0.97), (outside, BACKGROUND_RGB, 0.99)):
            rows, cols = np.nonzero(where)
            points = np.array([box.to_png(r, c) for r, c in zip(rows, cols)])
            pixels = png[points[:, 0], points[:, 1]]
            assert close_to(pixels, colour).mean() >= share, (view, colour)
        # The outline is drawn around the person: orange pixels inside the panel, near
        # the silhouette's edge, and enough of them to go round it.
        panel = png[int(box.top):int(box.bottom), int(box.left):int(box.right)]
        outline = close_to(panel, orange, tolerance=40)
        edge_px = (mask ^ ndimage.binary_erosion(mask)).sum() * scale
        assert outline.sum() > 0.5 * edge_px, view
        assert drawn.hull.iou[view] is not None and drawn.hull.iou[view] > 0.5


def test_default_frame_is_the_middle_one(small_dir, tmp_path):
    out = tmp_path / 'middle.png'
    result = preview(small_dir, '-o', out)
    assert result.returncode == 0, result.stderr
    assert ' frame 11, ' in result.stdout  # 24 frames: 0..23


@pytest.mark.parametrize('frame, words', [
    ('24', '--frame: 24 is past the last frame 23'),
    ('-1', '--frame: must be >= 0, got -1'),
])
def test_bad_frame_is_one_line_and_no_file(small_dir, tmp_path, frame, words):
    result = preview(small_dir, '--frame', frame, '-o', tmp_path / 'bad.png')
    assert result.returncode == 1
    assert result.stdout == ''
    assert result.stderr.startswith(f'error: {words}') and result.stderr.count('\n') == 1, \
        result.stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_take_is_one_line_and_no_file(small_dir, copy_take, tmp_path):
    root = copy_take(small_dir)
    (root / 'InputFiles' / 'ProjectionMatrices' / 'proj02.dat').write_text('P\n1 2 3 4\n')
    out_dir = tmp_path / 'out'
    out_dir.mkdir()
    result = preview(root, '-o', out_dir / 'x.png')
    assert result.returncode == 1
    assert result.stderr.startswith('error: ') and 'proj02.dat' in result.stderr
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr
    assert list(out_dir.iterdir()) == []


def test_refuses_to_overwrite_a_take_file(small_dir, copy_take):
    root = copy_take(small_dir)
    mesh = root / 'InputFiles' / 'MeshModel.dat'
    before = mesh.read_bytes()
    result = preview(root, '-o', mesh)
    assert result.returncode == 1
    assert result.stderr.startswith('error: refusing to write') and 'MeshModel.dat' in \
        result.stderr and result.stderr.count('\n') == 1, result.stderr
    assert mesh.read_bytes() == before
    assert not mesh.with_name(mesh.name + '.partial').exists()


def test_missing_output_directory_is_one_line(small_dir, tmp_path):
    result = preview(small_dir, '-o', tmp_path / 'nowhere' / 'x.png')
    assert result.returncode == 1
    assert result.stderr.startswith('error: cannot write') and 'does not exist' in \
        result.stderr and result.stderr.count('\n') == 1, result.stderr


def test_a_take_without_a_hull_still_gets_its_picture(small_dir, tmp_path):
    # Read in metres, the millimetre mesh is 1.7 km tall: the geometry refuses the grid.
    out = tmp_path / 'nohull.png'
    result = preview(small_dir, '--length-unit', 'm', '-o', out)
    assert result.returncode == 0, result.stderr
    assert 'no hull' in result.stdout
    assert read_png(out).shape == (FIGURE_SIZE[1], FIGURE_SIZE[0], 3)


def test_progress_bar_on_a_terminal(small_dir, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    code, text, _ = run_on_a_terminal([*PREVIEW, str(small_dir), '-o', str(tmp_path / 'tty.png')],
                                      env=env)
    assert code == 0
    assert f'{len(STEPS)}/{len(STEPS)}' in text and 'step' in text, text


def test_draws_without_ros_and_without_pyplot(small_dir, tmp_path):
    # No ROS (a tracker without ROS can call it), no pyplot (no global figure state,
    # no display backend chosen for the caller).
    code = ('import sys; from mpi08_ros import open_take; '
            'from mpi08_ros.preview import write_preview; '
            f'write_preview(open_take({str(small_dir)!r}), {str(tmp_path / "p.png")!r}); '
            'print(sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "sensor_msgs", '
            '"std_msgs", "geometry_msgs", "visualization_msgs", "builtin_interfaces")'
            ' or m == "matplotlib.pyplot"))')
    result = subprocess.run([sys.executable, '-W', 'error', '-c', code], capture_output=True,
                            text=True, timeout=120, cwd=Path(__file__).resolve().parent.parent)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'
    assert (tmp_path / 'p.png').exists()
