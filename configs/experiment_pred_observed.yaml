# Experiment B (configs/experiment_pred_recorded.yaml, whose settings this file keeps) where the robot also
# sees the actual human at each planning moment: step 0 of every forecast is the recorded human's position
# and carried objects now, the later steps stay the prediction (made once, at the segment start).
#   lgpjax eval --config configs/experiment_pred_observed.yaml --out DIR

name: experiment_b_prediction_observed_now
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: recorded
  seeds: [0, 1, 2, 3, 4]
  segments: held_out
  count: 8
  carries_kept: 3
  observe_current: true
modes:
  - name: single
    replan: false
    init_mode: outer
    human_obstacles: {kind: placements}
  - name: dynamic
    replan: true
    init_mode: nearest
    human_obstacles: {kind: current}
  - name: dynamic_moving
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving}
