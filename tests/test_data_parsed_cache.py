"""The parsed-recording cache (``lgpjax.data.parsed_cache``) behind ``load_recording``.

Small recordings written by the project's writer and by hand in the real download's layout
(``test_data_loader``); every test points ``LGPJAX_CACHE`` at its own directory.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from test_data_loader import _write_real_style, offsets, small_arrays  # tests/ is on sys.path under pytest

from lgpjax.data import loader, parsed_cache
from lgpjax.data.errors import DataError
from lgpjax.data.loader import load_dataset, load_recording
from lgpjax.data.synth.writer import write_recording, write_scene_xml


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LGPJAX_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(parsed_cache.ENV, raising=False)
    monkeypatch.setitem(parsed_cache._state, "unwritable", set())


@pytest.fixture
def written(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    write_scene_xml(data)
    arrays = small_arrays()
    write_recording(data, "p1_1", arrays, offsets())
    return data, arrays


def direct(directory, name="p1_1"):
    """The recording read from the HDF5 files, the cache off."""
    old = os.environ.get(parsed_cache.ENV)
    os.environ[parsed_cache.ENV] = "0"
    try:
        return load_recording(directory, name)
    finally:
        if old is None:
            del os.environ[parsed_cache.ENV]
        else:
            os.environ[parsed_cache.ENV] = old


def assert_same(a, b):
    """Field by field: arrays equal in value, dtype, shape and layout; everything else ==."""
    assert [f.name for f in dataclasses.fields(a)] == [f.name for f in dataclasses.fields(b)]
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "objects":
            assert list(x) == list(y)
            for body in x:
                assert_array(x[body], y[body])
        elif field.name == "segments":
            assert x.dtype == y.dtype
            for part in ("start", "end"):
                np.testing.assert_array_equal(x[part], y[part])
            assert x["label"].tolist() == y["label"].tolist()
            assert all(type(v) is str for v in y["label"])
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert_array(x, y)
        else:
            assert type(x) is type(y) and x == y, field.name


def assert_array(x, y):
    assert isinstance(x, np.ndarray) and isinstance(y, np.ndarray)
    np.testing.assert_array_equal(x, y)
    assert x.dtype == y.dtype and x.shape == y.shape
    assert y.flags.c_contiguous and y.flags.writeable


class Counter:
    """Wraps a loader function and counts its calls."""

    def __init__(self, monkeypatch, module, name):
        self.calls = 0
        real = getattr(module, name)

        def counted(*args, **kwargs):
            self.calls += 1
            return real(*args, **kwargs)

        monkeypatch.setattr(module, name, counted)


def forbid_hdf5(monkeypatch):
    """Make every HDF5 read fail loudly (the cached load must not need one)."""
    def fail(*args, **kwargs):
        raise AssertionError("HDF5 read on a cached load")

    monkeypatch.setattr(loader, "_open_h5", fail)
    monkeypatch.setattr(loader, "_float_array", fail)
    monkeypatch.setattr(h5py, "File", fail)


# --- (1) the cached load equals the direct one -----------------------------------------------


def test_cached_load_equals_the_direct_load_field_by_field(written, monkeypatch):
    directory, arrays = written
    reference = direct(directory)
    first = load_recording(directory, "p1_1")  # a miss: read, then stored
    entry = parsed_cache.entry_path(directory, "p1_1")
    assert entry.is_file() and entry.parent == Path(os.environ["LGPJAX_CACHE"]) / "parsed"
    forbid_hdf5(monkeypatch)
    second = load_recording(directory, "p1_1")  # a hit
    assert_same(reference, first)
    assert_same(reference, second)
    np.testing.assert_array_equal(second.human, arrays.human)
    second.human[0, 0] = 99.0  # a fresh array, not the cache's
    assert load_recording(directory, "p1_1").human[0, 0] == arrays.human[0, 0]


@pytest.mark.parametrize("gaze", [True, False])
def test_a_user_directory_in_the_real_layout_loads_the_same(tmp_path, monkeypatch, gaze):
    """Permuted columns, no instructions, a double null, gaze with T + 1 rows or none (p3_1)."""
    data = tmp_path / "mogaze"
    data.mkdir()
    name = "p2_1" if gaze else "p3_1"
    _write_real_style(data, name=name, gaze=gaze, columns=list(loader.fmt.HUMAN_COLUMNS[::-1]))
    reference = direct(data, name)
    first = dict(load_dataset(data))[name]
    forbid_hdf5(monkeypatch)
    second = dict(load_dataset(data))[name]
    assert_same(reference, first)
    assert_same(reference, second)
    assert (second.gaze is None) is (not gaze) and second.tasks is None


def test_the_directory_is_the_one_given(written, tmp_path, monkeypatch):
    directory, _ = written
    reference = direct(directory)
    load_recording(directory, "p1_1")
    link = tmp_path / "link"
    link.symlink_to(directory, target_is_directory=True)
    forbid_hdf5(monkeypatch)
    rec = load_recording(link, "p1_1")  # the same directory, resolved: the same entry
    assert rec.extra["directory"] == str(link)
    assert rec.extra == {**reference.extra, "directory": str(link)} and list(rec.extra) == list(reference.extra)


# --- (2) the second load reads no HDF5; the hashes of settled files are reused ----------------


def test_second_load_opens_no_hdf5_file(written, monkeypatch):
    directory, _ = written
    opened = Counter(monkeypatch, loader, "_open_h5")
    load_recording(directory, "p1_1")
    assert opened.calls == 4  # human, objects, segments, gaze
    forbid_hdf5(monkeypatch)
    assert load_recording(directory, "p1_1").n_frames == 240


def test_hashes_are_reused_only_for_settled_unchanged_files(written, monkeypatch):
    directory, arrays = written
    hashed = Counter(monkeypatch, parsed_cache, "file_sha256")
    load_recording(directory, "p1_1")
    load_recording(directory, "p1_1")
    before = hashed.calls
    load_recording(directory, "p1_1")
    assert hashed.calls > before  # files written just now are rehashed every time (racy)
    with monkeypatch.context() as m:
        m.setattr(parsed_cache, "SETTLED_SECONDS", -1.0)  # as if written long ago
        load_recording(directory, "p1_1")  # stores settled hashes
        before = hashed.calls
        forbid_hdf5(m)
        load_recording(directory, "p1_1")
        assert hashed.calls == before  # only stat() of each file
    changed = small_arrays()
    changed.human[:, 7] += 0.5
    write_recording(directory, "p1_1", changed, offsets())  # new inode, size or ctime
    np.testing.assert_array_equal(load_recording(directory, "p1_1").human, changed.human)


# --- (3) a changed source is a miss -----------------------------------------------------------


def test_a_rewritten_source_file_is_a_miss_and_gives_the_new_content(written, monkeypatch):
    directory, arrays = written
    load_recording(directory, "p1_1")
    changed = small_arrays()
    changed.human[:, 9] += 1.0
    changed.objects["jug"][:, 2] += 0.25
    write_recording(directory, "p1_1", changed, offsets())
    opened = Counter(monkeypatch, loader, "_open_h5")
    rec = load_recording(directory, "p1_1")
    assert opened.calls == 4
    np.testing.assert_array_equal(rec.human, changed.human)
    np.testing.assert_array_equal(rec.objects["jug"], changed.objects["jug"])
    assert_same(direct(directory), rec)
    # the same size, one byte of the instructions changed in place
    path = directory / "p1_1_instructions.json"
    doc = json.loads(path.read_text())
    doc["stretches"][0]["task"] = "set_table_2"
    path.write_text(json.dumps(doc))
    assert load_recording(directory, "p1_1").tasks[0]["task"] == "set_table_2"
    (directory / "p1_1_gaze_data.hdf5").unlink()  # an optional file removed
    assert load_recording(directory, "p1_1").gaze is None


def test_a_loader_change_or_a_format_bump_is_a_miss(written, monkeypatch):
    directory, _ = written
    load_recording(directory, "p1_1")
    opened = Counter(monkeypatch, loader, "_open_h5")
    monkeypatch.setitem(parsed_cache._state, "code", "another loader")
    load_recording(directory, "p1_1")
    assert opened.calls == 4
    monkeypatch.setattr(parsed_cache, "FORMAT_VERSION", parsed_cache.FORMAT_VERSION + 1)
    load_recording(directory, "p1_1")
    assert opened.calls == 8
    load_recording(directory, "p1_1")
    assert opened.calls == 8


# --- (4) a damaged entry falls back to the HDF5 files -----------------------------------------


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "flip", "directory"])
def test_a_damaged_cache_entry_is_a_miss_and_is_rewritten(written, monkeypatch, damage):
    directory, _ = written
    reference = direct(directory)
    load_recording(directory, "p1_1")
    entry = parsed_cache.entry_path(directory, "p1_1")
    data = bytearray(entry.read_bytes())
    if damage == "truncate":
        entry.write_bytes(bytes(data[: len(data) // 2]))
    elif damage == "garbage":
        entry.write_bytes(os.urandom(len(data)))
    elif damage == "empty":
        entry.write_bytes(b"")
    elif damage == "flip":  # inside the human array: only the zip CRC can tell
        data[len(data) // 3] ^= 0x10
        entry.write_bytes(bytes(data))
    else:
        entry.unlink()
        entry.mkdir()
    opened = Counter(monkeypatch, loader, "_open_h5")
    rec = load_recording(directory, "p1_1")
    assert opened.calls == 4
    assert_same(reference, rec)
    if damage != "directory":  # rewritten: the next load is a hit
        forbid_hdf5(monkeypatch)
        assert_same(reference, load_recording(directory, "p1_1"))


def test_an_unwritable_cache_location_warns_once_and_loads(written, tmp_path, monkeypatch, capsys):
    directory, _ = written
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    monkeypatch.setenv("LGPJAX_CACHE", str(blocker))
    reference = direct(directory)
    assert_same(reference, load_recording(directory, "p1_1"))
    assert_same(reference, load_recording(directory, "p1_1"))
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lgpjax: warning: parsed-data cache off: cannot write"), lines


# --- (5) the off switch -----------------------------------------------------------------------


def test_the_environment_variable_turns_the_cache_off(written, monkeypatch):
    directory, _ = written
    monkeypatch.setenv(parsed_cache.ENV, "0")
    load_recording(directory, "p1_1")
    assert not parsed_cache.parsed_cache_dir().exists()
    monkeypatch.delenv(parsed_cache.ENV)
    load_recording(directory, "p1_1")  # stored
    for value in ("0", "false", "OFF", "no"):
        monkeypatch.setenv(parsed_cache.ENV, value)
        opened = Counter(monkeypatch, loader, "_open_h5")
        load_recording(directory, "p1_1")
        assert opened.calls == 4, value


# --- (6) a corrupt source still raises the loader's error -------------------------------------


def test_a_corrupt_source_raises_the_same_error_despite_an_entry(written):
    directory, arrays = written
    load_recording(directory, "p1_1")  # an entry for the good content
    (directory / "p1_1_object_data.hdf5").write_bytes(b"\x89HDF garbage " * 100)
    with pytest.raises(DataError) as cached:
        load_recording(directory, "p1_1")
    with pytest.raises(DataError) as uncached:
        direct(directory)
    assert str(cached.value) == str(uncached.value)
    assert "p1_1_object_data.hdf5" in str(cached.value) and "not a readable HDF5 file" in str(cached.value)
    write_recording(directory, "p1_1", arrays, offsets())
    load_recording(directory, "p1_1")
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:  # valid HDF5, invalid content
        h5["data"][17, 9] = np.nan
    with pytest.raises(DataError, match="non-finite"):
        load_recording(directory, "p1_1")
    write_recording(directory, "p1_1", arrays, offsets())
    load_recording(directory, "p1_1")
    (directory / "p1_1_segmentations.hdf5").unlink()
    with pytest.raises(DataError, match="p1_1_segmentations.hdf5.*not found"):
        load_recording(directory, "p1_1")


def test_a_file_changed_while_it_is_read_is_not_stored(written, monkeypatch):
    directory, _ = written
    real = loader._read_recording
    path = directory / "p1_1_instructions.json"

    def read_while_someone_writes(*args):
        doc = json.loads(path.read_text())
        doc["stretches"][0]["task"] = "clear_table_1"
        path.write_text(json.dumps(doc))
        return real(*args)

    monkeypatch.setattr(loader, "_read_recording", read_while_someone_writes)
    assert load_recording(directory, "p1_1").tasks[0]["task"] == "clear_table_1"
    assert not parsed_cache.entry_path(directory, "p1_1").exists()  # its key would be the old content's
    monkeypatch.setattr(loader, "_read_recording", real)
    assert load_recording(directory, "p1_1").tasks[0]["task"] == "clear_table_1"
    assert parsed_cache.entry_path(directory, "p1_1").exists()
