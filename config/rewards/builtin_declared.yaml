# The three built-in ground-truth rewards (C++ functions of the reward registry, src/core/true_rewards.cpp) written
# as declared rewards: a task file may use any of these blocks as its `true_reward:`. They give the C++ functions'
# values to 1e-9 (test_task: DeclaredReward.BuiltInRewardsWrittenAsExpressionsMatchTheirCxxFunctions), and
# `hsbc_bench_mppi task=cartpole` times MPPI with the first against the C++ one.

cartpole_swingup:   # pole up, cart centred, small force, slow pole; models/cartpole.xml
  expression: "(cos(th) + 1) / 2 * exp(-x^2) * (4 + exp(-4 * u^2)) / 5 * (1 + exp(-0.5 * thdot^2)) / 2"
  quantities: {x: qpos.slider, th: qpos.hinge, thdot: qvel.hinge, u: ctrl.slide}

walker_walk:        # standing height and upright torso, times forward speed up to 1 m/s; models/walker.xml
  expression: "(3 * clip(1 - abs(qpos.rootz), 0, 1) + (cos(qpos.rooty) + 1) / 2) / 4 * clip(qvel.rootx, 0, 1)"

humanoid_standup:   # head height, still torso; Debian's humanoid (/usr/share/mujoco/model/humanoid)
  expression: "clip(geom.head.z / 1.2, 0, 1) * exp(-0.1 * hypot(vel.torso.x, vel.torso.y) - 0.3 * abs(angvel.torso.z))"
