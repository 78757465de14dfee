# Experiment B's robustness test (world: recorded) on all 63 selected segments, most of them of participants
# the predictor was trained on (configs/experiment_pred_recorded.yaml otherwise): 63 x 5 runs per
# mode, the reference's two modes and Dynamic LGP against the predicted path in time.
#   lgpjax eval --config configs/experiment_pred_all.yaml --out DIR [--resume]

name: experiment_b_prediction_all_segments
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: recorded
  seeds: [0, 1, 2, 3, 4]
  segments: all
  carries_kept: 3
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
