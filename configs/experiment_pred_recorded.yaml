# Experiment B as a robustness test (beyond the paper): the planner is told the prediction (made once, at the
# segment start, cut after its 3rd predicted carry), but the world follows the segment's RECORDED human
# (cut after its 3rd recorded carry, as in Experiment A): it moves the objects, and a collision with it fails
# a run. A third mode plans in time against the prediction (moving disc, waiting variants, a final park phase).
#   lgpjax eval --config configs/experiment_pred_recorded.yaml --out DIR
# configs/experiment_pred_repredict.yaml re-predicts at every trigger; experiment_pred.yaml is the paper's world.

name: experiment_b_recorded_world
human: {carries_kept: 3, radius: 0.2}
prediction:
  enabled: true
  world: recorded
  seeds: [0, 1, 2, 3, 4]
  segments: held_out       # the predictor's test participants (p7 in the default data), never seen in its training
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
  - name: dynamic_in_time # Dynamic LGP in time (beyond the paper): the forecast human as a disc moving along its
    replan: true          # path, waiting variants, a final park phase keeping clear of it until the forecast ends
    init_mode: nearest
    human_obstacles: {kind: moving}
    park: true
    waits: [0, 10, 20, 40]
