# Experiment B of the paper: Dynamic LGP driven by the long-term human prediction. The planner is told
# the predictor's rollout (pelvis path per 10 Hz step and its human-carry timeline); the executed world
# follows the segment's recorded human, and a collision with it fails a run.
#   lgpjax eval --config configs/experiment_pred.yaml --out DIR [--resume] [--limit N]
# Read by lgpjax.eval.config.ExperimentConfig (strict keys and types); every key left out takes the
# default of configs/experiment_gt.yaml (data, planner, executor, report settings).

name: experiment_b_prediction

# --- the actual human: the segment's recorded human, degraded as in Experiment A (kept up to the end of
# its 3rd carry, removed after it, so the robot must do the rest). A value >= 7 keeps the whole recording.
human:
  carries_kept: 3
  radius: 0.2

# --- the predicted human the planner sees instead of the actual one
prediction:
  enabled: true
  model_config: null       # predictor YAML (predict.config.PredictConfig); null: the default model (configs/predict/default.yaml)
  train_if_missing: true   # no checkpoint yet: `lgpjax predict train` runs first (~8.5 min on 2 CPU cores)
  seeds: [0, 1, 2, 3, 4]   # 5 stochastic prediction runs per segment (plan, objects, walking speeds)
  segments: spread         # spread: 8 segments evenly over the 63 selected (round(i (n-1) / 7), i = 0..7); held_out: the predictor's test participant's first 8; all: all 63
  count: 8
  carries_kept: 3          # the prediction is cut after its 3rd predicted carry (null: the whole predicted task)

# --- the planning modes: the reference's two
modes:
  - name: single          # plan once at step 0 against the prediction: a static disc at every predicted human-at onset
    replan: false
    init_mode: outer
    human_obstacles: {kind: placements}
  - name: dynamic         # Dynamic LGP: a static disc at the predicted human's position at each planning moment
    replan: true
    init_mode: nearest
    human_obstacles: {kind: current}
