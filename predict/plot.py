"""Top view of a long-term prediction: predicted pelvis paths against the recorded one (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

from lgpjax.data.plot import draw_room, frame_room
from lgpjax.data.records import Recording
from lgpjax.data.segments import TaskSegment
from lgpjax.data.timelines import pelvis_xy, sample_frames
from lgpjax.geometry.scene import Scene


def plot_prediction(recording: Recording, segment: TaskSegment, scene: Scene, predictions: list, out: str | Path) -> Path:
    """Write a PNG: furniture (footprints, area circles), chairs, the recorded pelvis path of the segment
    (black) and each prediction's pelvis path (one colour per seed, a dot at every grasp / release)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 7.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_room(ax, scene, circles=("area",))
    actual = pelvis_xy(recording, sample_frames(segment.start, segment.end))
    ax.plot(actual[:, 0], actual[:, 1], color="k", linewidth=2.0, label=f"recorded ({len(actual) / 10:.0f} s)")
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    for i, p in enumerate(predictions):
        color = cmap(i % 10)
        ax.plot(p.positions[:, 0], p.positions[:, 1], color=color, linewidth=1.3, alpha=0.9,
                label=f"predicted, seed {p.seed} ({len(p.positions) / 10:.0f} s{'' if p.solved else ', unsolved'})")
        for c in p.carries:
            ax.plot(*p.positions[c.start], "o", color=color, markersize=5)
            ax.plot(*p.positions[c.end], "s", color=color, markersize=5)
    ax.plot(*actual[0], marker="^", color="k", markersize=10)
    frame_room(ax, scene, legend_size=7)
    ax.set_title(f"{recording.name} frames {segment.start}-{segment.end} ({segment.task}): pelvis paths\n"
                 "grasp o, release []")
    import io

    from lgpjax.fileio import atomic_write_bytes

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return atomic_write_bytes(Path(out), buffer.getvalue())
