# The default session of hsbc_session (the README's main job): cartpole, HSBC with gamma 0.3, a teacher that
# flips exactly 2 of every 10 labels (20 % false labels), the spec's reference settings. gamma 0.3 leaves the true
# reward one vote of slack per batch of 10 (gamma 0.2, "matched", leaves none): 0.91 of the oracle against 0.77 over
# 5 seeds, and faster (the README's results). Rule: gamma at least one vote above the expected error rate.
task: cartpole            # a name under config/tasks/ or a path to a task YAML
method: hsbc              # hsbc | bt
teacher: flips:2          # see include/hsbc_alignment/core/teacher.hpp; none: people (or a node) answer
gamma: 0.3               # a member may disagree with N - floor((1 - gamma) N) labels of each batch
seed: 1
rounds: 51
threads: 2
output_dir: sessions/default
members: 16               # M
batch_size: 10            # N
buffer_size: 20
max_rollouts_per_round: 12
parallel_rollouts: 1      # rollouts planned at once per wave (e.g. one per planner node); 1: the reference
buffer_resample: 40       # extra buffer-vs-buffer pairs per rollout while short of candidates (0: reference)
new_pairs_first: false    # true: ask the passing new-vs-buffer pairs first, buffer pairs only fill the batch
                          # (with buffer_resample 200: about one rollout a round, faster sessions, a little
                          # worse learning; measured in bench/results/history.md)
eval_every: 0             # 0: evaluate after the last round only
eval_rollouts: 1
eval_oracle: true         # also plan on the ground-truth reward (when the task has one): fraction_of_oracle
eval_clip: true           # render the final evaluation rollout to <output_dir>/evaluation.gif
noise: {start: 0.2, decay: 0.002, floor: 0.02}
hsbc:
  kappa: 3
  mu: 0.75
  lr: 0.005
  weight_decay: 0.001
  max_steps: 500
  early_stop: true
  check_every: 3
  stop_margin: 0.005
  patience: 40             # checks without a new best shortfall before a member is left to the filter
  min_progress: 0.0
  max_active_batches: 0    # 0: every violated batch (with train_met_batches: false, e.g. 2 for the fast mode)
  train_met_batches: true  # met batches stay in the objective, as in the reference (false: violated ones only)
  live_logit: 6
  densify_noise: 0.0001
bt:
  lr: 0.005
  weight_decay: 0.001
  steps: 50
  minibatch: 32
