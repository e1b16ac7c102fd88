"""One picture of an evaluation, in ``preview``'s style.

Each sensor's error over the frames, failure runs shaded, and the mean silhouette IoU over
the views (matplotlib's Agg canvas: no display, no pyplot).
"""

from __future__ import annotations

from pathlib import Path

from mpi08_ros.outputs import atomic_output
from mpi08_ros.scoring.evaluation import Evaluation

#: The PNG's size in pixels (width, height) and its resolution.
FIGURE_SIZE = (1600, 900)
DPI = 100
FAILURE_COLOR = '#d62728'
IOU_COLOR = '#ff6a13'


def draw(evaluation: Evaluation):
    """The figure (matplotlib Figure on an Agg canvas) of an evaluation."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sensors = evaluation.sensor_scores()
    frames_iou, mean_iou = evaluation.mean_ious()
    rows = len(sensors) + (1 if len(frames_iou) else 0)
    # constrained: each axes' title gets its room instead of overlapping the one above
    figure = Figure(figsize=(FIGURE_SIZE[0] / DPI, FIGURE_SIZE[1] / DPI), dpi=DPI,
                    layout='constrained')
    FigureCanvasAgg(figure)
    truth = evaluation.truth
    report = evaluation.report()
    figure.suptitle(f'{report["take"]}: a tracker against MPI08 (align {evaluation.align}, '
                    f'failure above {evaluation.failure_deg:g} degrees, frames '
                    f'{truth.first_frame}..{truth.last_frame})', fontsize=13)
    axes = figure.subplots(max(rows, 1), 1, sharex=True, squeeze=False)[:, 0]
    for ax, score in zip(axes, sensors):
        ax.plot(score.scored_frames, score.errors_deg, color='#1f77b4', lw=1.2)
        for first, last in score.failures:
            ax.axvspan(first - 0.5, last + 0.5, color=FAILURE_COLOR, alpha=0.2, lw=0)
        ax.axhline(evaluation.failure_deg, color=FAILURE_COLOR, lw=0.8, ls='--')
        mean = '-' if score.mean_deg is None else f'{score.mean_deg:.2f}'
        ax.set_ylabel(f'{score.name}\n(deg)', fontsize=9)
        ax.set_title(f'{score.name} ({score.frame_id}): mean {mean} deg, {score.frames} '
                     f'frames, {score.missing} missing, {len(score.failures)} failure runs',
                     fontsize=9, loc='left')
        ax.grid(alpha=0.3)
    if len(frames_iou):
        ax = axes[len(sensors)]
        ax.plot(frames_iou, mean_iou, color=IOU_COLOR, lw=1.2, marker='.', ms=4)
        ax.set_ylim(0, 1.02)
        ax.set_ylabel('mean IoU\nover views', fontsize=9)
        ax.set_title('silhouettes: IoU of the tracker\'s body, projected into every view, '
                     'with the silhouette (mean over the views)', fontsize=9, loc='left')
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel('frame')
    axes[-1].set_xlim(truth.first_frame - 0.5, truth.last_frame + 0.5)
    return figure


def write_plot(evaluation: Evaluation, out: Path | str) -> Path:
    """Write the picture to ``out`` (PNG, atomically: nothing is left on failure).

    Raises:
        OutputError: a refused or failed output, naming the path.
    """
    out = Path(out)
    figure = draw(evaluation)
    with atomic_output(out, evaluation.truth.take.inputs) as partial:
        figure.savefig(partial, format='png', metadata={'Software': 'mpi08_ros evaluate'})
    return out


__all__ = ['DPI', 'FIGURE_SIZE', 'draw', 'write_plot']
