"""YAML configuration: strict keys and types, clear errors, safe loading only."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from lgpjax.cli import main
from lgpjax.config import load_config
from lgpjax.errors import ConfigError
from lgpjax.paths import configs_dir


@dataclass(frozen=True)
class ExampleSettings:
    """A small settings class of the kind every command's config is."""

    max_skeletons: int = 32
    limit: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.max_skeletons < 1:
            raise ConfigError(f"max_skeletons must be >= 1, got {self.max_skeletons}")


@pytest.mark.parametrize("name", sorted(p.name for p in configs_dir().glob("experiment_*.yaml")))
def test_shipped_experiment_configs_load(name):
    from lgpjax.eval.config import ExperimentConfig, load_experiment_config

    assert isinstance(load_experiment_config(configs_dir() / name), ExperimentConfig)


@pytest.mark.parametrize(
    "text, message",
    [
        ("max_skeletons: [1, 2\n", r"bad\.yaml:2:1: malformed YAML"),
        ("max_skeleton: 4\n", r"unknown setting 'max_skeleton'; known: limit, max_skeletons, seed"),
        ("max_skeletons: four\n", r"setting 'max_skeletons' must be <class 'int'>, got 'four'"),
        ("limit: true\n", r"setting 'limit' must be"),
        ("- 1\n- 2\n", r"expected a mapping of settings, got list"),
        ("max_skeletons: 0\n", r"max_skeletons must be >= 1"),
        ("!!python/object/apply:os.system ['echo hi']\n", r"malformed YAML"),
    ],
)
def test_bad_yaml_is_reported_with_the_file(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(path, ExampleSettings)


def test_cli_reports_a_bad_config_in_one_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("limits: 3\n")
    assert main(["eval", "--config", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown setting 'limits'" in err[0] and "bad.yaml" in err[0]


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "none.yaml", ExampleSettings)
