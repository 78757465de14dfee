# Settings of `lgpjax predict train|eval|rollout` (predict.config.PredictConfig); these are the built-in
# defaults, sized so that `lgpjax predict train` finishes in <= 10 minutes on a 2-core CPU. Every number
# the paper does not give (window lengths, network size, learning rate, IRL horizon, data split) is
# this project's choice.
name: default
data_dir: null          # null: $LGPJAX_DATA_DIR or the default synthetic dataset
workdir: null           # null: <cache>/predict/<name>
windows:
  rate_hz: 10.0                 # network rate = the planner's 10 Hz
  observed_steps: 10            # 1 s observed
  predicted_steps: 10           # 1 s predicted per network call
  train_chunks: 3               # calls chained per training window (later calls see their own predictions)
  hand_event_tolerance_s: 0.3   # hand windows: first call ends within 0.3 s of a grasp / release
  walk_min_displacement: 0.3    # pelvis windows: the pelvis moves >= 0.3 m within the first call
  stride_frames: 6              # candidate windows every 6 frames (all sub-sample phases)
  max_train_windows: 12000      # per network
  max_test_windows: 3000        # per network
  test_participants: []         # []: the dataset's last participant is held out
model:
  hidden: 128                   # GRU state (encoder and decoder)
  output_init_scale: 0.01       # untrained network ~ zero velocity
loss:
  base_position: 1.0            # base translation MSE (m^2)
  rotation: 1.0                 # 1 - <q, q*>^2 over base + 20 joint rotations
  goal: 1.0                     # ||g - phi(x_T)||^2 through the MJX kinematics (m^2)
train:
  steps: 1200                   # per network (4 networks)
  batch_size: 32
  learning_rate: 0.002          # Adam peak, warm-up then cosine to 10 %
  warmup_steps: 100
  grad_clip: 1.0
  checkpoint_every: 500
  seed: 0
policy:
  task: set_table_1             # the one-person set-table demonstrations
  horizon_slack: 2              # MDP horizon max(4 k, demo actions) + 2 for k objects
  steps: 300                    # Adam steps of the IRL gradient ascent
  learning_rate: 0.05
  l2: 0.01
  rollouts_per_demo: 50         # leave-one-participant-out rollouts per held-out demonstration
  seed: 0
rollout:
  walk_speed_range: [1.0, 1.35] # m/s, drawn per walk
  ramp_s: 0.9
  reach_distance: 0.45
  arrive_tolerance: 0.15
  max_walk_factor: 2.0
  free_spacing: 0.15
  surface_grid: 7
  clearance: 0.05
  policy_horizon_slack: 8       # plans of the predicted tasks: horizon 4 k + 8
  plan_samples: 16              # plans drawn per prediction; the least walking one is kept
  first_pick_samples: 4         # + 4 plans per way to start with a pick (every object may come first)
  lead_s: 0.0                   # walking cost from the pelvis now (extrapolating it along its velocity did worse on p1-p6)
  walk_discount: 0.5            # walking cost sum_i 0.5^i d_i over the legs: near things first
  facing_weight: 0.5            # first leg d (1 + 0.5 (1 - cos)): what the human faces comes first
