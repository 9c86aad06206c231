# The "bring your own robot" example (README): a planar two-link arm, models/reacher.xml, with its ground-truth
# reward declared here instead of written in C++. Delete the true_reward block and the task still runs a session,
# answered by people (teacher: none); a synthetic teacher needs it.
name: reacher
model_file: ../../models/reacher.xml      # relative to this file, or absolute
timestep: 0.01
frame_skip: 2                             # a control step every 0.02 s
start:
  qpos_noise: 0.1                         # the arm starts stretched along x, each joint +- 0.1 rad
  qvel_noise: 0.01
features:                                 # what the learned reward sees (8 numbers)
  - {type: sincos, names: [shoulder, elbow]}
  - {type: qvel, names: [shoulder, elbow]}
  - {type: ctrl}
true_reward:                              # fingertip near the target, little effort; in (0, 1]
  expression: "exp(-((tip_x - goal_x)^2 + (tip_y - goal_y)^2) / 0.02) * (1 - 0.1 * (u1^2 + u2^2) / 2)"
  quantities:
    tip_x: site.fingertip.x
    tip_y: site.fingertip.y
    goal_x: site.target.x
    goal_y: site.target.y
    u1: ctrl.shoulder_motor
    u2: ctrl.elbow_motor
train_length: 100                         # control steps of a training rollout (2 s)
eval_length: 150
segment_length: 50                        # a query shows two 1-second segments
train_mppi: {samples: 128, horizon: 20, sigma: 1.0, lambda: 0.01}
eval_mppi: {samples: 256, horizon: 25, sigma: 0.75, lambda: 0.01}
beta: 10
bt_temperature: 10
eta: 0.75
random_rounds: 3
segment_pairs_per_traj: 2
camera: {camera: top}                     # query clips: the model's camera "top"
