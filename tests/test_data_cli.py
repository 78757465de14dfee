"""``lgpjax data ...`` end to end on small datasets, and the cache's atomic generation."""

from __future__ import annotations

import json

import pytest

from lgpjax.cli import main
from lgpjax.data import cache
from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.loader import load_recording
from lgpjax.data.segments import find_segments
from lgpjax.data.synth.writer import write_recording, write_scene_xml

from test_data_segments import SPECS, _build  # noqa: E402  (tests/ is on sys.path under pytest)


@pytest.fixture
def dataset(tmp_path):
    d = tmp_path / "mogaze"
    d.mkdir()
    write_scene_xml(d)
    for name in ("p1_1", "p2_1"):
        write_recording(d, name, _build(SPECS), {k: 0.0 for k in fmt.FIXED_KEYS})
    return d


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_segments_json_lists_the_selected_segments(dataset, capsys):
    code, out, _ = _run(capsys, "data", "segments", str(dataset), "--json")
    assert code == 0
    listed = json.loads(out)
    expected = [s.to_json() for n in ("p1_1", "p2_1") for s in find_segments(load_recording(dataset, n))]
    assert listed == expected and len(listed) == 4
    assert set(listed[0]) == {"recording", "start", "end", "task", "objects", "n_carries"}
    code, out, _ = _run(capsys, "data", "segments", "--data-dir", str(dataset), "--all", "--json")
    assert code == 0 and len(json.loads(out)) == 2 * len(SPECS)
    code, out, _ = _run(capsys, "data", "segments", str(dataset))
    assert code == 0 and out.startswith("4 segments") and "set_table_3" in out
    code, out, _ = _run(capsys, "data", "segments", str(dataset), "--prediction", "--json")
    assert code == 0 and json.loads(out) == expected  # fewer than 8 selected: all of them


def test_inspect_reports_each_recording(dataset, capsys):
    code, out, _ = _run(capsys, "data", "inspect", str(dataset), "--json")
    assert code == 0
    doc = json.loads(out)
    assert [r["name"] for r in doc["recordings"]] == ["p1_1", "p2_1"]
    r = doc["recordings"][0]
    rec = load_recording(dataset, "p1_1")
    assert r["frames"] == rec.n_frames and r["human_columns"] == 66
    assert r["bodies"] == sorted(fmt.BODIES) and r["n_segments"] == 2 and r["gaze"] is False
    assert r["carried"] == [obj for _, objs in SPECS for obj in objs]
    code, out, _ = _run(capsys, "data", "inspect", str(dataset))
    assert code == 0 and "p2_1" in out and "carried: plate_red" in out


def test_data_dir_from_the_environment(dataset, capsys, monkeypatch):
    monkeypatch.setenv(cache.DATA_DIR_ENV, str(dataset))
    code, out, _ = _run(capsys, "data", "segments", "--json")
    assert code == 0 and len(json.loads(out)) == 4


def test_bad_input_is_one_line_exit_2(tmp_path, capsys):
    code, _, err = _run(capsys, "data", "segments", str(tmp_path / "missing"))
    assert code == 2 and "missing" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(capsys, "data", "generate", "--out", str(tmp_path / "x"), "--recordings", "p1_1,p9_9")
    assert code == 2 and "p9_9" in err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    code, _, err = _run(capsys, "data", "generate", "--out", str(tmp_path / "full"))
    assert code == 2 and "not empty" in err
    assert (tmp_path / "full" / "keep.txt").exists()


def test_plot_segment_out_of_range(dataset, capsys, tmp_path):
    pytest.importorskip("lgpjax.data.plot")
    code, _, err = _run(capsys, "data", "plot", str(dataset), "--recording", "p1_1", "--segment", "5",
                        "--out", str(tmp_path / "a.png"))
    assert code == 2 and "2 selected segments" in err
    code, _, err = _run(capsys, "data", "plot", str(dataset), "--recording", "p5_5", "--out", str(tmp_path / "a.png"))
    assert code == 2 and "p5_5" in err


def test_plot_writes_an_image(dataset, capsys, tmp_path):
    pytest.importorskip("lgpjax.data.plot")
    out = tmp_path / "seg.png"
    code, _, _ = _run(capsys, "data", "plot", str(dataset), "--recording", "p1_1", "--segment", "1", "--out", str(out))
    assert code == 0 and out.stat().st_size > 1000


def test_interrupted_generation_leaves_nothing_that_looks_complete(tmp_path, monkeypatch):
    import lgpjax.data.synth.generator as generator

    def half_then_fail(out_dir, **kwargs):
        out_dir.mkdir(parents=True)
        (out_dir / "scene.xml").write_text("<scene/>")
        raise KeyboardInterrupt

    monkeypatch.setattr(generator, "generate_dataset", half_then_fail)
    target = tmp_path / "cache" / "mogaze_synth_seed0"
    with pytest.raises(KeyboardInterrupt):
        cache.generate_atomically(target, 0)
    assert not target.exists()
    assert list((tmp_path / "cache").iterdir()) == []  # the partial directory is gone too


def test_default_dataset_is_generated_once_into_the_cache(tmp_path, monkeypatch):
    import lgpjax.data.synth.generator as generator

    calls = []

    def fake_generate(out_dir, seed=0, recordings=None, progress=False, workers=1):
        calls.append(seed)
        out_dir.mkdir(parents=True)
        (out_dir / generator.MANIFEST_FILE).write_text(json.dumps({"complete": True, "seed": seed}))
        return generator.DatasetSummary(directory=out_dir, seed=seed)

    monkeypatch.setattr(generator, "generate_dataset", fake_generate)
    monkeypatch.setenv("LGPJAX_CACHE", str(tmp_path / "c"))
    monkeypatch.delenv(cache.DATA_DIR_ENV, raising=False)
    # a complete dataset of an older generator under the old name is never reused
    stale = tmp_path / "c" / "mogaze_synth_seed3"
    stale.mkdir(parents=True)
    (stale / generator.MANIFEST_FILE).write_text(json.dumps({"complete": True, "seed": 3, "version": 1}))
    first = cache.resolve_data_dir(None, seed=3, progress=False)
    second = cache.resolve_data_dir(None, seed=3, progress=False)
    expected = tmp_path / "c" / f"mogaze_synth_v{generator.GENERATOR_VERSION}_seed3"
    assert first == second == expected != stale and calls == [3]
    (tmp_path / "c" / f"mogaze_synth_v{generator.GENERATOR_VERSION}_seed4").mkdir()
    (tmp_path / "c" / f"mogaze_synth_v{generator.GENERATOR_VERSION}_seed4" / "junk").write_text("x")
    with pytest.raises(DataError, match="not a complete generated dataset"):
        cache.resolve_data_dir(None, seed=4, progress=False)
