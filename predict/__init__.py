"""Human-motion prediction for lgpjax: a MaxEnt IRL task policy and goal-conditioned motion GRUs.

Modules (one job each; import the one you need, nothing heavy is imported here):

  predict.config      settings (``configs/predict/*.yaml``)
  predict.features    the symbolic task state, actions, transitions and features from a segmentation
  predict.irl         finite-horizon tabular MaxEnt IRL (jitted soft value iteration and visitation)
  predict.policy      demonstrations, the learned task policy, its rollouts, leave-one-participant-out
  predict.poses       rotations, quaternions, the human's own frame
  predict.data        training / evaluation windows of the recordings
  predict.fk          MuJoCo MJX kinematics of the goal bodies for a table of bodies
  predict.rnn         the GRU encoder-decoder (flax linen module only)
  predict.losses      base-position, quaternion and MJX goal losses
  predict.train       the optax loop, checkpoints (``predict.checkpoint``), resume
  predict.evaluate    errors against the zero-velocity baseline and the paper's numbers
  predict.goals       goal heuristics of the long-term prediction
  predict.rollout     ``predict_forecast``: a whole task as the planner's ``HumanForecast``
  predict.pipeline    ``lgpjax predict train`` / ``eval`` as library calls; predict.cli the commands
"""
