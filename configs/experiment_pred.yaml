# Experiment B of the paper: Dynamic LGP driven by the long-term human prediction, in the paper's world:
# the predicted human (the whole rollout, not cut) IS the world. It moves the objects it carries and the
# executor checks clearance against it; the planner is told the same prediction.
#   lgpjax eval --config configs/experiment_pred.yaml --out DIR [--resume] [--limit N]
# configs/experiment_pred_recorded.yaml is the robustness test (the world follows the recorded human).
# Read by lgpjax.eval.config.ExperimentConfig (strict keys and types); every key left out takes the
# default of configs/experiment_gt.yaml (data, planner, executor, report settings).

name: experiment_b_prediction_world

# --- the recorded human: here only the yardstick of the prediction error (world: prediction)
human:
  carries_kept: 3
  radius: 0.2

# --- the predicted human
prediction:
  enabled: true
  world: prediction        # prediction: the predicted human is the world (the paper); recorded: the recorded human is
  model_config: null       # predictor YAML (predict.config.PredictConfig); null: the default model (configs/predict/default.yaml)
  train_if_missing: true   # no checkpoint yet: `lgpjax predict train` runs first (~6-9 min on 2 CPU cores)
  seeds: [0, 1, 2, 3, 4]   # 5 stochastic prediction runs per segment (plan, objects, walking speeds)
  # train / test split: the predictor's windows.test_participants (default: the dataset's last participant,
  # p7 in the default data: recordings p7_1, p7_2, p7_3). Its networks and its task policy never saw them.
  segments: held_out       # held_out: 8 of the test participants' segments, spread over them; spread: 8 over all 63; all
  count: 8
  carries_kept: null       # the whole predicted task (the paper does not cut the prediction)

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
