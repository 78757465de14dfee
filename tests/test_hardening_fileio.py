"""lgpjax.fileio: output paths checked before the work, atomic writes that keep the user's permissions."""

from __future__ import annotations

import os
import stat

import pytest

from lgpjax.errors import ConfigError, LgpjaxError
from lgpjax.fileio import (
    MAX_SEED,
    OutputPathError,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    check_output_path,
    check_seed,
    default_file_mode,
)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_output_onto_an_input_is_refused_also_through_links(tmp_path):
    src = tmp_path / "in.jsonl"
    src.write_text("data\n")
    (tmp_path / "sym.jsonl").symlink_to(src)
    os.link(src, tmp_path / "hard.jsonl")
    (tmp_path / "dir_alias").symlink_to(tmp_path)
    for out in (src, tmp_path / "sym.jsonl", tmp_path / "hard.jsonl", tmp_path / "dir_alias" / "in.jsonl",
                tmp_path / "." / "in.jsonl"):
        with pytest.raises(OutputPathError, match="is the input"):
            check_output_path(out, inputs=[src])
    check_output_path(tmp_path / "other.jsonl", inputs=[src, None, tmp_path / "missing"])  # fine
    assert issubclass(OutputPathError, ConfigError) and issubclass(OutputPathError, LgpjaxError)


def test_directory_and_file_kinds(tmp_path):
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(OutputPathError, match="is a directory"):
        check_output_path(tmp_path)
    with pytest.raises(OutputPathError, match="is a file, expected a directory"):
        check_output_path(tmp_path / "a_file", kind="dir")
    with pytest.raises(OutputPathError, match="is a file, not a directory"):
        check_output_path(tmp_path / "a_file" / "below.png")
    with pytest.raises(OutputPathError, match="/proc"):
        check_output_path("/proc/lgpjax/x", kind="dir")
    check_output_path(tmp_path / "new" / "deeper" / "x.png")  # missing parents are created by the writer
    data = tmp_path / "dataset"
    data.mkdir()
    (data / "scene.xml").write_text("<scene/>")
    with pytest.raises(OutputPathError, match="overlaps the input"):
        check_output_path(data, inputs=[data / "scene.xml"], kind="dir")
    with pytest.raises(OutputPathError, match="overlaps the input"):
        check_output_path(tmp_path, inputs=[data / "scene.xml"], kind="dir")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only directory")
def test_unwritable_directory_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputPathError, match="not writable"):
            check_output_path(ro / "x.json")
    finally:
        ro.chmod(0o755)


def test_atomic_write_gives_the_umask_mode_and_keeps_an_existing_mode(tmp_path, umask022):
    new = tmp_path / "new.txt"
    atomic_write_text(new, "hello\n")
    assert new.read_text() == "hello\n" and _mode(new) == 0o644 == default_file_mode()
    old = tmp_path / "old.txt"
    old.write_text("old")
    old.chmod(0o640)
    atomic_write_bytes(old, [b"a", b"b"])
    assert old.read_bytes() == b"ab" and _mode(old) == 0o640
    os.umask(0o077)
    atomic_write_json(old, {"x": 1})
    assert _mode(old) == 0o640 and old.read_text() == '{\n "x": 1\n}\n'
    atomic_write_text(tmp_path / "private.txt", "p")
    assert _mode(tmp_path / "private.txt") == 0o600


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "report.json"
    target.write_text("old")

    def chunks():
        yield b"partial"
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write_bytes(target, chunks())
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
    with pytest.raises(ValueError):
        atomic_write_json(target, {"x": float("nan")})
    assert target.read_text() == "old"
    with pytest.raises(OutputPathError, match="is a directory"):
        atomic_write_text(tmp_path, "x")


def test_a_symlinked_output_is_replaced_not_followed(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("keep")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    atomic_write_text(link, "new")
    assert real.read_text() == "keep" and not link.is_symlink() and link.read_text() == "new"


@pytest.mark.parametrize("seed", [0, 1, 2**32, MAX_SEED])
def test_good_seeds(seed):
    assert check_seed(seed) == seed


@pytest.mark.parametrize("seed", [-1, MAX_SEED + 1, 2**64, 1.5, "3", True, None])
def test_bad_seeds(seed):
    with pytest.raises(ConfigError, match="--seed must be an integer"):
        check_seed(seed)


def test_generate_force_replaces_only_a_generated_dataset(tmp_path, monkeypatch):
    import json

    import lgpjax.data.synth.generator as generator
    from lgpjax.data import cache
    from lgpjax.data.errors import DataError

    def fake_generate(out_dir, seed=0, recordings=None, progress=False, workers=1):
        out_dir.mkdir(parents=True)
        (out_dir / generator.MANIFEST_FILE).write_text(json.dumps({"complete": True, "seed": seed}))
        return generator.DatasetSummary(directory=out_dir, seed=seed)

    monkeypatch.setattr(generator, "generate_dataset", fake_generate)
    download = tmp_path / "mogaze"
    download.mkdir()
    (download / "p1_1_human_data.hdf5").write_bytes(b"real data")
    with pytest.raises(DataError, match="not a dataset this generator wrote"):
        cache.generate_atomically(download, 0, replace=True)
    assert (download / "p1_1_human_data.hdf5").read_bytes() == b"real data"
    generated = tmp_path / "generated"
    cache.generate_atomically(generated, 0)
    cache.generate_atomically(generated, 1, replace=True)  # replaces its own output
    assert json.loads((generated / generator.MANIFEST_FILE).read_text())["seed"] == 1
    with pytest.raises(ConfigError, match="--seed"):
        cache.generate_atomically(tmp_path / "neg", -1)
