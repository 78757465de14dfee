# Choosing the quantile of human_obstacles.margin for configs/experiment_pred_repredict_safe.yaml on TRAINING
# participants (never the held-out p7): the robustness test with re-prediction on `spread` segments, of which
# the first two (p1_1, p1_2) are run, plain and with the schedules of the 0.75- and 0.9-quantiles of
# bench/results/forecast_margin_train_20261221.json (python bench/forecast_margin.py).
#   lgpjax eval --config configs/experiment_pred_repredict_safe_validation.yaml --out DIR --limit 2
# (bench/results/eval_experiment_b_repredict_safe_validation_cpu_*)

name: experiment_b_recorded_world_repredicted_safe_validation
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: recorded
  seeds: [0, 1, 2, 3, 4]
  segments: spread
  count: 8
  carries_kept: 3          # per re-prediction: 3 minus the carries the recorded human has finished
  repredict_every: 1       # every trigger; N: every N-th trigger; null: once, at the segment start
reference_mode: dynamic_in_time
report: {figures: false, animation: false}
modes:
  - name: dynamic_in_time
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving}
    park: true
    waits: [0, 10, 20, 40]
  - name: safe75
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving, margin: [[0, 0.118], [0.3, 0.326], [0.6, 0.671]]}
    park: true
    waits: [0, 10, 20, 40]
    evade: true
  - name: safe90
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving, margin: [[0, 0.176], [0.3, 0.463], [0.6, 1.035]]}
    park: true
    waits: [0, 10, 20, 40]
    evade: true
