# Humanoid stand-up on Debian's humanoid (package libmujoco-samples): starts lying on its back.
# Reward input: qpos without root x, y (26), qvel (27), u (21) = 74 on this model (the spec's 62 is for a
# smaller humanoid).
name: humanoid
model_file: /usr/share/mujoco/model/humanoid/humanoid.xml
timestep: 0.01
frame_skip: 3
start:
  qpos: {root: [0, 0, 0.12, 0.7071068, 0, -0.7071068, 0]}   # lying on its back
  qpos_noise: 0.01
  qvel_noise: 0.01
  settle_steps: 50
features:
  - {type: qpos, names: ["root[2:7]"]}
  - {type: qpos, exclude: [root]}
  - {type: qvel}
  - {type: ctrl}
true_reward: humanoid_standup
train_length: 200
eval_length: 300
segment_length: 50
# Training plans with the spline sampler (see MppiSettings) at 1/27 of the reference MPPI's mj_steps (64 samples,
# horizon 15): on the ground truth over 300 steps it gets 0.84 of the reference's return (it sits up, the reference
# stands), plain MPPI with 64 samples over 25 steps 0.47 (bench/results/oracle_humanoid.md): enough for informative
# training rollouts. The evaluation keeps the reference MPPI. The spec's training planner: {samples: 1024,
# horizon: 25, sigma: 1.2}.
train_mppi: {method: spline, knots: 3, samples: 64, horizon: 15, sigma: 0.75, lambda: 0.01}
eval_mppi: {samples: 1024, horizon: 25, sigma: 0.75, lambda: 0.01}
beta: 5
bt_temperature: 3
eta: 0.70
random_rounds: 20
segment_pairs_per_traj: 3
camera: {track_body: torso, distance: 4, azimuth: 90, elevation: -10}   # rendered query clips
