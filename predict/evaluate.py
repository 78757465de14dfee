"""Errors of the motion predictions on held-out windows, beside the paper's numbers.

Per window and predicted step ``t`` (canonical frame, so the errors do not depend on where the
person stands):

* joint-angle error: ``mean_j |wrap(q_j - q*_j)|`` over the 60 joint angles, in degrees;
* base-position error: ``||p - p*||`` of the 3-D base translation, in centimetres;
* goal error: ``||g - phi(x_T)||`` of the goal body at the last predicted step, in centimetres.

Reported: the mean over the predicted steps (1 .. n_pred) and the windows, and the error at
0.1 / 0.5 / 1.0 s, for the goal-conditioned network, the same network without goal input, and
the zero-velocity baseline (the last observed pose held), per window kind and over all windows.
"""

from __future__ import annotations

import numpy as np

from predict.config import PredictConfig
from predict.data import Windows
from predict.fk import KINDS
from predict.poses import JOINT_ANGLES, wrap_angle

HORIZONS_S: tuple[float, ...] = (0.1, 0.5, 1.0)
MODELS: tuple[str, ...] = ("goal", "nogoal", "zero_velocity")
MODEL_LABEL = {"goal": "goal-conditioned", "nogoal": "unconditioned", "zero_velocity": "zero-velocity"}
# The paper's prediction errors, goal-conditioned vs unconditioned (units as printed in the paper).
PAPER = {"joint": {"goal": 7.99, "nogoal": 10.14}, "base": {"goal": 3.84, "nogoal": 12.56}}


def step_errors(pred: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(joint_deg [N, T], base_cm [N, T])`` for poses ``[N, T, 66]``."""
    d = wrap_angle(np.asarray(pred, np.float64)[..., JOINT_ANGLES] - np.asarray(target, np.float64)[..., JOINT_ANGLES])
    joint = np.degrees(np.mean(np.abs(d), axis=-1))
    base = 100.0 * np.linalg.norm(np.asarray(pred, np.float64)[..., 0:3] - np.asarray(target, np.float64)[..., 0:3],
                                  axis=-1)
    return joint, base


def summarise(joint: np.ndarray, base: np.ndarray, goal_cm: np.ndarray, rate_hz: float) -> dict:
    """Means over windows and steps, and the per-horizon errors of :data:`HORIZONS_S` (None past the horizon)."""
    T = joint.shape[1]
    at = {}
    for h in HORIZONS_S:
        k = round(h * rate_hz)
        at[f"{h:g}s"] = ({"joint_deg": float(joint[:, k - 1].mean()), "base_cm": float(base[:, k - 1].mean())}
                         if 1 <= k <= T else None)
    return {"joint_deg": float(joint.mean()), "base_cm": float(base.mean()), "goal_cm": float(goal_cm.mean()),
            "at": at, "windows": int(joint.shape[0])}


def evaluate_windows(trainer, trained: dict, test: dict[str, Windows], config: PredictConfig) -> dict:
    """The report of the module docstring. ``trained``: network name -> ``TrainedNetwork``."""
    n_obs = config.windows.observed_steps
    rate = config.windows.rate_hz
    per_kind, pooled = {}, {m: ([], [], []) for m in MODELS}
    fk = trainer.fk
    for kind in KINDS:
        w = test[kind]
        history, target = w.poses[:, : n_obs + 1], w.poses[:, n_obs + 1:]
        preds = {}
        for model, on in (("goal", 1.0), ("nogoal", 0.0)):
            net = trained[f"{kind}_{model}"]
            preds[model] = trainer.predict(net.params, net.stats, history, w.goals[:, 0], on)
        preds["zero_velocity"] = np.repeat(history[:, -1:], target.shape[1], axis=1)
        rows = {}
        body_pos = np.asarray(trainer.body_pos)
        for model, pred in preds.items():
            joint, base = step_errors(pred, target)
            reached = np.zeros((len(w), 3))
            for b in np.unique(w.body):
                sel = w.body == b
                reached[sel] = fk.positions_host(pred[sel, -1], body_pos[b])[:, KINDS.index(kind)]
            goal_cm = 100.0 * np.linalg.norm(reached - w.goals[:, 0], axis=1)
            rows[model] = summarise(joint, base, goal_cm, rate)
            for store, value in zip(pooled[model], (joint, base, goal_cm)):
                store.append(value)
        per_kind[kind] = rows
    overall = {m: summarise(np.concatenate(j), np.concatenate(b), np.concatenate(g), rate)
               for m, (j, b, g) in pooled.items()}
    return {"units": {"joint": "deg (mean absolute error over 60 joint angles)",
                      "base": "cm (3-D base translation)", "goal": "cm (goal body at the last predicted step)"},
            "rate_hz": rate, "predicted_steps": config.windows.predicted_steps,
            "kinds": per_kind, "overall": overall, "paper": PAPER}


def format_report(report: dict) -> str:
    """The comparison table (text)."""
    horizons = [f"{h:g}s" for h in HORIZONS_S]
    head = (f"{'windows':<8} {'model':<17} {'n':>5} {'joint deg':>9} {'base cm':>8} {'goal cm':>8}  "
            + "  ".join(f"{'@' + h + ' j/b':>13}" for h in horizons))
    lines = [head, "-" * len(head)]
    blocks = [(kind, report["kinds"][kind]) for kind in report["kinds"]] + [("all", report["overall"])]
    for kind, rows in blocks:
        for model in MODELS:
            r = rows[model]
            cells = []
            for h in horizons:
                a = r["at"].get(h)
                cells.append(f"{a['joint_deg']:6.2f}/{a['base_cm']:6.2f}" if a else f"{'-':>13}")
            lines.append(f"{kind:<8} {MODEL_LABEL[model]:<17} {r['windows']:>5} {r['joint_deg']:>9.2f} "
                         f"{r['base_cm']:>8.2f} {r['goal_cm']:>8.2f}  " + "  ".join(cells))
    o, p = report["overall"], report["paper"]
    lines.append("")
    lines.append(f"{'':<26}{'this run (all windows)':>24}   {'paper':>14}")
    lines.append(f"{'joint-angle error':<26}{o['goal']['joint_deg']:>10.2f} vs {o['nogoal']['joint_deg']:<10.2f}"
                 f"   {p['joint']['goal']:>5} vs {p['joint']['nogoal']}")
    lines.append(f"{'base-position error':<26}{o['goal']['base_cm']:>10.2f} vs {o['nogoal']['base_cm']:<10.2f}"
                 f"   {p['base']['goal']:>5} vs {p['base']['nogoal']}")
    lines.append("(goal-conditioned vs unconditioned; ours in deg and cm, mean over the predicted "
                 f"{report['predicted_steps'] / report['rate_hz']:g} s; the paper's values as printed, its units are "
                 "not stated beside them)")
    cv = report.get("policy_cross_validation")
    if cv:
        lines.append(f"policy ({cv['task']}, leave one participant out, {cv['runs']} rollouts over {cv['demos']} "
                     f"demonstrations): solves {100 * cv['solved_share']:.1f} %, imitates exactly "
                     f"{100 * cv['exact_share']:.1f} %   (paper: 80 %, 16 %)")
    tr = report.get("policy_selected_segments")
    if tr:
        lines.append(f"policy on the {tr['segments']} selected set-table-2/3 segments ({tr['runs']} rollouts, horizon "
                     f"4 k + {tr['horizon_slack']}): solves {100 * tr['solved_share']:.1f} %, imitates exactly "
                     f"{100 * tr['exact_share']:.1f} %")
    return "\n".join(lines)
