# Experiment A (see configs/experiment_gt.yaml, whose settings this file keeps: every key left out
# takes the same default) with a third mode beyond the reference: Dynamic LGP planning against the
# human's path in time, one disc moving along the forecast (here the ground truth), instead of a
# static disc at its current position.
#   lgpjax eval --config configs/experiment_gt_moving.yaml --out DIR

name: experiment_a_ground_truth_moving_human
modes:
  - name: single          # the reference's single planning
    replan: false
    init_mode: outer
    human_obstacles: {kind: placements}
  - name: dynamic         # the reference's Dynamic LGP: the human's current position
    replan: true
    init_mode: nearest
    human_obstacles: {kind: current}
  - name: dynamic_moving  # Dynamic LGP against the forecast path: centre p_t at step t, gone after the forecast ends
    replan: true
    init_mode: nearest
    human_obstacles: {kind: moving}
