// MPPI: swings the cartpole up on the true reward; bit-identical across thread counts; random policy mode;
// unstable samples dropped and reported.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/mppi.hpp"

using namespace hsbc;

namespace {
std::shared_ptr<const Task> cartpole() {
  static auto t = std::make_shared<const Task>(load_task_file(std::string(HSBC_TEST_CONFIG_DIR) + "/tasks/cartpole.yaml"));
  return t;
}
}  // namespace

TEST(Mppi, SwingsTheCartpoleUpOnTheTrueReward) {
  MppiPlanner planner(cartpole(), 2);
  RolloutRequest req;
  req.mppi = cartpole()->spec().train_mppi;  // K=256, H=20
  req.length = 200;
  req.seed = 5;
  const Trajectory t = planner.rollout(req);
  ASSERT_EQ(t.length(), 200);
  EXPECT_FALSE(t.unstable);
  // upright for the last 50 steps (cos th is feature 2) and a return near the oracle's (~148 over 200 steps)
  double upright = 0;
  for (int i = 150; i < 200; ++i) upright += t.features(2, i) / 50.0;
  EXPECT_GT(upright, 0.95);
  EXPECT_GT(t.true_return(), 120.0);
  // the random policy stays far below
  RolloutRequest rnd = req;
  rnd.mode = PolicyMode::kRandom;
  EXPECT_LT(planner.rollout(rnd).true_return(), 40.0);
}

TEST(Mppi, BitIdenticalWithOneOrTwoThreads) {
  RewardEnsemble ens(4, cartpole()->feature_dim(), 3);
  RolloutRequest req;
  req.ensemble = &ens;
  req.mppi = cartpole()->spec().train_mppi;
  req.mppi.samples = 96;  // not a multiple of the chunk size: a ragged last chunk
  req.length = 25;
  req.seed = 11;
  req.exploration_noise = 0.2;
  MppiPlanner one(cartpole(), 1), two(cartpole(), 2);
  const Trajectory a = one.rollout(req), b = two.rollout(req);
  ASSERT_EQ(a.length(), b.length());
  EXPECT_TRUE((a.qpos.array() == b.qpos.array()).all());
  EXPECT_TRUE((a.actions.array() == b.actions.array()).all());
  EXPECT_TRUE((a.features.array() == b.features.array()).all());
  req.seed = 12;
  EXPECT_FALSE((two.rollout(req).actions.array() == a.actions.array()).all());  // the seed matters
}

TEST(Mppi, RandomPolicyHoldsUniformActions) {
  MppiPlanner planner(cartpole(), 1);
  RolloutRequest req;
  req.mode = PolicyMode::kRandom;
  req.length = 100;
  req.seed = 2;
  const Trajectory t = planner.rollout(req);
  ASSERT_EQ(t.length(), 100);
  for (int i = 0; i < 100; ++i) {
    EXPECT_LE(std::abs(t.actions(0, i)), 1.0);
    if (i % 10 != 0) {
      EXPECT_EQ(t.actions(0, i), t.actions(0, i - 1)) << i;
    }
  }
  EXPECT_NE(t.actions(0, 0), t.actions(0, 10));
  EXPECT_EQ(planner.counters().sim_steps, 0);  // no planning
}

TEST(Mppi, UnstableSamplesAreDroppedAndReported) {
  // a light cart with an enormous motor: large sampled actions blow the simulation up
  const std::string xml = ::testing::TempDir() + "blowup.xml";
  std::ofstream(xml) << R"(<mujoco><option timestep="0.01"/>
    <worldbody><body><joint name="slider" type="slide" axis="1 0 0"/><geom size=".1" mass="1e-6"/>
    <body><joint name="hinge" type="hinge" axis="0 1 0"/><geom type="capsule" fromto="0 0 0 0 0 1" size=".05" mass="1e-6"/></body>
    </body></worldbody><actuator><motor joint="slider" gear="1e12" ctrllimited="true" ctrlrange="-1 1"/></actuator></mujoco>)";
  TaskSpec s = cartpole()->spec();
  s.model_file = xml;
  s.camera = CameraSpec{};  // cartpole's names a camera of its own model
  auto task = std::make_shared<const Task>(s);
  MppiPlanner planner(task, 2);
  RolloutRequest req;
  req.mppi = s.train_mppi;
  req.mppi.samples = 32;
  req.length = 5;
  req.seed = 1;
  Trajectory t;
  ASSERT_NO_THROW(t = planner.rollout(req));
  EXPECT_GT(t.dropped_samples + (t.unstable ? 1 : 0), 0);
  EXPECT_GT(planner.counters().dropped_samples, 0);
  for (int i = 0; i < t.length(); ++i) EXPECT_TRUE(std::isfinite(t.qpos(0, i)));
}

TEST(Mppi, RejectsMismatchedEnsembles) {
  MppiPlanner planner(cartpole(), 1);
  RewardEnsemble wrong(2, 5, 1);
  RolloutRequest req;
  req.ensemble = &wrong;
  req.length = 2;
  EXPECT_THROW(planner.rollout(req), std::invalid_argument);
}

TEST(SplinePlanner, SwingsTheCartpoleUpWithAFractionOfTheSamples) {
  // 32 samples on 5 knots over the horizon, against the reference evaluation MPPI's 512 samples of every step
  // (how the two compare over more seeds and tasks: hsbc_bench_oracle, bench/results/oracle_*.md)
  MppiPlanner planner(cartpole(), 2);
  RolloutRequest req;
  req.mppi = cartpole()->spec().eval_mppi;
  req.mppi.method = "spline";
  req.mppi.samples = 32;
  req.mppi.knots = 5;
  req.length = 200;
  req.seed = 1;
  const Trajectory t = planner.rollout(req);
  ASSERT_EQ(t.length(), 200);
  EXPECT_GT(t.true_return(), 125.0);
  double upright = 0;
  for (int i = 150; i < 200; ++i) upright += t.features(2, i) / 50.0;
  EXPECT_GT(upright, 0.95);
  EXPECT_EQ(planner.counters().sim_steps, 200LL * 32 * req.mppi.horizon * cartpole()->spec().frame_skip);
}

TEST(SplinePlanner, BitIdenticalWithOneOrTwoThreadsAndKeepsItsPlanBetweenSteps) {
  RewardEnsemble ens(4, cartpole()->feature_dim(), 3);
  RolloutRequest req;
  req.ensemble = &ens;
  req.mppi = cartpole()->spec().train_mppi;
  req.mppi.method = "spline";
  req.mppi.samples = 40;  // a ragged last chunk
  req.mppi.knots = 3;
  req.length = 25;
  req.seed = 11;
  MppiPlanner one(cartpole(), 1), two(cartpole(), 2);
  const Trajectory a = one.rollout(req), b = two.rollout(req);
  ASSERT_EQ(a.length(), 25);
  EXPECT_TRUE((a.qpos.array() == b.qpos.array()).all());
  EXPECT_TRUE((a.actions.array() == b.actions.array()).all());
  // actions come from a smooth plan: consecutive actions differ far less than MPPI's per-step samples do
  double spline_jump = 0, mppi_jump = 0;
  RolloutRequest plain = req;
  plain.mppi.method = "mppi";
  const Trajectory c = one.rollout(plain);
  for (int i = 1; i < 25; ++i) {
    spline_jump += std::abs(a.actions(0, i) - a.actions(0, i - 1));
    mppi_jump += std::abs(c.actions(0, i) - c.actions(0, i - 1));
  }
  EXPECT_LT(spline_jump, mppi_jump);
}

TEST(SplinePlanner, SettingsAreChecked) {
  MppiSettings m;
  m.method = "spline";
  m.knots = 1;
  EXPECT_THROW(m.validate("p"), std::invalid_argument);
  m.knots = m.horizon + 1;
  EXPECT_THROW(m.validate("p"), std::invalid_argument);
  m.knots = 3;
  EXPECT_NO_THROW(m.validate("p"));
  m.method = "cem";
  try {
    m.validate("task.eval_mppi");
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("task.eval_mppi.method: unknown planner 'cem'"), std::string::npos) << e.what();
  }
}
