"""The MoGaze loader and the 10 Hz timelines on small files written with h5py.

Files are written two ways: by ``lgpjax.data.synth.writer`` (round trip) and by hand with plain
h5py calls laid out like the real download (byte-string attributes, arbitrary dataset
words, permuted columns, segment rows sharing a frame, a double ``null``), so the loader is
checked against the format, not against the writer alone.
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.loader import list_recordings, load_dataset, load_recording, read_scene
from lgpjax.data.records import RecordingArrays
from lgpjax.data.timelines import (
    carried_label, human_at_timeline, human_carry_timeline, object_location_timeline,
    object_positions, pelvis_xy, resample, sample_frames,
)
from lgpjax.data.synth.writer import SCENE_IDS, write_recording, write_scene_xml
from lgpjax.geometry.scene import reference_scene

T = 240


def offsets() -> dict[str, float]:
    return {k: 0.01 * (i + 1) for i, k in enumerate(fmt.FIXED_KEYS)}


def small_arrays(n: int = T) -> RecordingArrays:
    """A 2 s recording: the human walks along x, cup_red is carried during frames 60..119."""
    rng = np.random.default_rng(0)
    human = rng.normal(0.0, 0.1, size=(n, 66))
    human[:, 0] = np.linspace(-1.0, 1.0, n)  # baseTransX
    human[:, 1] = 0.0
    human[:, 2] = 0.8
    human[:, 5] = 0.0  # baseRotZ
    objects = {}
    for k, body in enumerate(fmt.BODIES):
        traj = np.zeros((n, 7))
        traj[:, :3] = (k, -k, 0.1 * k)  # distinct per body, so a wrong id mapping shows
        traj[:, 6] = 1.0
        objects[body] = traj
    objects["cup_red"][60:120, 0] = np.linspace(0.0, 2.0, 60)
    objects["cup_red"][120:, 0] = 2.0
    gaze = np.column_stack([np.zeros((n, 2)), rng.normal(size=(n, 3)), np.ones(n)])
    segments = [(0, 60, "null"), (60, 120, "cup_red"), (120, n, "null")]
    tasks = [{"task": "set_table_1", "start": 0, "end": n}]
    return RecordingArrays(human=human, objects=objects, segments=segments, gaze=gaze, tasks=tasks)


@pytest.fixture
def written(tmp_path):
    write_scene_xml(tmp_path)
    arrays = small_arrays()
    write_recording(tmp_path, "p1_1", arrays, offsets())
    return tmp_path, arrays


# --- round trip and format ------------------------------------------------------------------


def test_round_trip_keeps_every_array_and_maps_bodies_by_id(written):
    directory, arrays = written
    rec = load_recording(directory, "p1_1")
    np.testing.assert_array_equal(rec.human, arrays.human)
    assert rec.human.dtype == np.float64 and rec.human_columns == fmt.HUMAN_COLUMNS
    assert rec.fixed_offsets == pytest.approx(offsets())
    assert set(rec.objects) == set(fmt.BODIES)
    for body in fmt.BODIES:
        np.testing.assert_array_equal(rec.objects[body], arrays.objects[body])
    # inclusive ends in the file: (0, 59), (60, 119), (120, 239)
    assert rec.segments["start"].tolist() == [0, 60, 120]
    assert rec.segments["end"].tolist() == [59, 119, 239]
    assert list(rec.segments["label"]) == ["null", "cup_red", "null"]
    np.testing.assert_array_equal(rec.gaze, arrays.gaze)
    assert rec.gaze_calibration.shape == (4,)
    assert rec.tasks == [{"task": "set_table_1", "start": 0, "end": 239}]


def test_written_files_follow_the_mogaze_layout(written):
    directory, _ = written
    with h5py.File(directory / "p1_1_human_data.hdf5", "r") as h5:
        d = h5["data"]
        assert d.shape == (T, 66) and d.dtype == np.float64
        assert [x.decode() for x in d.attrs["description"]] == list(fmt.HUMAN_COLUMNS)
        assert isinstance(d.attrs["description"][0], bytes)
        assert int(d.attrs["startframe"]) == 0
        assert [x.decode() for x in d.attrs["keys_fixed"]] == list(fmt.FIXED_KEYS)
        assert d.attrs["values_fixed"].dtype == np.float64
    with h5py.File(directory / "p1_1_object_data.hdf5", "r") as h5:
        keys = list(h5["bodies"].keys())
        assert sorted(int(k.split()[1]) for k in keys) == sorted(SCENE_IDS.values())
        assert all(h5["bodies"][k].dtype == np.float64 and h5["bodies"][k].shape == (T, 7) for k in keys)
    with h5py.File(directory / "p1_1_segmentations.hdf5", "r") as h5:
        assert h5["segments"].dtype == fmt.SEGMENT_DTYPE
    with h5py.File(directory / "p1_1_gaze_data.hdf5", "r") as h5:
        assert h5["gaze"].shape == (T, fmt.GAZE_COLUMNS) and h5["gaze"].attrs["calibration"].shape == (4,)
    scene = read_scene(directory / "scene.xml")
    assert {b.name: b.id for b in scene.values()} == SCENE_IDS
    assert all(b.color is not None and b.meshfile for b in scene.values())


def _write_real_style(directory, name="p2_1", n=T, *, gaze=True, columns=None, word="rigidbody"):
    """A recording written with plain h5py the way the real download is laid out."""
    ids = {body: 100 + 7 * k for k, body in enumerate(reversed(fmt.BODIES))}
    root = ['<?xml version="1.0"?>', "<scene>", "<camera/>"]
    for body, i in ids.items():
        root.append(f'<body id="{i}" name="{body}"><meshfile src="m/{body}.obj"/><color>1 0.5 0.5 0.5</color></body>')
    root.append("</scene>")
    (directory / "scene.xml").write_text("\n".join(root))
    arrays = small_arrays(n)
    columns = list(fmt.HUMAN_COLUMNS) if columns is None else columns
    perm = [fmt.HUMAN_COLUMNS.index(c) for c in columns]
    with h5py.File(directory / f"{name}_human_data.hdf5", "w") as h5:
        d = h5.create_dataset("data", data=arrays.human[:, perm])
        d.attrs["description"] = [c.encode() for c in columns]
        d.attrs["startframe"] = 0
        d.attrs["keys_fixed"] = [k.encode() for k in offsets()]
        d.attrs["values_fixed"] = list(offsets().values())
    with h5py.File(directory / f"{name}_object_data.hdf5", "w") as h5:
        for body, i in ids.items():
            h5.create_dataset(f"bodies/{word} {i}", data=arrays.objects[body])
    seg = np.array([(0, 59, b"null"), (59, 80, b"null"), (80, 119, b"cup_red"), (120, n - 1, b"null")],
                   dtype=fmt.SEGMENT_DTYPE)
    with h5py.File(directory / f"{name}_segmentations.hdf5", "w") as h5:
        h5.create_dataset("segments", data=seg, maxshape=(None,), chunks=True)
    if gaze:
        with h5py.File(directory / f"{name}_gaze_data.hdf5", "w") as h5:
            g = h5.create_dataset("gaze", data=np.vstack([arrays.gaze, arrays.gaze[-1:]]))  # T + 1 rows
            g.attrs["calibration"] = [0.0, 0.0, 0.0, 1.0]
    return arrays, ids


def test_real_style_files_load_unchanged(tmp_path):
    cols = list(fmt.HUMAN_COLUMNS[::-1])  # permuted description
    arrays, ids = _write_real_style(tmp_path, columns=cols)
    rec = load_recording(tmp_path, "p2_1")
    np.testing.assert_array_equal(rec.human, arrays.human)  # back in HUMAN_COLUMNS order
    for body in fmt.BODIES:
        np.testing.assert_array_equal(rec.objects[body], arrays.objects[body])
    assert list(rec.segments["label"]) == ["null", "null", "cup_red", "null"]  # double null kept
    assert rec.gaze.shape == (T + 1, 6)  # one more gaze row than frames, as in p1_1
    assert rec.tasks is None
    assert rec.extra["scene_ids"] == ids


def test_missing_gaze_is_tolerated(tmp_path):
    _write_real_style(tmp_path, name="p3_1", gaze=False)
    rec = load_recording(tmp_path, "p3_1")
    assert rec.gaze is None and rec.gaze_calibration is None


def test_list_recordings_in_numeric_order_and_lazy_dataset(tmp_path):
    write_scene_xml(tmp_path)
    for name in ("p10_1", "p1_2", "p1_1", "p2_1"):
        write_recording(tmp_path, name, small_arrays(), offsets())
    (tmp_path / "notes_human_data.hdf5").write_bytes(b"")  # not a recording name
    assert list_recordings(tmp_path) == ["p1_1", "p1_2", "p2_1", "p10_1"]
    ds = load_dataset(tmp_path)
    assert list(ds) == ["p1_1", "p1_2", "p2_1", "p10_1"] and len(ds) == 4
    assert ds["p1_2"] is ds["p1_2"]
    with pytest.raises(KeyError):
        ds["p9_9"]


# --- errors: each names the file and the dataset --------------------------------------------


def _expect(directory, *needles, name="p1_1"):
    with pytest.raises(DataError) as info:
        load_recording(directory, name)
    message = str(info.value)
    for needle in needles:
        assert needle in message, message
    return message


def test_missing_files(written):
    directory, _ = written
    (directory / "p1_1_segmentations.hdf5").unlink()
    _expect(directory, "p1_1_segmentations.hdf5", "not found")
    (directory / "scene.xml").unlink()
    _expect(directory, "scene.xml", "not found")
    with pytest.raises(DataError, match="p7_7_human_data.hdf5"):
        write_scene_xml(directory)
        load_recording(directory, "p7_7")
    with pytest.raises(DataError, match="not found"):
        load_recording(directory / "nowhere", "p1_1")


def test_corrupt_hdf5(written):
    directory, _ = written
    (directory / "p1_1_object_data.hdf5").write_bytes(b"\x89HDF garbage " * 100)
    _expect(directory, "p1_1_object_data.hdf5", "not a readable HDF5 file")


def test_missing_dataset_and_group(written):
    directory, arrays = written
    with h5py.File(directory / "p1_1_human_data.hdf5", "w") as h5:
        h5.create_dataset("motion", data=arrays.human)
    _expect(directory, "p1_1_human_data.hdf5", "dataset 'data'", "missing")
    write_recording(directory, "p1_1", arrays, offsets())
    with h5py.File(directory / "p1_1_object_data.hdf5", "w") as h5:
        h5.create_dataset("objects", data=np.zeros(3))
    _expect(directory, "p1_1_object_data.hdf5", "'bodies'")


@pytest.mark.parametrize("shape", [(T, 65), (T,), (T, 66, 1)])
def test_wrong_human_shape(written, shape):
    directory, _ = written
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        attrs = dict(h5["data"].attrs)
        del h5["data"]
        d = h5.create_dataset("data", data=np.zeros(shape))
        for k, v in attrs.items():
            d.attrs[k] = v
    _expect(directory, "p1_1_human_data.hdf5", "dataset 'data'", str(shape))


def test_wrong_object_shape(written):
    directory, _ = written
    key = f"bodies/body {SCENE_IDS['jug']}"
    with h5py.File(directory / "p1_1_object_data.hdf5", "a") as h5:
        del h5[key]
        h5.create_dataset(key, data=np.zeros((T, 3)))
    _expect(directory, "p1_1_object_data.hdf5", key, "(240, 3)")


def test_unknown_body_id_and_unknown_body_name(written):
    directory, arrays = written
    with h5py.File(directory / "p1_1_object_data.hdf5", "a") as h5:
        h5.create_dataset("bodies/body 99", data=arrays.objects["jug"])
    _expect(directory, "bodies/body 99", "body id 99 is not in", "scene.xml")
    write_recording(directory, "p1_1", arrays, offsets())
    xml = (directory / "scene.xml").read_text().replace('name="bowl"', 'name="teapot"')
    (directory / "scene.xml").write_text(xml)
    _expect(directory, "teapot", f"bodies/body {SCENE_IDS['bowl']}")


def test_missing_body(written):
    directory, _ = written
    with h5py.File(directory / "p1_1_object_data.hdf5", "a") as h5:
        del h5[f"bodies/body {SCENE_IDS['goggles']}"]
    _expect(directory, "p1_1_object_data.hdf5", "goggles")


def test_non_finite_values(written):
    directory, arrays = written
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        h5["data"][17, 9] = np.nan
    _expect(directory, "p1_1_human_data.hdf5", "non-finite", "frame 17", "torsoRotX")
    write_recording(directory, "p1_1", arrays, offsets())
    key = f"bodies/body {SCENE_IDS['plate_red']}"
    with h5py.File(directory / "p1_1_object_data.hdf5", "a") as h5:
        h5[key][3, 1] = np.inf
    _expect(directory, key, "non-finite", "frame 3")


def test_bad_description_and_fixed_offsets(written):
    directory, arrays = written
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        desc = list(h5["data"].attrs["description"])
        desc[4] = b"tailRotZ"
        h5["data"].attrs["description"] = desc
    _expect(directory, "p1_1_human_data.hdf5", "tailRotZ")
    write_recording(directory, "p1_1", arrays, offsets())
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        h5["data"].attrs["values_fixed"] = list(h5["data"].attrs["values_fixed"])[:-1]
    _expect(directory, "keys_fixed", "37 names", "36 values")
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        del h5["data"].attrs["values_fixed"]
    _expect(directory, "'keys_fixed' without 'values_fixed'")
    write_recording(directory, "p1_1", arrays, offsets())
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        values = np.array(h5["data"].attrs["values_fixed"])
        values[3] = np.nan
        h5["data"].attrs["values_fixed"] = values
    _expect(directory, "values_fixed", "not finite", fmt.FIXED_KEYS[3])


def test_keys_fixed_may_name_any_subset_of_the_prismatic_joints(written):
    """As humoro reads them: dict(zip(keys, values)); unknown names ignored, missing ones from the template."""
    from lgpjax.data.human_model import TEMPLATE_OFFSETS

    directory, _ = written
    given = {"pelvisTransZ": 0.074, "lKneeTransZ": -0.383, "rKneeTransZ": -0.381, "headTransY": -0.018}
    ignored = {"pelvisTransX": 3.5e-11, "tailTransZ": 1.0}  # real files list non-prismatic axes too
    keys = list(given) + list(ignored) + ["lKneeTransZ"]  # a repeated name: the last value wins
    values = list(given.values()) + list(ignored.values()) + [-0.39]
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        h5["data"].attrs["keys_fixed"] = np.array([k.encode() for k in keys])
        h5["data"].attrs["values_fixed"] = np.array(values)
    rec = load_recording(directory, "p1_1")
    assert set(rec.fixed_offsets) == set(fmt.FIXED_KEYS)
    expected = {**TEMPLATE_OFFSETS, **given, "lKneeTransZ": -0.39}
    assert rec.fixed_offsets == pytest.approx(expected)
    assert rec.extra["ignored_fixed_keys"] == sorted(ignored)
    assert set(rec.extra["template_fixed_keys"]) == set(fmt.FIXED_KEYS) - set(given)
    # the template is a plausible body (the mean body of 1.75 m), not zeros
    assert TEMPLATE_OFFSETS["rKneeTransZ"] == pytest.approx(-0.225 * 1.75)
    assert 0.84 < -(TEMPLATE_OFFSETS["rKneeTransZ"] + TEMPLATE_OFFSETS["rAnkleTransZ"]
                    + TEMPLATE_OFFSETS["rToeTransZ"]) < 0.88
    # no keys_fixed / values_fixed at all: humoro uses {}, every joint takes the template value
    with h5py.File(directory / "p1_1_human_data.hdf5", "a") as h5:
        del h5["data"].attrs["keys_fixed"]
        del h5["data"].attrs["values_fixed"]
    rec = load_recording(directory, "p1_1")
    assert rec.fixed_offsets == pytest.approx(TEMPLATE_OFFSETS)
    assert len(rec.extra["template_fixed_keys"]) == len(fmt.FIXED_KEYS)


def test_damaged_headers_never_escape_as_h5py_errors(written):
    """Seeded byte flips in the metadata of every file: the loader loads or raises DataError, nothing else."""
    import random

    directory, _ = written
    rng = random.Random(0)
    outcomes = {"ok": 0, "DataError": 0}
    for kind in ("human_data", "object_data", "segmentations", "gaze_data"):
        path = directory / f"p1_1_{kind}.hdf5"
        original = path.read_bytes()
        for _ in range(40):
            data = bytearray(original)
            for _ in range(rng.randint(1, 3)):
                k = rng.randrange(min(len(data), 4096))
                data[k] ^= 1 << rng.randrange(8)
            path.write_bytes(bytes(data))
            try:
                load_recording(directory, "p1_1")
                outcomes["ok"] += 1
            except DataError as error:
                outcomes["DataError"] += 1
                assert f"p1_1_{kind}.hdf5" in str(error) or "p1_1_" in str(error)
        path.write_bytes(original)
    assert outcomes["DataError"] > 20  # the flips did damage the files


def test_dataset_claiming_huge_sizes_is_refused_before_reading(written):
    directory, arrays = written
    with h5py.File(directory / "p1_1_gaze_data.hdf5", "w") as h5:
        h5.create_dataset("gaze", shape=(10**12, 6), dtype="f8", chunks=(1024, 6))  # 48 TB claimed, nothing stored
    _expect(directory, "p1_1_gaze_data.hdf5", "claims shape", "damaged header")


def test_labels_that_are_not_utf8(written):
    directory, _ = written
    rows = np.array([(0, 59, b"nu\xffll"), (60, 119, b"cup_red"), (120, 239, b"null")], dtype=fmt.SEGMENT_DTYPE)
    with h5py.File(directory / "p1_1_segmentations.hdf5", "w") as h5:
        h5.create_dataset("segments", data=rows)
    _expect(directory, "p1_1_segmentations.hdf5", "row 0", "not UTF-8")


def test_task_labels_in_the_segmentation_file(written):
    """A download carrying its own task labels: used when there is no instructions file."""
    directory, _ = written
    (directory / "p1_1_instructions.json").unlink()
    assert load_recording(directory, "p1_1").tasks is None
    tasks = np.array([(0, 119, b"set_table_1"), (120, 239, b"clear_table_1")], dtype=fmt.SEGMENT_DTYPE)
    with h5py.File(directory / "p1_1_segmentations.hdf5", "a") as h5:
        h5.create_dataset("tasks", data=tasks)
    rec = load_recording(directory, "p1_1")
    assert rec.tasks == [{"task": "set_table_1", "start": 0, "end": 119},
                         {"task": "clear_table_1", "start": 120, "end": 239}]
    assert rec.extra["tasks_source"] == "labels"
    with h5py.File(directory / "p1_1_segmentations.hdf5", "a") as h5:
        del h5["tasks"]
        h5.create_dataset("tasks", data=np.array([(0, 239, b"dance")], dtype=fmt.SEGMENT_DTYPE))
    _expect(directory, "dataset 'tasks'", "dance", "set_table_1")


def test_bad_segmentations(written):
    directory, _ = written
    rows = np.array([(0, 59, b"null"), (60, 119, b"spoon"), (120, 239, b"null")], dtype=fmt.SEGMENT_DTYPE)
    with h5py.File(directory / "p1_1_segmentations.hdf5", "w") as h5:
        h5.create_dataset("segments", data=rows)
    _expect(directory, "p1_1_segmentations.hdf5", "dataset 'segments'", "spoon")
    rows = np.array([(0, 59, b"null"), (40, 119, b"jug")], dtype=fmt.SEGMENT_DTYPE)
    with h5py.File(directory / "p1_1_segmentations.hdf5", "w") as h5:
        h5.create_dataset("segments", data=rows)
    _expect(directory, "row 1", "before the previous row ends")
    with h5py.File(directory / "p1_1_segmentations.hdf5", "w") as h5:
        h5.create_dataset("segments", data=np.zeros((3, 3)))
    _expect(directory, "expected fields start, end, label")


def test_bad_gaze(written):
    directory, _ = written
    with h5py.File(directory / "p1_1_gaze_data.hdf5", "w") as h5:
        h5.create_dataset("gaze", data=np.zeros((T, 3)))
    _expect(directory, "p1_1_gaze_data.hdf5", "dataset 'gaze'", "at least 5 columns")


@pytest.mark.parametrize(
    "text, needle",
    [
        ('{"stretches": [', "invalid JSON at line 1"),
        ('{"stretches": [{"task": "dance", "start": 0, "end": 9}]}', "dance"),
        ('{"stretches": [{"task": "set_table_1", "start": 0, "end": 9999}]}', "stretches[0]"),
        ('{"stretches": [{"task": "set_table_1", "start": 0, "end": 9, "note": 1}]}', "exactly the fields"),
        ('{"stretches": [{"task": "set_table_1", "start": 5, "end": 9}, '
         '{"task": "clear_table_1", "start": 9, "end": 20}]}', "stretches[1]"),
        ('[1, 2]', "'stretches' list"),
    ],
)
def test_bad_instructions(written, text, needle):
    directory, _ = written
    (directory / "p1_1_instructions.json").write_text(text)
    _expect(directory, "p1_1_instructions.json", needle)


def test_bad_scene_xml(written):
    directory, _ = written
    (directory / "scene.xml").write_text("<scene><body id='1' name='table'>")
    _expect(directory, "scene.xml", "not well-formed")
    (directory / "scene.xml").write_text("<scene><body id='x' name='table'/></scene>")
    _expect(directory, "scene.xml", "'x'")


# --- timelines -------------------------------------------------------------------------------


def test_sample_frames_and_resample():
    assert sample_frames(0, 36).tolist() == [0, 12, 24, 36]
    assert sample_frames(5, 40).tolist() == [5, 17, 29]
    x = np.arange(100)[:, None] * np.ones((1, 2))
    np.testing.assert_array_equal(resample(x, 10, 60)[:, 0], [10, 22, 34, 46, 58])
    assert resample(x).shape == (9, 2)


def test_pelvis_path_objects_and_facts_against_direct_geometry(written):
    directory, arrays = written
    rec = load_recording(directory, "p1_1")
    frames = sample_frames(0, T - 1)
    p = pelvis_xy(rec, frames)
    # direct: base (x, y) + pelvis offset (ox, oy) rotated by the base yaw
    ox, oy = offsets().get("pelvisTransX", 0.0), offsets().get("pelvisTransY", 0.0)
    yaw = arrays.human[frames, 5]
    expected = arrays.human[frames, :2] + np.stack(
        [np.cos(yaw) * ox - np.sin(yaw) * oy, np.sin(yaw) * ox + np.cos(yaw) * oy], axis=1)
    np.testing.assert_allclose(p, expected)
    pos = object_positions(rec, ("cup_red", "jug"), frames)
    assert pos.shape == (len(frames), 2, 3)
    np.testing.assert_array_equal(pos[:, 1], arrays.objects["jug"][frames, :3])
    carry = human_carry_timeline(rec, frames)
    expected_carry = [(60 <= f <= 119) for f in frames]
    assert carry["cup_red"].tolist() == expected_carry and not carry["jug"].any()
    assert carried_label(rec)[119] == "cup_red" and carried_label(rec)[120] == ""
    scene = reference_scene()
    at = human_at_timeline(rec, scene, frames)
    for loc in scene.locations:
        brute = [math.dist(q, loc.center) <= loc.area_radius for q in p]
        assert at[loc.name].tolist() == brute
    where = object_location_timeline(rec, scene, ("cup_red",), frames)
    brute = [scene.location_at(arrays.objects["cup_red"][f, :3]) or "" for f in frames]
    assert where["cup_red"].tolist() == brute
