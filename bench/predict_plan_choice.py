"""Order accuracy of the hierarchy's plan choice on a validation participant, without the motion networks.

The order a long-term prediction carries the objects in is decided before any network runs: the task
policy draws ``rollout.plan_samples`` plans, :func:`predict.rollout.choose_plan` keeps one and
:func:`predict.rollout.plan_legs` resolves its picks to objects. This script replays exactly that on
the prediction moments of ``predict.baselines`` (every ``--every`` seconds of the given participants'
selected segments), for a grid of choice settings, and scores the object sequence with
``predict.baselines.score``'s order accuracy against the recorded carries (the nearest-object baseline
beside it, scored the same way). Used to choose the rollout settings on a training participant
(``--participants p6``) before the held-out one is looked at; objects right needs the predicted carry
times, so it is measured by ``lgpjax predict baselines --participants p6``.

    python bench/predict_plan_choice.py --participants p1,p2,p3,p4,p5,p6 --out bench/results/predict_plan_choice.json
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from lgpjax.data.cache import resolve_data_dir
    from lgpjax.data.loader import load_dataset
    from lgpjax.data.scene_from_data import scene_from_recording
    from lgpjax.data.segments import find_segments
    from lgpjax.data.timelines import pelvis_xy
    from lgpjax.fileio import atomic_write_text
    from predict.baselines import HORIZONS_S, Prediction, moments, nearest_object, score
    from predict.config import load_predict_config
    from predict.features import build_mdp
    from predict.policy import read_policy_file
    from predict.rollout import ModelBundle, choose_plan, plan_legs, plan_start, segment_job

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--participants", required=True, help="comma-separated participants (p6)")
    ap.add_argument("--config", default=None)
    ap.add_argument("--every", type=float, default=5.0)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--samples", default="16,64")
    ap.add_argument("--discounts", default="0.5,0.25,0.1")
    ap.add_argument("--facing", default="0,0.5,1,2")
    ap.add_argument("--leads", default="0,1")
    ap.add_argument("--first-picks", default="0,4")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)

    config = load_predict_config(args.config)
    policy, _ = read_policy_file(config.resolved_workdir() / "policy.json")
    dataset = load_dataset(resolve_data_dir(config.data_dir))
    wanted = set(args.participants.split(","))
    items = []
    for name in dataset:
        if name.split("_")[0] not in wanted:
            continue
        recording = dataset[name]
        for segment in find_segments(recording):
            scene = scene_from_recording(recording, segment.start)
            items.extend((m, scene, recording) for m in moments(recording, segment, args.every))
    t0 = time.perf_counter()
    jobs = [segment_job(ModelBundle(config, policy, None), r, m.segment, m.frame, 0, s) for m, s, r in items]
    horizons = ["whole" if h is None else f"{h:g}s" for h in HORIZONS_S]

    def table(predictions) -> dict:
        out = {}
        for h, key in zip(HORIZONS_S, horizons):
            values = [score(p, m, h)["order_accuracy"] for (m, _, _), ps in zip(items, predictions) for p in ps]
            values = [v for v in values if v is not None]
            out[key] = {"mean": float(np.mean(values)), "n": len(values)}
        return out

    speed = float(np.mean(config.rollout.walk_speed_range))
    nearest = []
    for (m, scene, recording), job in zip(items, jobs):
        xyz = {o: np.asarray(recording.objects[o][m.frame, :3], float) for o in job.instance.objects}
        here = pelvis_xy(recording, np.array([m.frame]))[0]
        nearest.append([nearest_object(job.instance, scene, xyz, here, len(m.future), speed,
                                       config.rollout.reach_distance, 1.0)])
    rows = [{"method": "nearest_object", "order_accuracy": table(nearest)}]
    grid = itertools.product([int(x) for x in args.samples.split(",")], [float(x) for x in args.discounts.split(",")],
                             [float(x) for x in args.facing.split(",")], [float(x) for x in args.leads.split(",")],
                             [int(x) for x in args.first_picks.split(",")])
    for samples, discount, facing, lead, first in grid:
        rc = dataclasses.replace(config.rollout, plan_samples=samples, walk_discount=discount, facing_weight=facing,
                                 lead_s=lead, first_pick_samples=first)
        bundle = ModelBundle(dataclasses.replace(config, rollout=rc), policy, None)
        predictions = []
        for job in jobs:
            mdp = build_mdp(job.instance)
            per_seed = []
            for seed in range(args.seeds):
                at = plan_start(bundle.config, job.observed, job.instance)
                plan = choose_plan(bundle, mdp, job.instance, job.observed, job.scene, np.random.default_rng(seed), at)
                where = {o: loc for o, loc in job.instance.initial.items() if o != job.instance.held}
                xy = {o: np.asarray(p[:2], float) for o, p in job.observed.objects.items()}
                legs = plan_legs(plan.actions, job.instance.objects, where, at.start, xy, job.scene, at.location,
                                 job.instance.held, at.facing, rc.facing_weight)
                sequence = ([job.instance.held] if job.instance.held else []) + [
                    leg.obj for leg in legs if leg.action.startswith("pick") and leg.obj]
                per_seed.append(Prediction(np.zeros((1, 2)), tuple((o, 0) for o in sequence)))
            predictions.append(per_seed)
        row = {"method": "hierarchy", "plan_samples": samples, "walk_discount": discount, "facing_weight": facing,
               "lead_s": lead, "first_pick_samples": first, "order_accuracy": table(predictions)}
        rows.append(row)
        print(f"samples {samples:3d} first {first} discount {discount:4.2f} facing {facing:4.2f} lead {lead:3.1f}: "
              + " / ".join(
            f"{row['order_accuracy'][k]['mean']:.3f}" for k in horizons), flush=True)
    print("nearest object: " + " / ".join(f"{rows[0]['order_accuracy'][k]['mean']:.3f}" for k in horizons))
    report = {"command": "python bench/predict_plan_choice.py " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
              "participants": sorted(wanted), "moments": len(items), "seeds": args.seeds,
              "segments": sorted({f"{m.recording}:{int(m.segment.start)}" for m, _, _ in items}),
              "seconds": time.perf_counter() - t0, "horizons": horizons, "rows": rows}
    atomic_write_text(args.out, json.dumps(report, indent=1) + "\n")
    print(f"{len(items)} moments; {report['seconds']:.0f} s; {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
