# Planar walker walk (spec: 0.005 s x 5; reward input: joint positions except root x (8), all velocities
# clipped to +-10 (9), u (6) = 23).
name: walker
model_file: ../../models/walker.xml
timestep: 0.005
frame_skip: 5
start:
  qpos_noise: 0.01
  qvel_noise: 0.01
features:
  - {type: qpos, exclude: [rootx]}
  - {type: qvel, clip: 10}
  - {type: ctrl}
true_reward: walker_walk
train_length: 150
eval_length: 500
segment_length: 50
# Planners: the spline sampler (see MppiSettings) plans this walker with 1/32 (training) and 1/8 (evaluation) of the
# reference MPPI's mj_steps. The evaluation's 5 knots over 30 steps get the reference's return on the ground truth
# over 500 steps; on a learned reward, 5 knots get more than 3, and 128 samples more than 48 (+0.06 to +0.10 of the
# oracle on four sessions' rewards, +0.006 on the ground truth: bench/results/oracle_walker.md), as the reference's
# 1024-sample MPPI would. 16 training samples learn as well as 32 (bench/results/walker_training_planner.md). samples_per_chunk 8:
# 2 chunks of 16 training samples, 16 of 128 evaluation samples, so that 2 threads share the work evenly.
# The spec's reference: train {samples: 512, horizon: 25, sigma: 1.0}, eval {samples: 1024, horizon: 30, sigma: 0.75},
# method mppi.
train_mppi: {method: spline, knots: 3, samples: 16, samples_per_chunk: 8, horizon: 25, sigma: 1.0, lambda: 0.01}
eval_mppi: {method: spline, knots: 5, samples: 128, samples_per_chunk: 8, horizon: 30, sigma: 0.75, lambda: 0.01}
beta: 5
bt_temperature: 3
eta: 0.75
random_rounds: 5
segment_pairs_per_traj: 2
camera: {track_body: torso, distance: 3, azimuth: 90, elevation: -10}   # rendered query clips: follows the walker
# HSBC members train up to hsbc.max_steps before the filter judges them (no patience cut-off): with the walker's
# 23 features a member often needs the whole budget to meet the 0 % cut (bench/results/walker_patience0.md), and
# 1500 steps learned a better reward than 500 on 4 of 5 seeds (0.961 against 0.916 of the oracle at 0 %), for about
# 1.4 times the training time (bench/results/walker_max_steps.md).
learner_defaults: {hsbc: {patience: 0, max_steps: 1500}}
