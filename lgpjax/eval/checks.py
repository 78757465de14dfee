"""Every check of an evaluation's settings that needs no data: run before anything is loaded or generated.

:func:`check_experiment` is the one entry point (``lgpjax eval`` and
:func:`lgpjax.eval.runner.run_experiment` call it first). Types, ranges and finiteness of
single values are checked when the config is built (:mod:`lgpjax.config`, the dataclasses'
``__post_init__``); here are the checks that look further:

* every float setting is finite (repeats the loader's check for a config built in code);
* ``tasks`` is non-empty, without repeats, and names only instructions of the data format
  (:data:`lgpjax.data.format.TASKS`), so a selection that can select nothing is refused
  before the data is read;
* ``domain`` is a readable PDDL domain (parsed here; a file that is not PDDL is named, not quoted);
* ``planner.nlp.devices`` is at most the devices this process sees;
* with ``prediction.enabled``, ``prediction.model_config`` is a valid predictor config.
"""

from __future__ import annotations

from pathlib import Path

from lgpjax.config import check_finite
from lgpjax.errors import ConfigError
from lgpjax.eval.config import ExperimentConfig


def check_tasks(config: ExperimentConfig) -> None:
    """Refuse an empty ``tasks``, a repeated task, or one the data format does not know.

    Raises:
      ConfigError: naming the task and the known ones.
    """
    from lgpjax.data.format import TASKS

    if not config.tasks:
        raise ConfigError("tasks is empty: no segment can be selected; name at least one of "
                          f"{', '.join(TASKS)}")
    unknown = [t for t in config.tasks if t not in TASKS]
    if unknown:
        raise ConfigError(f"tasks: unknown {'task' if len(unknown) == 1 else 'tasks'} "
                          f"{', '.join(repr(t) for t in unknown[:5])} (no segment can be selected); "
                          f"known: {', '.join(TASKS)}")
    if len(set(config.tasks)) != len(config.tasks):
        raise ConfigError(f"tasks names a task twice: {list(config.tasks)}")


def check_experiment(config: ExperimentConfig, *, source: str = "config") -> None:
    """All data-free checks of ``config`` (module docstring); cheap (parses the domain, imports JAX).

    Args:
      config: the settings.
      source: where they came from, for messages (the YAML path or ``"config"``).

    Raises:
      ConfigError: the first problem found, on one line naming the setting.
    """
    check_finite(config, source=source)
    check_tasks(config)
    domain = config.domain_path()
    from lgpjax.errors import LgpjaxError
    from lgpjax.symbolic import load_domain

    try:
        load_domain(domain)
    except LgpjaxError as error:
        raise ConfigError(f"domain: {error}") from None
    if config.planner.nlp.devices is not None:
        from lgpjax.lgp.nlp_calls import device_mesh

        try:
            device_mesh(config.planner.nlp)
        except LgpjaxError as error:
            raise ConfigError(f"planner.nlp.devices: {error}") from None
    if config.prediction.enabled and config.prediction.model_config is not None:
        from predict.config import load_predict_config

        load_predict_config(Path(config.prediction.model_config))


def experiment_inputs(config: ExperimentConfig) -> list[Path]:
    """The files an evaluation reads besides its data directory and config file: the domain and,
    with ``prediction.enabled``, the predictor's config and working directory."""
    inputs = [config.domain_path()]
    if config.prediction.enabled:
        from predict.config import load_predict_config

        path = config.prediction.model_config
        if path is not None:
            inputs.append(Path(path))
        inputs.append(load_predict_config(Path(path) if path else None).resolved_workdir())
    return inputs
