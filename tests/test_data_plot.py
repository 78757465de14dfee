"""Top-view plot of a synthesised recording: a PNG is written; bad ranges are errors."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.synth.motion import synthesize_recording
from lgpjax.data.plot import carried_stretches, plot_recording
from lgpjax.data.records import Recording

sys.path.insert(0, str(Path(__file__).parent))
from test_data_motion import _plan  # noqa: E402


@pytest.fixture(scope="module")
def recording() -> Recording:
    plan = _plan()
    arrays = synthesize_recording(plan)
    seg = np.array([(s, e, lab) for s, e, lab in arrays.segments],
                   dtype=[("start", "<i8"), ("end", "<i8"), ("label", "U32")])
    return Recording(name=plan.name, human=arrays.human, human_columns=fmt.HUMAN_COLUMNS,
                     fixed_offsets=plan.body.offsets, startframe=0, objects=arrays.objects,
                     segments=seg, gaze=arrays.gaze, tasks=arrays.tasks)


def test_plot_writes_png(recording, tmp_path):
    out = tmp_path / "sub" / "p9_1.png"
    plot_recording(recording, out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    t = recording.tasks[0]
    plot_recording(recording, tmp_path / "task.png", (t["start"], t["end"]))
    assert (tmp_path / "task.png").stat().st_size > 20_000


def test_carried_stretches_clip_to_the_range(recording):
    all_ = carried_stretches(recording, (0, recording.n_frames))
    assert [lab for _, _, lab in all_] == ["cup_red", "plate_red", "jug", "cup_red"]
    s, e, _ = all_[1]
    part = carried_stretches(recording, (s + 10, recording.n_frames))
    assert part[0] == (s + 10, e, "plate_red")


def test_plot_rejects_bad_frames_and_columns(recording, tmp_path):
    with pytest.raises(DataError, match="frames"):
        plot_recording(recording, tmp_path / "x.png", (10, 5))
    with pytest.raises(DataError, match="frames"):
        plot_recording(recording, tmp_path / "x.png", (0, recording.n_frames + 1))
    bad = Recording(name="p9_1", human=recording.human, human_columns=("a",) * 66, fixed_offsets={},
                    startframe=0, objects=recording.objects, segments=recording.segments)
    with pytest.raises(DataError, match="baseTransX"):
        plot_recording(bad, tmp_path / "x.png")
