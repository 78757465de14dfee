# Experiment A with the reference implementation's feasibility check of the running skeleton:
# the whole skeleton (executed actions included) is applied from the deduced state s_t while a
# move remains; when it fails the robot waits one trigger and searches again. This is where the
# paper's ~2k replans for k robot objects come from. Otherwise as configs/experiment_gt.yaml
# with only the paper's two modes.
# Read by `lgpjax eval --config configs/experiment_gt.yaml --out DIR` (lgpjax.eval.config.ExperimentConfig;
# strict keys and types: a misspelt key is an error naming it). Every value below is the default.

name: experiment_a_reference_check   # label in summary.json and report.md

# --- data and segment selection
data_dir: null        # MoGaze-format directory; null: $LGPJAX_DATA_DIR, else the synthetic dataset (generated once)
seed: 0               # seed of the synthetic dataset
domain: set_table.pddl   # PDDL domain: a file under configs/domains, or a path
tasks: [set_table_2, set_table_3]   # instructions whose stretches are segments (set the table for 2 / 3 persons)
min_carries: 4        # a segment carries 4 ..
max_carries: 7        #   .. 7 objects (63 segments with the default data)

# --- the degraded ground-truth human
human:
  carries_kept: 3     # the human keeps its first 3 carries and is removed after the end of the 3rd; the robot does the rest
  radius: 0.2         # human disc radius (m)

# --- the planner (shared by both modes)
planner:
  trigger_period: 10      # Dynamic LGP re-plans every 10 steps (1 s at 10 Hz)
  timeout_steps: 1000     # a run not finished after 1000 steps (100 s) fails
  max_skeletons: 5040     # cap on tie-shortest skeletons ranked per search (7!); the exact count is reported
  lookahead_steps: null   # the human's intention window in steps: objects it carries within it count as done; null: whole forecast
  tie_rtol: 1.0e-9        # ranking costs within 1e-9 * max(1, |cost|) of a run's first are a tie, broken by lexicographic skeleton order
  candidates_per_round: 1 # candidates of each segment solved per rank round (1: strictly in rank order)
  feasibility_check: reference  # Dynamic LGP's check of the running skeleton: remaining (its remaining actions from
                                # s_t) or reference (the whole skeleton from s_t, then one trigger of waiting)
  dt: 0.1                 # the planner step (s): the one time base of NLPs, forecasts and execution
  recording_rate_hz: 120.0  # recording frames per second (a planner step is 120 * 0.1 = 12 frames)
  durations:              # phase lengths in planner steps
    move: 30
    pick: 5
    place: 5
  weights:                # NLP cost
    acceleration: 20.0    # weight of sum ||x_{t+1} - 2 x_t + x_{t-1}||^2 / dt^4 * dt
    velocity: 0.0         # weight of sum ||x_{t+1} - x_t||^2 / dt^2 * dt
    obstacle: 1000.0      # weight of the isometric obstacle potential exp(-alpha d) ||v||^2 dt
    alpha: 7.0            # decay of the obstacle potential (1/m)
    gamma: 60.0           # sharpness of the soft-min over discs (1/m)
  margin: 0.0             # clearance margin (m) on the smooth distance
  nlp:
    tol: 1.0e-3           # a solution is feasible when every constraint holds to 1e-3 m
    dtype: float64        # float64 on CPU; float32 for GPUs
    batch_size: null      # problems per padded solver batch (null: the solver's default)
    fixed_bucket: true    # pad every solver call of a run to the run's largest shape (one compile per batch size)
    search_starts: 1      # initialisations of a candidate's first solve in a search (its straight initial path)
    retry_starts: 4       # a candidate infeasible from one start is solved again from 4 (+ 3 lateral detours) before the next one
    reopt_starts: 1       # initialisations per re-solve of the running skeleton (warm-started from the last solution)
    devices: null         # split every NLP batch over this many devices (the GPUs of a host); null: one device

# --- execution and checks
executor:
  clearance_tolerance: 2.0e-3   # clearance below -2 mm to a furniture / chair disc or the true human is a collision
  stop_on_collision: false      # false: a collision fails the run, which goes on so that the rest is measured
  place_depth: 0.5              # a placed object rests at 0.5 * obstacle radius from the location centre, towards the robot

# --- the planning modes, run in this order on every segment
modes:
  - name: single          # the paper's single planning: plan once at step 0, execute open loop
    replan: false
    init_mode: outer      # straight initial paths through the fixed landmarks of the limit circles
    human_obstacles:
      kind: placements    # a static disc at every human-at onset of the forecast, over the whole horizon
      stride: 10          # (used by kind sampled only)
      half_window: 10     # (used by kind sampled only)
      radius: null        # null: the human's radius
    park: false           # no final park phase: the robot stops planning after its last action
    waits: [0]            # no waiting variants
  - name: dynamic         # the paper's Dynamic LGP (Algorithm 1): re-plan every trigger_period steps
    replan: true
    init_mode: nearest    # straight initial paths through the nearest points of the limit circles
    human_obstacles:
      kind: current       # one static disc at the human's current position (other kinds: moving, sampled, none)
      stride: 10
      half_window: 10
      radius: null
    park: false
    waits: [0]
reference_mode: single    # path ratio = a mode's path length / this mode's, on segments where both succeed

# --- report
report:
  figures: false          # PNG figures in DIR/figures
  animation: false        # DIR/animation.gif of one segment
  example_segment: null   # segment index drawn; null: the first where every mode succeeds
  animation_mode: null    # mode animated; null: the last mode (dynamic)
  animation_stride: 2     # planner steps per GIF frame
  animation_fps: 10       # GIF frames per second
