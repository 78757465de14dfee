"""The shipped predictor configs load strictly and the default file is the built-in default."""

from __future__ import annotations

import pytest

from lgpjax.config import load_config
from lgpjax.errors import ConfigError
from lgpjax.paths import configs_dir
from predict.config import PredictConfig, WindowConfig


def test_default_yaml_is_the_builtin_default_and_gpu_yaml_loads():
    assert load_config(configs_dir() / "predict" / "default.yaml", PredictConfig) == PredictConfig()
    gpu = load_config(configs_dir() / "predict" / "gpu.yaml", PredictConfig)
    assert gpu.model.hidden > PredictConfig().model.hidden and gpu.name == "gpu"


def test_bad_settings_name_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("windows:\n  rate_hz: 7.0\n")
    with pytest.raises(ConfigError, match="rate_hz must divide 120 Hz"):
        load_config(bad, PredictConfig)
    with pytest.raises(ConfigError, match="train_chunks must be > 0"):
        WindowConfig(train_chunks=0)
