// Tasks: features and ground-truth rewards on known states, action mapping, bad models and feature specs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>

#include "task_testing.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/rollout_provider.hpp"
#include "hsbc_alignment/core/task.hpp"

using namespace hsbc;

namespace {
TaskSpec spec(const std::string& name) { return load_task_file(std::string(HSBC_TEST_CONFIG_DIR) + "/tasks/" + name + ".yaml"); }


std::string write_tmp(const std::string& name, const std::string& text) {
  const std::string p = ::testing::TempDir() + name;
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(Task, CartpoleFeaturesAndRewardOnKnownStates) {
  Task t(spec("cartpole"));
  ASSERT_EQ(t.feature_dim(), 6);
  EXPECT_EQ(t.feature_names(),
            (std::vector<std::string>{"qpos:slider", "sin:hinge", "cos:hinge", "qvel:slider", "qvel:hinge", "ctrl:slide"}));
  auto d = t.make_data();
  d->qpos[0] = 0.5;   // slider
  d->qpos[1] = 0.3;   // hinge
  d->qvel[0] = -1.0;
  d->qvel[1] = 2.0;
  mj_forward(t.model(), d.get());
  const double u = 0.25;
  float f[6];
  t.features(d.get(), &u, f);
  EXPECT_FLOAT_EQ(f[0], 0.5f);
  EXPECT_FLOAT_EQ(f[1], static_cast<float>(std::sin(0.3)));
  EXPECT_FLOAT_EQ(f[2], static_cast<float>(std::cos(0.3)));
  EXPECT_FLOAT_EQ(f[3], -1.0f);
  EXPECT_FLOAT_EQ(f[4], 2.0f);
  EXPECT_FLOAT_EQ(f[5], 0.25f);
  const double expected = (std::cos(0.3) + 1) / 2 * std::exp(-0.25) * (4 + std::exp(-4 * 0.0625)) / 5 *
                          (1 + std::exp(-0.5 * 4.0)) / 2;
  EXPECT_NEAR(t.true_reward(d.get(), &u), expected, 1e-12);
  // upright, centred, still, no effort: the maximum 1; hanging down: 0
  mju_zero(d->qpos, 2);
  mju_zero(d->qvel, 2);
  mj_forward(t.model(), d.get());
  const double zero = 0;
  EXPECT_NEAR(t.true_reward(d.get(), &zero), 1.0, 1e-12);
  d->qpos[1] = M_PI;
  mj_forward(t.model(), d.get());
  EXPECT_NEAR(t.true_reward(d.get(), &zero), 0.0, 1e-12);
}

TEST(Task, CartpoleSettingsAndStartState) {
  Task t(spec("cartpole"));
  EXPECT_DOUBLE_EQ(t.model()->opt.timestep, 0.01);
  EXPECT_EQ(t.model()->opt.integrator, mjINT_EULER);
  EXPECT_TRUE(t.model()->opt.disableflags & mjDSBL_CONTACT);
  auto d = t.make_data();
  Rng rng(1);
  double mean_th = 0;
  for (int i = 0; i < 200; ++i) {
    t.reset(d.get(), rng);
    mean_th += d->qpos[1] / 200;
    EXPECT_NEAR(d->qpos[1], M_PI, 0.06);
    EXPECT_NEAR(d->qpos[0], 0.0, 0.06);
  }
  EXPECT_NEAR(mean_th, M_PI, 0.005);
}

// A planner node checks the learner's task by its fingerprint: equal for the same task loaded twice, different for
// any change a trajectory depends on.
TEST(Task, FingerprintTellsTasksApart) {
  const TaskSpec base = spec("cartpole");
  const std::string f = task_fingerprint(Task(base));
  EXPECT_EQ(f.size(), 16u);
  EXPECT_EQ(f, task_fingerprint(Task(base)));
  TaskSpec s = base;
  s.frame_skip = 4;
  EXPECT_NE(task_fingerprint(Task(s)), f) << "frame skip";
  s = base;
  s.timestep = 0.005;
  EXPECT_NE(task_fingerprint(Task(s)), f) << "timestep";
  s = base;
  s.start_qpos_noise = 0.02;
  EXPECT_NE(task_fingerprint(Task(s)), f) << "start state";
  s = base;
  s.features.pop_back();
  EXPECT_NE(task_fingerprint(Task(s)), f) << "features";
  s = base;
  s.features[0].scale = 0.5;
  EXPECT_NE(task_fingerprint(Task(s)), f) << "a feature's scale";
  s = base;
  s.features[0].scale = 1.0;  // the default, said: the task of earlier checkpoints
  s.train_length = 77;  // a session setting, sent with each request: not part of the task's identity
  EXPECT_EQ(task_fingerprint(Task(s)), f);
  EXPECT_NE(task_fingerprint(Task(spec("walker"))), f);
}

TEST(Task, StepMapsActionsToControlRangeAndAdvancesFrameSkip) {
  Task t(spec("cartpole"));
  auto d = t.make_data();
  Rng rng(1);
  t.reset(d.get(), rng);
  const double u = 2.0;  // clipped to 1
  float f[6];
  double r = -1;
  ASSERT_TRUE(t.step(d.get(), &u, f, &r));
  EXPECT_DOUBLE_EQ(d->ctrl[0], 1.0);
  EXPECT_FLOAT_EQ(f[5], 2.0f);  // the feature is the action as given; the actuator saw the clipped one
  EXPECT_NEAR(d->time, 0.05, 1e-12);  // 5 x 0.01
  EXPECT_GE(r, 0.0);
  EXPECT_GT(d->qvel[0], 0.0);  // pushed right
}

TEST(Task, WalkerFeaturesAndReward) {
  Task t(spec("walker"));
  EXPECT_EQ(t.feature_dim(), 23);  // 8 positions (no root x), 9 velocities, 6 controls
  EXPECT_EQ(t.feature_names()[0], "qpos:rootz");
  auto d = t.make_data();
  mj_resetData(t.model(), d.get());
  const int vx = t.model()->jnt_dofadr[mj_name2id(t.model(), mjOBJ_JOINT, "rootx")];
  d->qvel[vx] = 1.5;
  d->qvel[3] = 50.0;  // a joint velocity beyond the clip
  mj_forward(t.model(), d.get());
  std::vector<double> u(6, 0.0);
  EXPECT_NEAR(t.true_reward(d.get(), u.data()), 1.0, 1e-12);  // standing upright, vx clipped to 1
  std::vector<float> f(23);
  t.features(d.get(), u.data(), f.data());
  EXPECT_FLOAT_EQ(f[8 + 3], 10.0f);  // clipped to +-10
  d->qvel[vx] = -0.5;
  EXPECT_NEAR(t.true_reward(d.get(), u.data()), 0.0, 1e-12);

  // a scale multiplies its group's values after the clip, and only its group's
  TaskSpec scaled = spec("walker");
  ASSERT_EQ(scaled.features[1].type, "qvel");
  scaled.features[1].scale = 0.1;
  Task ts(scaled);
  std::vector<float> g(23);
  d->qvel[vx] = 1.5;
  d->qvel[4] = -2.5;
  mj_forward(t.model(), d.get());
  t.features(d.get(), u.data(), f.data());
  ts.features(d.get(), u.data(), g.data());
  for (int i = 0; i < 23; ++i) {
    const bool velocity = i >= 8 && i < 17;
    EXPECT_FLOAT_EQ(g[i], velocity ? static_cast<float>(0.1 * f[i]) : f[i]) << ts.feature_names()[i];
  }
  EXPECT_FLOAT_EQ(g[8 + 3], 1.0f);   // 50 clipped to 10, then scaled
  EXPECT_FLOAT_EQ(g[8 + 4], -0.25f);
  EXPECT_EQ(ts.feature_names(), t.feature_names());
}

TEST(Task, HumanoidFromDebianSamples) {
  Task t(spec("humanoid"));
  EXPECT_EQ(t.nu(), 21);
  EXPECT_EQ(t.feature_dim(), (t.nq() - 2) + t.nv() + t.nu());
  auto d = t.make_data();
  Rng rng(2);
  t.reset(d.get(), rng);
  std::vector<double> u(t.nu(), 0.0);
  const double lying = t.true_reward(d.get(), u.data());
  EXPECT_LT(lying, 0.35);  // starts on the ground
  mj_resetData(t.model(), d.get());  // qpos0 is standing
  mj_forward(t.model(), d.get());
  EXPECT_GT(t.true_reward(d.get(), u.data()), 0.9);
}

TEST(Task, UnstableSimulationIsReportedNotFatal) {
  const std::string xml = write_tmp("unstable.xml", R"(<mujoco><option timestep="0.01"/>
    <worldbody><body><joint name="j" type="slide" axis="1 0 0"/><geom size=".1" mass="1e-9"/></body></worldbody>
    <actuator><motor joint="j" gear="1e15"/></actuator></mujoco>)");
  TaskSpec s = spec("cartpole");
  s.model_file = xml;
  s.features = {FeatureSpec{"qpos", {}, {}, 0}, FeatureSpec{"ctrl", {}, {}, 0}};
  s.true_reward.clear();
  s.start_qpos.clear();
  s.camera = CameraSpec{};  // cartpole's names a camera of its own model
  Task t(s);
  auto d = t.make_data();
  Rng rng(1);
  t.reset(d.get(), rng);
  const double u = 1.0;
  bool ok = true;
  for (int i = 0; i < 20 && ok; ++i) ok = t.step(d.get(), &u, nullptr, nullptr);
  EXPECT_FALSE(ok);
}

TEST(Task, BadModelFilesNameTheFile) {
  TaskSpec s = spec("cartpole");
  s.model_file = "/nonexistent/cartpole.xml";
  std::string msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("task.model_file"), std::string::npos) << msg;
  EXPECT_NE(msg.find("/nonexistent/cartpole.xml"), std::string::npos) << msg;
  s.model_file = write_tmp("malformed.xml", "<mujoco><worldbody><body></worldbody>");
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("malformed.xml"), std::string::npos) << msg;
}

TEST(Task, BadFeaturesNameTheField) {
  TaskSpec s = spec("cartpole");
  s.features.push_back(FeatureSpec{"joint_torque", {}, {}, 0});
  std::string msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("task.features[4].type"), std::string::npos) << msg;
  EXPECT_NE(msg.find("joint_torque"), std::string::npos) << msg;
  s = spec("cartpole");
  s.features[0].names = {"no_such_joint"};
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("no_such_joint"), std::string::npos) << msg;
  s = spec("cartpole");
  s.features[1].names = {"slider"};  // sincos of a slide joint
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("not a hinge"), std::string::npos) << msg;
  s = spec("cartpole");
  s.features[0].names = {"slider[0:3]"};
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
  for (double scale : {0.0, -0.1, HUGE_VAL, std::nan("")}) {
    s = spec("cartpole");
    s.features[2].scale = scale;
    msg = hsbc_test::refusal(s);
    EXPECT_EQ(msg.rfind("task.features[2].scale: must be finite and > 0", 0), 0u) << msg;
  }
  s = spec("cartpole");
  s.true_reward = "no_such_reward";
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("task.true_reward"), std::string::npos) << msg;
}

// What a model brought from elsewhere may look like: an unnamed joint, its own timestep, a camera or body the task
// names wrongly, a start outside a joint's range, feature keys that mean nothing for their type.
TEST(Task, OwnModelsAreReadAsTheyAreAndMisfitsNamed) {
  TaskSpec s;
  s.name = "own";
  s.model_file = write_tmp("own.xml", R"(<mujoco><compiler angle="radian"/><option timestep="0.004"/><worldbody>
      <body name="arm"><joint name="hinge" type="hinge" axis="0 1 0" range="-1 1" limited="true"/><geom size="0.1"/>
        <body pos="0 0 -0.3"><joint type="slide" axis="1 0 0"/><geom size="0.05"/></body></body></worldbody>
      <actuator><motor joint="hinge" ctrlrange="0 1" ctrllimited="true"/></actuator></mujoco>)");
  s.features = {FeatureSpec{"qpos", {}, {}, 0}, FeatureSpec{"qvel", {}, {}, 0}, FeatureSpec{"ctrl", {}, {}, 0}};
  {
    const Task t(s);
    EXPECT_EQ(t.feature_names(), (std::vector<std::string>{"qpos:hinge", "qpos:joint#1", "qvel:hinge", "qvel:joint#1",
                                                           "ctrl:0"}));
    EXPECT_DOUBLE_EQ(t.model()->opt.timestep, 0.004);  // no timestep in the task: the model's
  }
  s.features[0].exclude = {"hinge"};
  EXPECT_EQ(Task(s).feature_names()[0], "qpos:joint#1");
  s.features[0].exclude.clear();

  struct Case {
    std::function<void(TaskSpec&)> change;
    std::string field, what;
  };
  for (const auto& c : std::vector<Case>{
           {[](TaskSpec& t) { t.camera.camera = "top"; }, "task.camera.camera", "no camera named 'top'"},
           {[](TaskSpec& t) { t.camera.track_body = "torso"; }, "task.camera.track_body", "no body named 'torso'"},
           {[](TaskSpec& t) { t.start_qpos = {{"hinge", {1.5}}}; }, "task.start.qpos.hinge",
            "1.5 is outside its range [-1, 1] (radians"},
           {[](TaskSpec& t) { t.start_qpos = {{"hinge", {0.1, 0.2}}}; }, "task.start.qpos.hinge", "takes 1 value"},
           {[](TaskSpec& t) { t.features[2].clip = 3; }, "task.features[2].clip", "only qvel, body_vel and sensor"},
           {[](TaskSpec& t) { t.features[2].exclude = {"hinge"}; }, "task.features[2].exclude", "only qpos and qvel"},
           {[](TaskSpec& t) { t.features[0].names = {"hinge", "hinge"}; }, "task.features[0].names",
            "'hinge' is listed twice"},
           {[](TaskSpec& t) { t.features[0].names = {"hinge[0:2]"}; }, "task.features[0].names",
            "out of range (the joint has 1 coordinate: [0:1])"}}) {
    TaskSpec bad = s;
    c.change(bad);
    const std::string msg = hsbc_test::refusal(bad);
    EXPECT_EQ(msg.rfind(c.field + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(c.what), std::string::npos) << msg;
  }
  s.start_qpos = {{"hinge", {0.9}}};  // inside the range
  EXPECT_NO_THROW(Task{s});
}

// A task that leaves its camera (or some of its fields) out sees the model as MuJoCo's viewer opens it: the model's
// centre and extent, the azimuth and elevation of its <visual><global>; what the task gives wins, field by field.
TEST(Task, CameraFieldsLeftOutFrameTheModel) {
  const std::string model = write_tmp("framed.xml", R"(<mujoco><visual><global azimuth="30" elevation="-60"/></visual>
      <worldbody><body pos="2 1 0.5"><joint type="hinge" axis="0 1 0"/><geom size="0.2"/>
        <body pos="0 0 -1"><joint name="j" type="hinge" axis="0 1 0"/><geom size="0.2"/></body></body></worldbody>
      <actuator><motor joint="j"/></actuator></mujoco>)");
  const std::string head = "name: framed\nmodel_file: " + model + "\nfeatures: [{type: qpos}]\n";
  const Task none(load_task_file(write_tmp("framed.yaml", head)));
  const mjModel* m = none.model();
  const CameraSpec::View v = none.spec().camera.view(m);
  EXPECT_NEAR(v.lookat[0], m->stat.center[0], 1e-6);
  EXPECT_NEAR(v.lookat[2], m->stat.center[2], 1e-6);
  EXPECT_NEAR(v.lookat[0], 2.0, 0.1) << "the centre of the model's bodies";
  EXPECT_NEAR(v.lookat[2], 0.0, 0.2);
  EXPECT_NEAR(v.distance, 1.5 * m->stat.extent, 1e-6);
  EXPECT_GT(v.distance, 1.0) << "far enough to see a model over 1 m tall";
  EXPECT_DOUBLE_EQ(v.azimuth, 30);
  EXPECT_DOUBLE_EQ(v.elevation, -60);

  const Task some(load_task_file(write_tmp("framed2.yaml", head + "camera: {elevation: -90, lookat: [0, 0, 1]}\n")));
  const CameraSpec::View w = some.spec().camera.view(some.model());
  EXPECT_DOUBLE_EQ(w.elevation, -90);
  EXPECT_DOUBLE_EQ(w.lookat[0], 0);
  EXPECT_DOUBLE_EQ(w.lookat[2], 1);
  EXPECT_NEAR(w.distance, v.distance, 1e-9) << "not given: the model's";
  EXPECT_DOUBLE_EQ(w.azimuth, 30);

  for (const auto& [block, field] : std::vector<std::pair<std::string, std::string>>{
           {"{lookat: [0, 1]}", "task.camera.lookat"}, {"{distance: 0}", "task.camera.distance"},
           {"{elevation: -100}", "task.camera.elevation"}, {"{distance: near}", "task.camera.distance"}}) {
    try {
      Task bad(load_task_file(write_tmp("framed3.yaml", head + "camera: " + block + "\n")));
      ADD_FAILURE() << block << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << block << ": " << e.what();
    }
  }
}

// A model's own sensors as features: taken where the rest are (after mj_step1), relative frames kept, slices and
// clipping as for joints, acceleration-stage sensors refused since they are not computed yet there.
TEST(Task, SensorFeaturesReadTheModelsSensors) {
  TaskSpec s;
  s.name = "sensors";
  s.model_file = write_tmp("sensors.xml", R"(<mujoco><option timestep="0.01"/><worldbody>
      <site name="goal" pos="0.3 0 0.5"/>
      <body name="arm" pos="0 0 0.5"><joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/><site name="tip" pos="0.4 0 0"/></body></worldbody>
      <actuator><motor name="m" joint="hinge" gear="2" ctrlrange="-1 1" ctrllimited="true"/></actuator>
      <sensor><framepos name="tip_to_goal" objtype="site" objname="tip" reftype="site" refname="goal"/>
        <jointvel name="w" joint="hinge"/><touch name="contact" site="tip"/></sensor></mujoco>)");
  s.features = {FeatureSpec{"sensor", {"tip_to_goal[0"}, {}, 0}};
  std::string msg = hsbc_test::refusal(s);
  EXPECT_EQ(msg.rfind("task.features[0].names: malformed value slice 'tip_to_goal[0'", 0), 0u) << msg;
  s.features = {FeatureSpec{"sensor", {"tip_to_goal[1:4]"}, {}, 0}};
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("out of range (the sensor has 3 values: [0:3])"), std::string::npos) << msg;
  s.features = {FeatureSpec{"sensor", {}, {}, 0}};  // every sensor: the touch sensor is refused
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("sensor 'contact' is computed at the acceleration stage"), std::string::npos) << msg;
  EXPECT_NE(msg.find("list them in names"), std::string::npos) << msg;
  s.features = {FeatureSpec{"sensor", {"nope"}, {}, 0}};
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("no sensor named 'nope'"), std::string::npos) << msg;

  s.features = {FeatureSpec{"sensor", {"tip_to_goal[0]", "tip_to_goal[2]"}, {}, 0}, FeatureSpec{"sensor", {"w"}, {}, 0.5}};
  const Task t(s);
  ASSERT_EQ(t.feature_names(), (std::vector<std::string>{"sensor:tip_to_goal[0]", "sensor:tip_to_goal[2]", "sensor:w"}));
  auto d = t.make_data();
  Rng rng(3);
  t.reset(d.get(), rng);
  const double u = 1.0;
  float f[3];
  double r;
  for (int i = 0; i < 30; ++i) t.step(d.get(), &u, nullptr, &r);
  // a step's features are those of the state it starts from: d's state now, here by hand (rotation about y by th
  // takes the arm's x axis to (cos th, 0, -sin th); the goal's frame is the world's, 0.3 m along x from the hinge)
  const double th = d->qpos[0], w = d->qvel[0];
  t.step(d.get(), &u, f, &r);
  EXPECT_NEAR(f[0], 0.4 * std::cos(th) - 0.3, 1e-5);
  EXPECT_NEAR(f[1], -0.4 * std::sin(th), 1e-5);
  EXPECT_GT(std::abs(w), 0.5);  // the clip acts
  EXPECT_FLOAT_EQ(f[2], static_cast<float>(std::clamp(w, -0.5, 0.5)));
}

// Actuators with an activation state (muscles, dyntype filter or integrator): their activations as features and
// in a declared reward; a stateless actuator named for one is refused.
TEST(Task, ActivationsAsFeaturesAndInDeclaredRewards) {
  TaskSpec s;
  s.name = "activations";
  s.model_file = write_tmp("activations.xml", R"(<mujoco><option timestep="0.01"/><worldbody>
      <body><joint name="hinge" type="hinge" axis="0 1 0" damping="1"/><geom size="0.1"/></body></worldbody>
      <actuator><motor name="plain" joint="hinge" ctrlrange="-1 1" ctrllimited="true"/>
        <general name="filt" joint="hinge" dyntype="filter" dynprm="0.1" ctrlrange="-1 1" ctrllimited="true"/>
        <general name="integ" joint="hinge" dyntype="integrator" ctrlrange="0 1" ctrllimited="true"/></actuator></mujoco>)");
  s.features = {FeatureSpec{"act", {"plain"}, {}, 0}};
  std::string msg = hsbc_test::refusal(s);
  EXPECT_EQ(msg.rfind("task.features[0].names: actuator 'plain' has no activation state", 0), 0u) << msg;
  s.features = {FeatureSpec{"act", {}, {}, 0}};
  s.true_reward_expression.expression = "act.plain";
  msg = hsbc_test::refusal(s);
  EXPECT_NE(msg.find("'act.plain': actuator 'plain' has no activation state"), std::string::npos) << msg;

  s.true_reward_expression.expression = "act.filt + 10 * act.integ";
  const Task t(s);
  ASSERT_EQ(t.feature_names(), (std::vector<std::string>{"act:filt", "act:integ"}));
  auto d = t.make_data();
  Rng rng(1);
  t.reset(d.get(), rng);
  const double u[3] = {0.0, 1.0, 1.0};  // filt's control 1, integ's 1 (its range's top)
  float f[2];
  double r = 0;
  for (int i = 0; i < 20; ++i) {
    const double filt = d->act[0], integ = d->act[1];  // a step's features and reward: those of its start
    t.step(d.get(), u, f, &r);
    EXPECT_FLOAT_EQ(f[0], static_cast<float>(filt));
    EXPECT_FLOAT_EQ(f[1], static_cast<float>(integ));
    EXPECT_DOUBLE_EQ(r, filt + 10 * integ);
  }
  EXPECT_GT(d->act[0], 0.5);   // the filter follows its control 1 with time constant 0.1 s: 1 - exp(-2) after 0.2 s
  EXPECT_NEAR(d->act[1], 0.2, 1e-9);  // the integrator sums 1 for 0.2 s
}

TEST(Task, UserRewardsRegisterByName) {
  RewardRegistry::instance().add("test_slider_position", [](const mjModel*) {
    return [](const mjData* d, const double*) { return d->qpos[0]; };
  });
  TaskSpec s = spec("cartpole");
  s.true_reward = "test_slider_position";
  Task t(s);
  auto d = t.make_data();
  d->qpos[0] = 0.7;
  mj_forward(t.model(), d.get());
  const double u = 0;
  EXPECT_DOUBLE_EQ(t.true_reward(d.get(), &u), 0.7);
}
