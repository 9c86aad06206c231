# Cartpole swing-up (spec: 0.01 s x 5, Euler, contacts off; reward input x, sin th, cos th, xdot, thdot, u).
name: cartpole
model_file: ../../models/cartpole.xml
timestep: 0.01
frame_skip: 5
integrator: euler
disable_contacts: true
start:
  qpos: {hinge: 3.141592653589793}   # pole down
  qpos_noise: 0.01
  qvel_noise: 0.01
features:
  - {type: qpos, names: [slider]}
  - {type: sincos, names: [hinge]}
  - {type: qvel, names: [slider, hinge]}
  - {type: ctrl}
true_reward: cartpole_swingup
train_length: 100
eval_length: 200
segment_length: 50
train_mppi: {samples: 256, horizon: 20, sigma: 1.0, lambda: 0.01}
eval_mppi: {samples: 512, horizon: 25, sigma: 0.75, lambda: 0.01}
beta: 10
bt_temperature: 10
eta: 0.75
random_rounds: 5
segment_pairs_per_traj: 2
camera: {camera: fixed}   # rendered query clips (see CameraSpec)
