# Experiment B in the paper's world (configs/experiment_pred.yaml, whose settings this file keeps), the predicted
# human cut after its 3rd predicted carry, as Experiment A degrades the recorded human: our predicted human
# solves the whole task when uncut, so the robot then has nothing left to do; cut, it does the rest.
#   lgpjax eval --config configs/experiment_pred_cut.yaml --out DIR
# Read by lgpjax.eval.config.ExperimentConfig (strict keys and types); every key left out takes the
# default of configs/experiment_gt.yaml (data, planner, executor, report settings).

name: experiment_b_prediction_world_cut3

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
  carries_kept: 3          # the predicted human leaves after its 3rd predicted carry: the robot does the rest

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
