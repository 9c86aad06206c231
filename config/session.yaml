# The default session of hsbc_session (the README's main job): cartpole, HSBC with gamma 0.3, a teacher that
# flips exactly 2 of every 10 labels (20 % false labels), the spec's reference settings. gamma 0.3 leaves the true
# reward one vote of slack per batch of 10 over the teacher's 2 false labels (set gamma at least one vote above the
# share of false labels you expect, or let the learner estimate it: gamma: auto).
task: cartpole            # a name under config/tasks/ or a path to a task YAML
method: hsbc              # a learner: hsbc | bt | rime | mae | tce (hsbc_session --learners)
teacher: flips:2          # see include/hsbc_alignment/core/teacher.hpp; none: people (or a node) answer
gamma: 0.3               # a member may disagree with N - floor((1 - gamma) N) labels of each batch; auto: HSBC
                         # estimates the share of false labels and cuts every batch by it (docs/methods.md, "gamma auto")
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
eval_every: 0             # 0: evaluate after the last round only
eval_rollouts: 1
eval_oracle: true         # also plan on the ground-truth reward (when the task has one): fraction_of_oracle
eval_clip: true           # render the final evaluation rollout to <output_dir>/evaluation.gif
noise: {start: 0.2, decay: 0.002, floor: 0.02}
# The learner's own settings keep the task's learner_defaults, or else their built-in defaults, unless given here, in
# a section named after the method, e.g.
#   hsbc: {max_steps: 200, trainer: reference}
# or as overrides (hsbc.max_steps=200). `hsbc_session --learners` lists every learner's keys with their built-in
# defaults; `hsbc_session --print-settings task=walker` prints the values a session would use.
