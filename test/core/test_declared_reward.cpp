// Declared ground-truth rewards (an expression in the task file): the built-in C++ rewards written as expressions give
// the same values, every quantity reads what MuJoCo computed, evaluation from several threads, and errors that name
// the bad quantity and its place in the expression.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <fstream>
#include <map>
#include <thread>

#include "task_testing.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/task.hpp"

using namespace hsbc;

namespace {
const std::string kConfig = HSBC_TEST_CONFIG_DIR;
TaskSpec spec(const std::string& name) { return load_task_file(kConfig + "/tasks/" + name + ".yaml"); }

TaskSpec declared(const std::string& task, const std::string& reward) {
  TaskSpec s = spec(task);
  s.true_reward.clear();
  s.true_reward_expression = load_declared_reward(kConfig + "/rewards/builtin_declared.yaml", reward);
  return s;
}

// A random state around the model's qpos0 (quaternions normalised), random velocities, then mj_forward.
void random_state(const Task& t, mjData* d, Rng& rng, double qspread, double vspread) {
  const mjModel* m = t.model();
  mj_resetData(m, d);
  for (int i = 0; i < m->nq; ++i) d->qpos[i] += qspread * rng.uniform(-1, 1);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = vspread * rng.uniform(-1, 1);
  for (int j = 0; j < m->njnt; ++j)
    if (m->jnt_type[j] == mjJNT_FREE) mju_normalize4(d->qpos + m->jnt_qposadr[j] + 3);
  mj_forward(m, d);
}


TaskSpec reacher_with(const std::string& expression) {
  TaskSpec s = spec("reacher");
  s.true_reward_expression = RewardExpressionSpec{};
  s.true_reward_expression.expression = expression;
  return s;
}
}  // namespace

TEST(DeclaredReward, BuiltInRewardsWrittenAsExpressionsMatchTheirCxxFunctions) {
  struct Case {
    const char* task;
    const char* reward;
    double qspread, vspread;
  };
  for (const Case& c : {Case{"cartpole", "cartpole_swingup", 3.2, 3.0}, Case{"walker", "walker_walk", 1.2, 2.0},
                        Case{"humanoid", "humanoid_standup", 0.8, 2.0}}) {
    SCOPED_TRACE(c.task);
    const Task builtin(spec(c.task));
    const Task decl(declared(c.task, c.reward));
    ASSERT_TRUE(decl.declared_reward());
    auto d = builtin.make_data();
    Rng rng(11);
    std::vector<double> u(builtin.nu());
    int informative = 0;
    double worst = 0;
    for (int i = 0; i < 500; ++i) {
      random_state(builtin, d.get(), rng, c.qspread, c.vspread);
      for (auto& a : u) a = rng.uniform(-1, 1);
      const double a = builtin.true_reward(d.get(), u.data()), b = decl.true_reward(d.get(), u.data());
      worst = std::max(worst, std::abs(a - b));
      ASSERT_NEAR(a, b, 1e-9) << "state " << i;
      if (a > 1e-3 && a < 0.999) ++informative;
    }
    EXPECT_GT(informative, 100) << "the random states should reach the rewards' graded range";
    std::printf("%s: largest difference %.3g over 500 random states\n", c.reward, worst);
  }
}

TEST(DeclaredReward, EveryQuantityReadsWhatMujocoComputed) {
  TaskSpec s = reacher_with(
      "qpos.shoulder + 10*qvel.elbow + 100*ctrl.elbow_motor + 1e3*sensor.tip_position.1 + 1e4*sensor.elbow_speed"
      " + 1e5*xpos.forearm.x + 1e6*com.forearm.y + 1e7*vel.forearm.x + 1e8*angvel.forearm.z + 1e9*xmat.forearm.xy"
      " + 1e10*site.fingertip.y + 1e11*geom.forearm.x + k");
  s.true_reward_expression.constants["k"] = 0.5;
  const Task t(s);
  const RewardExpression& r = *t.declared_reward();
  EXPECT_EQ(r.variables().size(), 12u);  // k is a constant, not a variable
  auto d = t.make_data();
  Rng rng(3);
  random_state(t, d.get(), rng, 1.0, 2.0);
  const double u[2] = {0.25, -0.75};
  const mjModel* m = t.model();
  const int fore = mj_name2id(m, mjOBJ_BODY, "forearm");
  mjtNum vel[6];
  mj_objectVelocity(m, d.get(), mjOBJ_BODY, fore, vel, 0);
  std::map<std::string, double> want{
      {"qpos.shoulder", d->qpos[0]},
      {"qvel.elbow", d->qvel[1]},
      {"ctrl.elbow_motor", -0.75},
      {"sensor.tip_position.1", d->sensordata[1]},
      {"sensor.elbow_speed", d->sensordata[3]},
      {"xpos.forearm.x", d->xpos[3 * fore]},
      {"com.forearm.y", d->xipos[3 * fore + 1]},
      {"vel.forearm.x", vel[3]},
      {"angvel.forearm.z", vel[2]},
      {"xmat.forearm.xy", d->xmat[9 * fore + 1]},
      {"site.fingertip.y", d->site_xpos[3 * mj_name2id(m, mjOBJ_SITE, "fingertip") + 1]},
      {"geom.forearm.x", d->geom_xpos[3 * mj_name2id(m, mjOBJ_GEOM, "forearm")]},
  };
  const std::vector<double> v = r.values(d.get(), u);
  ASSERT_EQ(v.size(), r.variables().size());
  for (size_t i = 0; i < v.size(); ++i) EXPECT_EQ(v[i], want.at(r.variables()[i])) << r.variables()[i];
  EXPECT_NEAR(d->sensordata[1], d->site_xpos[3 * mj_name2id(m, mjOBJ_SITE, "fingertip") + 1], 1e-12);
  EXPECT_NE(d->qvel[1], 0.0);
  double sum = 0.5, scale = 1;
  for (const char* name : {"qpos.shoulder", "qvel.elbow", "ctrl.elbow_motor", "sensor.tip_position.1", "sensor.elbow_speed",
                           "xpos.forearm.x", "com.forearm.y", "vel.forearm.x", "angvel.forearm.z", "xmat.forearm.xy",
                           "site.fingertip.y", "geom.forearm.x"}) {
    sum += scale * want.at(name);
    scale *= 10;
  }
  EXPECT_NEAR(t.true_reward(d.get(), u), sum, 1e-6 * std::abs(sum));
}

TEST(DeclaredReward, ShortNamesConstantsAndFunctions) {
  TaskSpec s = reacher_with("clip(a * gain, -1, 1) + hypot(3, 4) + atan2(1, 1) * 4 / pi + max(b, 2, -1) + (a > 0 ? 1 : 0)");
  s.true_reward_expression.quantities = {{"a", "qpos.shoulder"}, {"b", "qpos.elbow"}};
  s.true_reward_expression.constants = {{"gain", 10.0}};
  const Task t(s);
  auto d = t.make_data();
  const double u[2] = {0, 0};
  d->qpos[0] = 0.05, d->qpos[1] = -0.5;
  mj_forward(t.model(), d.get());
  EXPECT_NEAR(t.true_reward(d.get(), u), 0.5 + 5 + 1 + 2 + 1, 1e-12);
  d->qpos[0] = -0.3;
  mj_forward(t.model(), d.get());
  EXPECT_NEAR(t.true_reward(d.get(), u), -1 + 5 + 1 + 2 + 0, 1e-12);
  EXPECT_EQ(t.declared_reward()->quantities(), (std::vector<std::string>{"qpos.shoulder", "qpos.elbow"}));
}

TEST(DeclaredReward, ManyThreadsGetTheValuesOfOne) {
  const Task t(spec("reacher"));
  constexpr int kStates = 2000;
  std::vector<double> serial(kStates), threaded(kStates);
  auto run = [&](std::vector<double>& out, int first, int step) {
    auto d = t.make_data();
    for (int i = first; i < kStates; i += step) {
      Rng rng(mix_seed(5, i));
      random_state(t, d.get(), rng, 3.0, 3.0);
      const double u[2] = {rng.uniform(-1, 1), rng.uniform(-1, 1)};
      out[i] = t.true_reward(d.get(), u);
    }
  };
  run(serial, 0, 1);
  std::vector<std::thread> pool;
  for (int k = 0; k < 4; ++k) pool.emplace_back([&, k] { run(threaded, k, 4); });
  for (auto& th : pool) th.join();
  EXPECT_EQ(serial, threaded);
  EXPECT_GT(*std::max_element(serial.begin(), serial.end()), 0.5);
}

TEST(DeclaredReward, ErrorsNameTheQuantityAndWhereItIs) {
  std::string msg = hsbc_test::refusal(reacher_with("1 + cos(qpos.elbw)"));
  EXPECT_NE(msg.find("task.true_reward.expression"), std::string::npos) << msg;
  EXPECT_NE(msg.find("qpos.elbw"), std::string::npos) << msg;
  EXPECT_NE(msg.find("no joint named 'elbw'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("position 8"), std::string::npos) << msg;

  msg = hsbc_test::refusal(reacher_with("2 * (qpos.elbow + 1"));
  EXPECT_NE(msg.find("task.true_reward.expression"), std::string::npos) << msg;
  EXPECT_NE(msg.find("position"), std::string::npos) << msg;

  // a misspelt function is named as such; each message gives its position once
  msg = hsbc_test::refusal(reacher_with("1 + expo(qpos.elbow)"));
  EXPECT_NE(msg.find("'expo' is not a function (functions: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("clip"), std::string::npos) << msg;
  EXPECT_NE(msg.find("at position 8"), std::string::npos) << msg;
  for (const std::string e : {"1 + expo(qpos.elbow)", "qpos.elbow +", "clip(qpos.elbow, 0)", "2 * (qpos.elbow + 1"}) {
    msg = hsbc_test::refusal(reacher_with(e));
    const auto first = msg.find("position");
    ASSERT_NE(first, std::string::npos) << msg;
    EXPECT_EQ(msg.find("position", first + 1), std::string::npos) << e << " -> " << msg;
  }

  msg = hsbc_test::refusal(reacher_with("speed * 2"));
  EXPECT_NE(msg.find("'speed'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown name"), std::string::npos) << msg;
  EXPECT_NE(msg.find("position 0"), std::string::npos) << msg;

  for (const auto& c : std::vector<std::pair<std::string, std::string>>{
           {"torque.elbow", "unknown quantity kind 'torque'"},
           {"site.fingertip.w", "x, y or z"},
           {"xmat.forearm.zq", "two of x, y, z"},
           {"ctrl.elbow", "no actuator named 'elbow'"},
           {"sensor.tip_position", "has 3 values"},
           {"sensor.tip_position.3", "values 0..2"},
           {"vel.hand.x", "no body named 'hand'"},
           {"geom.target.x", "no geom named 'target'"}}) {
    msg = hsbc_test::refusal(reacher_with("1 + " + c.first));
    EXPECT_NE(msg.find(c.first), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.second), std::string::npos) << msg;
    EXPECT_NE(msg.find("position 4"), std::string::npos) << msg;
  }

  TaskSpec s = reacher_with("tip * 2");
  s.true_reward_expression.quantities = {{"tip", "site.fingertip"}};
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("task.true_reward.quantities.tip"), std::string::npos) << msg;

  s = spec("reacher");
  s.true_reward = "cartpole_swingup";
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("not both"), std::string::npos) << msg;

  // a multi-coordinate joint needs its coordinate; an acceleration-stage sensor is refused
  TaskSpec h = spec("humanoid");
  h.true_reward.clear();
  h.true_reward_expression.expression = "qpos.root";
  msg = hsbc_test::refusal(h);
  EXPECT_NE(msg.find("has 7 coordinates"), std::string::npos) << msg;
  h.true_reward_expression.expression = "qpos.root.2 + qvel.root.5";
  EXPECT_NO_THROW(Task{h});
}

TEST(DeclaredReward, TaskFileWithADeclaredRewardLoadsAndBadBlocksAreRefused) {
  const Task t(spec("reacher"));
  ASSERT_TRUE(t.has_true_reward());
  ASSERT_TRUE(t.declared_reward());
  auto d = t.make_data();
  mj_forward(t.model(), d.get());
  const double u[2] = {0, 0};
  const double r0 = t.true_reward(d.get(), u);
  EXPECT_GT(r0, 0.0);
  EXPECT_LT(r0, 0.1);  // the stretched arm is far from the target
  // put the fingertip on the target: the reward is 1 without effort
  const mjModel* m = t.model();
  const double gx = 0.05, gy = 0.18, l = 0.12, dd = std::hypot(gx, gy);
  const double elbow = std::acos((dd * dd - 2 * l * l) / (2 * l * l));
  d->qpos[0] = std::atan2(gy, gx) - elbow / 2;
  d->qpos[1] = elbow;
  mj_forward(m, d.get());
  EXPECT_NEAR(t.true_reward(d.get(), u), 1.0, 1e-9);

  const std::string dir = ::testing::TempDir();
  auto load_with = [&](const std::string& block) -> std::string {
    const std::string p = dir + "/bad_reward_task.yaml";
    std::ofstream(p) << "name: r\nmodel_file: " << kConfig << "/../models/reacher.xml\nfeatures:\n  - {type: ctrl}\n"
                     << block;
    try {
      load_task_file(p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(load_with("true_reward: {quantities: {a: qpos.elbow}}\n").find("task.true_reward.expression: missing"),
            std::string::npos);
  EXPECT_NE(load_with("true_reward: {expression: '1', weights: [1]}\n").find("task.true_reward.weights: unknown key"),
            std::string::npos);
  EXPECT_NE(load_with("true_reward: [1, 2]\n").find("task.true_reward"), std::string::npos);
  EXPECT_EQ(load_with("true_reward: {expression: 'qpos.elbow^2'}\n"), "");
}
