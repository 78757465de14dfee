# Experiment B (configs/experiment_pred.yaml, whose settings this file keeps) with a third mode beyond the
# reference: Dynamic LGP planning against the predicted human path in time (one disc moving along the
# prediction, centre p_k at step k), instead of a static disc at the predicted current position.
#   lgpjax eval --config configs/experiment_pred_moving.yaml --out DIR

name: experiment_b_prediction_moving_human
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  seeds: [0, 1, 2, 3, 4]
  segments: spread
  count: 8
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
  - name: dynamic_moving  # Dynamic LGP against the predicted path in time; gone after the prediction ends
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving}
