"""``lgpjax predict train`` / ``eval`` as library calls: data pass, policy, networks, reports.

:func:`train_all` reads the dataset once (each recording loaded once, not kept), collecting the
motion windows and the policy demonstrations; runs the leave-one-participant-out evaluation of the
policy, fits the final policy on the demonstrations of the training participants (the test
participants of ``windows.test_participants`` are held out from the policy too, ``policy.json``), and trains the four networks
(``<name>.ckpt``), writing ``train_report.json``. :func:`evaluate_all` cuts the test windows (held-out
participants) and compares goal-conditioned, unconditioned and zero-velocity predictions
(``eval_report.json``, :func:`predict.evaluate.format_report`).

Before any work both check their output files with :func:`lgpjax.fileio.check_output_path`
against every input (the files given in ``inputs``, e.g. the config, and the dataset's files);
:func:`train_all` records what it trains on (``predict.identity``) and refuses to mix two models
in one working directory.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from lgpjax.data.cache import resolve_data_dir
from lgpjax.data.loader import dataset_files, load_dataset
from lgpjax.data.segments import find_segments
from lgpjax.fileio import atomic_write_json, check_output_path, make_output_dir
from predict.config import PredictConfig
from predict.data import WindowCollector
from predict.errors import PredictError
from predict.evaluate import evaluate_windows
from predict.fk import GoalFK
from predict.identity import IDENTITY_FILE, check_model_file, check_training_identity, read_identity, training_identity
from predict.policy import (
    Demonstration,
    evaluate_rollouts,
    fit_policy,
    leave_one_participant_out,
    read_policy_file,
    recording_demonstrations,
    segment_demonstration,
)
from predict.train import NETWORKS, MotionTrainer, load_network, write_json


def _hardware() -> dict:
    import jax

    return {"machine": platform.machine(), "cpus": os.cpu_count(), "jax_backend": jax.default_backend(),
            "devices": [str(d) for d in jax.devices()]}


def check_outputs(outputs: Iterable[Path], inputs: Iterable[str | os.PathLike[str] | None],
                  flag: str = "--workdir") -> None:
    """:func:`lgpjax.fileio.check_output_path` of every file of ``outputs`` against ``inputs``."""
    inputs = list(inputs)
    for path in outputs:
        check_output_path(path, inputs=inputs, flag=flag)


def train_all(config: PredictConfig, *, restart: bool = False, progress: bool = True,
              log: Callable[[str], None] = print, networks: tuple[str, ...] | None = None,
              inputs: Iterable[str | os.PathLike[str] | None] = ()) -> dict:
    """Train the policy and the networks of ``config``; returns (and writes) the training report.

    Args:
      inputs: files the caller read (the config file), besides the dataset: no output may replace one.

    Raises:
      PredictError: unknown ``networks``; ``config.resolved_workdir()`` holds a model of other data or
        settings (:func:`predict.identity.check_training_identity`); a network diverged.
      lgpjax.fileio.OutputPathError: an output file would replace an input or cannot be written.
    """
    t_start = time.perf_counter()
    workdir = config.resolved_workdir()
    wanted = [s for s in NETWORKS if networks is None or s.name in networks]
    if networks is not None and len(wanted) != len(set(networks)):
        raise PredictError(f"unknown networks in {list(networks)}; known: {', '.join(s.name for s in NETWORKS)}")
    inputs = list(inputs)
    outputs = [workdir / name for name in (IDENTITY_FILE, "policy.json", "train_report.json")]
    outputs += [workdir / f"{spec.name}.ckpt" for spec in wanted]
    check_outputs(outputs, inputs)  # before the default dataset may be generated
    directory = resolve_data_dir(config.data_dir, progress=progress)
    check_outputs(outputs, [*inputs, *dataset_files(directory)])
    identity = training_identity(config, directory)
    check_training_identity(workdir, identity, restart=restart, all_networks=len(wanted) == len(NETWORKS))
    make_output_dir(workdir)
    atomic_write_json(workdir / IDENTITY_FILE, identity)
    dataset = load_dataset(directory, keep=False)
    fk = GoalFK.create()
    collector = WindowCollector(tuple(dataset), config.windows, fk, seed=config.train.seed, splits=("train",))
    demos: list[Demonstration] = []
    selected: list[Demonstration] = []
    names = list(dataset)
    iterator = names
    if progress:
        from tqdm import tqdm

        iterator = tqdm(names, desc="reading recordings", unit="rec")
    for name in iterator:
        recording = dataset[name]
        collector.add(recording)
        demos.extend(recording_demonstrations(recording, config.policy.task))
        selected.extend(segment_demonstration(recording, s) for s in find_segments(recording))
    windows = collector.finish()
    t_data = time.perf_counter() - t_start
    log(f"data: {directory}: {len(names)} recordings, training windows "
        + ", ".join(f"{k} {len(w)}" for k, w in windows.train.items())
        + f" (test participants held out: {', '.join(sorted({n.split('_')[0] for n in collector.test_recs}))}); "
        f"{len(demos)} {config.policy.task} demonstrations; {t_data:.1f} s")

    t0 = time.perf_counter()
    cv = leave_one_participant_out(demos, config.policy)
    held_out = {n.split("_")[0] for n in collector.test_recs}
    train_demos = [d for d in demos if d.participant not in held_out]
    policy = fit_policy(train_demos, config.policy)
    transfer = None
    if selected:
        rng = np.random.default_rng(config.policy.seed + 1)
        counts = evaluate_rollouts(policy, selected, 10, rng, config.rollout.policy_horizon_slack)
        transfer = {"segments": len(selected), **counts, "horizon_slack": config.rollout.policy_horizon_slack,
                    "solved_share": counts["solved"] / counts["runs"], "exact_share": counts["exact"] / counts["runs"]}
    write_json(workdir / "policy.json", {"policy": policy.to_json(), "cross_validation": cv,
                                         "fitted_on_participants": sorted({d.participant for d in train_demos}),
                                         "selected_segments": transfer, "config": config.to_json()["policy"],
                                         "identity": identity["id"]})
    t_policy = time.perf_counter() - t0
    log(f"policy ({config.policy.task}, leave one participant out, {cv['runs']} rollouts): solves "
        f"{100 * cv['solved_share']:.1f} %, imitates exactly {100 * cv['exact_share']:.1f} % "
        f"(paper: 80 %, 16 %); {t_policy:.1f} s")
    if transfer:
        log(f"policy on the {transfer['segments']} selected set-table segments (10 rollouts each, horizon 4 k + "
            f"{transfer['horizon_slack']}): solves {100 * transfer['solved_share']:.1f} %, "
            f"imitates exactly {100 * transfer['exact_share']:.1f} %")

    trainer = MotionTrainer(config, fk, windows.body_pos)
    results = {}
    for spec in wanted:
        t_net = time.perf_counter()
        net = trainer.fit(spec, windows.train[spec.kind], workdir, restart=restart, progress=progress, log=log,
                          identity=identity["id"])
        results[spec.name] = {"steps": net.step, "seconds": round(time.perf_counter() - t_net, 2),
                              "first": net.history[0] if net.history else None,
                              "last": net.history[-1] if net.history else None}
        last = net.history[-1] if net.history else {}
        log(f"{spec.name}: {net.step} steps, loss {last.get('loss', float('nan')):.4g} (base {last.get('base', 0):.3g} m^2, "
            f"rotation {last.get('rotation', 0):.3g}, goal {last.get('goal', 0):.3g} m^2); "
            f"{results[spec.name]['seconds']:.1f} s")
    report = {
        "data_dir": str(directory), "workdir": str(workdir), "config": config.to_json(),
        "identity": identity["id"], "data_fingerprint": identity["data"]["fingerprint"],
        "windows": {k: len(w) for k, w in windows.train.items()}, "demonstrations": len(demos),
        "policy_cross_validation": cv, "policy_selected_segments": transfer, "networks": results,
        "seconds": {"data": round(t_data, 2), "policy": round(t_policy, 2),
                    "total": round(time.perf_counter() - t_start, 2)},
        "hardware": _hardware(),
    }
    write_json(workdir / "train_report.json", report)
    return report


def evaluate_all(config: PredictConfig, *, progress: bool = True, log: Callable[[str], None] = print,
                 inputs: Iterable[str | os.PathLike[str] | None] = ()) -> dict:
    """Errors of every trained network and the zero-velocity baseline on the held-out participants.

    Args:
      inputs: files the caller read (the config file), besides the dataset and the model.
    """
    workdir = config.resolved_workdir()
    out = workdir / "eval_report.json"
    inputs = list(inputs)
    check_outputs([out], inputs)
    policy_path = workdir / "policy.json"
    policy_doc = None
    if policy_path.exists():
        _, policy_doc = read_policy_file(policy_path)
        check_model_file(policy_path, policy_doc.get("identity"), read_identity(workdir))
    trained = {spec.name: load_network(config, spec, workdir) for spec in NETWORKS}
    directory = resolve_data_dir(config.data_dir, progress=progress)
    check_outputs([out], [*inputs, *dataset_files(directory)])
    dataset = load_dataset(directory, keep=False)
    fk = GoalFK.create()
    collector = WindowCollector(tuple(dataset), config.windows, fk, seed=config.train.seed + 1, splits=("test",))
    for name in collector.test_recs:
        collector.add(dataset[name])
    windows = collector.finish()
    trainer = MotionTrainer(config, fk, windows.body_pos)
    report = evaluate_windows(trainer, trained, windows.test, config)
    report["data_dir"] = str(directory)
    report["test_recordings"] = list(collector.test_recs)
    identity = read_identity(workdir)
    report["identity"] = identity["id"] if identity is not None else None
    if policy_doc is not None:
        report["policy_cross_validation"] = policy_doc.get("cross_validation")
        report["policy_selected_segments"] = policy_doc.get("selected_segments")
    write_json(out, report)
    return report
