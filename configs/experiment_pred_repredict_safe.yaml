# Experiment B's robustness test with re-prediction at every trigger (configs/experiment_pred_repredict.yaml,
# whose settings this file keeps), only the planning-in-time mode, plain and with the two safety options:
#   - human_obstacles.margin: the forecast human's disc grows with the forecast's lead time (a moving disc per
#     window [lead_s, next lead_s) with radius r + extra_m; lgpjax.lgp.human_obstacles). The schedule is the
#     0.9-quantile of the predictor's worst pelvis error up to each window's end, measured on TRAINING
#     participants (p1-p6, 8 segments x 2 seeds, 346 forecasts made as this test makes them):
#       python bench/forecast_margin.py --out bench/results/forecast_margin_train.json
#     held at its 1 s value after 1 s (the trigger period: each plan is re-made from a new forecast before its
#     second second is executed). The quantile was chosen on two training-participant segments x 5 seeds
#     (prediction.segments: spread, --limit 2: p1_1, p1_2; never the held-out p7): plain 5 / 10 strict
#     successes, quantile 0.75 and 0.9 both 10 / 10 with no collision; 0.9 kept twice the clearance (mean
#     min clearance 0.494 m against 0.246 m) for a task time reduction of 0.900 against 0.893
#     (configs/experiment_pred_repredict_safe_validation.yaml, bench/results/eval_experiment_b_repredict_safe_validation_cpu_*).
#   - evade: when a trigger finds no feasible plan the robot plans a park phase alone (clear of the forecast
#     human) instead of standing still, and searches again at the next trigger.
#   lgpjax eval --config configs/experiment_pred_repredict_safe.yaml --out DIR

name: experiment_b_recorded_world_repredicted_safe
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: recorded
  seeds: [0, 1, 2, 3, 4]
  segments: held_out
  count: 8
  carries_kept: 3          # per re-prediction: 3 minus the carries the recorded human has finished
  repredict_every: 1       # every trigger
reference_mode: dynamic_in_time   # the path ratio of the safe mode is against the plain one
modes:
  - name: dynamic_in_time  # as in experiment_pred_repredict.yaml: the forecast human as a disc moving along its path
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving}
    park: true
    waits: [0, 10, 20, 40]
  - name: dynamic_in_time_safe
    replan: true
    init_mode: nearest
    human_obstacles:
      kind: moving
      margin: [[0.0, 0.176], [0.3, 0.463], [0.6, 1.035]]   # [lead_s, extra_m]: +0.176 m at lead 0-0.3 s, ...
    park: true
    waits: [0, 10, 20, 40]
    evade: true
