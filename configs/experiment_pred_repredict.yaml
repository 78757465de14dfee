# Experiment B's robustness test (configs/experiment_pred_recorded.yaml, whose settings this file keeps) with
# re-prediction at the triggers (beyond the paper): at every Dynamic LGP trigger (every 10 steps = 1 s) the
# hierarchical prediction is made again from the recorded human's observed state (its last second of poses,
# the object it carries, where the objects are), all runs batched; the planner plans against the newest one.
#   lgpjax eval --config configs/experiment_pred_repredict.yaml --out DIR

name: experiment_b_recorded_world_repredicted
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: recorded
  seeds: [0, 1, 2, 3, 4]
  segments: held_out
  count: 8
  carries_kept: 3          # per re-prediction: 3 minus the carries the recorded human has finished
  repredict_every: 1       # every trigger; N: every N-th trigger; null: once, at the segment start
modes:
  - name: single           # plans once at step 0: re-prediction changes nothing for it
    replan: false
    init_mode: outer
    human_obstacles: {kind: placements}
  - name: dynamic
    replan: true
    init_mode: nearest
    human_obstacles: {kind: current}
  - name: dynamic_in_time # Dynamic LGP in time (beyond the paper): the forecast human as a disc moving along its
    replan: true          # path, waiting variants, a final park phase keeping clear of it until the forecast ends
    init_mode: nearest
    human_obstacles: {kind: moving}
    park: true
    waits: [0, 10, 20, 40]
