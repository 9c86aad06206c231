# The "bring your own robot" example (README; every key: docs/own_robot.md): a planar two-link arm,
# models/reacher.xml, with its ground-truth reward declared here instead of written in C++. Delete the true_reward
# block and the task still runs a ROS session answered by people (learn.launch teacher:=none); a synthetic teacher
# needs it.
name: reacher                             # in summaries and checkpoints
model_file: ../../models/reacher.xml      # relative to this file, or absolute
timestep: 0.01                            # s per mj_step, replacing the model's (leave it out to keep the model's)
frame_skip: 2                             # a control step every 0.02 s
start:
  qpos_noise: 0.1                         # the arm starts stretched along x, each joint +- 0.1 rad
  qvel_noise: 0.01
# what the learned reward sees (8 numbers): sin and cos of both joint angles, their velocities, both motors' action
features:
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
eval_length: 150                          # control steps of the final evaluation rollout
segment_length: 50                        # a query shows two 1-second segments
# the planners (MPPI): sampled action sequences, control steps ahead, sampling std, temperature
train_mppi: {samples: 128, horizon: 20, sigma: 1.0, lambda: 0.01}   # the rollouts that make queries
eval_mppi: {samples: 256, horizon: 25, sigma: 0.75, lambda: 0.01}   # the final evaluation
beta: 10                                  # HSBC's soft vote: sigmoid(beta x mean learned reward difference)
bt_temperature: 10                        # the same for the Bradley-Terry learners
eta: 0.75                                 # the ensemble's disagreement a pair needs to be a query candidate
random_rounds: 3                          # the first 3 rounds' rollouts use random actions
segment_pairs_per_traj: 2                 # segment pairs drawn between a new trajectory and each buffered one
camera: {camera: top}                     # query clips: the model's camera "top"
