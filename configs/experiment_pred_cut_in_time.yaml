# The paper's world with the prediction cut after 3 carries (configs/experiment_pred_cut.yaml, whose settings this
# file keeps), planned in time: Dynamic LGP against the predicted human's path (one disc moving along it), waiting
# variants and a final park phase keeping clear of it until the forecast ends.
#   lgpjax eval --config configs/experiment_pred_cut_in_time.yaml --out DIR [--limit N]

name: experiment_b_prediction_world_cut3_in_time
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: prediction
  seeds: [0, 1, 2, 3, 4]
  segments: held_out
  count: 8
  carries_kept: 3
modes:
  - name: dynamic_in_time
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving}
    park: true
    waits: [0, 10, 20, 40]
reference_mode: dynamic_in_time
