// The README's "Bring your own robot" steps on its example (config/tasks/reacher.yaml, models/reacher.xml): check the
// task file, refuse a broken one with the reason, run a session with a synthetic teacher. The session answered by
// people is the rostest no_reward_session.test.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "run_command.hpp"

namespace {
const std::string kConfig = HSBC_TEST_CONFIG_DIR;
const std::string kTask = HSBC_TASK_EXE;

std::string read(const std::string& path) {
  std::ifstream f(path);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// the example task file with one line replaced
std::string broken_copy(const std::string& from, const std::string& to) {
  std::string text = read(kConfig + "/tasks/reacher.yaml");
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  const std::string rel = "../../models/";  // the copy lives elsewhere: the model by its absolute path
  if (text.find(rel) != std::string::npos) text.replace(text.find(rel), rel.size(), kConfig + "/../models/");
  const std::string path = ::testing::TempDir() + "/broken_reacher.yaml";
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST(BringYourOwnRobot, CheckPrintsWhatASessionWillSee) {
  const RunResult r = run_command(kTask + " check reacher");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* want : {"task 'reacher'", "nq 2, nv 2, nu 2", "0.02 s a control step", "shoulder_motor", "elbow_motor",
                           "joint shoulder", "features (the learned reward's input, 8)", "sin:shoulder", "ctrl:elbow_motor",
                           "ground-truth reward: declared", "site.fingertip.x", "reward at the start state",
                           "200 control steps, stable", "clips' camera: the model's camera 'top'", "ok: task 'reacher' is ready"})
    EXPECT_NE(r.output.find(want), std::string::npos) << want << " in\n" << r.output;
  // by path too, and the same for a task without a reward
  const std::string no_reward = broken_copy("true_reward:", "unused_reward:");
  RunResult n = run_command(kTask + " check " + no_reward);
  EXPECT_EQ(n.status, 1) << n.output;  // the stray block is an unknown key
  EXPECT_NE(n.output.find("task.unused_reward: unknown key"), std::string::npos) << n.output;
  std::string text = read(no_reward);
  text = text.substr(0, text.find("unused_reward:")) + text.substr(text.find("train_length:"));
  std::ofstream(no_reward) << text;
  n = run_command(kTask + " check " + no_reward);
  EXPECT_EQ(n.status, 0) << n.output;
  EXPECT_NE(n.output.find("ground-truth reward: none"), std::string::npos) << n.output;
  EXPECT_NE(n.output.find("answered by people"), std::string::npos) << n.output;
  std::remove(no_reward.c_str());
}

// The first step with a model and nothing else: init writes a task file that check accepts as it is.
TEST(BringYourOwnRobot, InitWritesATaskFileThatChecks) {
  const std::string dir = ::testing::TempDir();
  const std::string yaml = dir + "/humanoid_init.yaml";
  std::remove(yaml.c_str());
  RunResult r = run_command(kTask + " init /usr/share/mujoco/model/humanoid/humanoid.xml --out " + yaml);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string text = read(yaml);
  for (const char* want : {"name: \"humanoid\"", "frame_skip: 4", "0.005 s x 4 = 0.02 s", "{type: qpos, exclude: [\"root\"]}",
                           "{type: body_upright, names: [\"torso\"]}", "{type: ctrl}", "camera: {track_body: \"torso\"}"})
    EXPECT_NE(text.find(want), std::string::npos) << want << " in\n" << text;
  r = run_command(kTask + " check " + yaml + " --steps 20");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("qpos:abdomen_z"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("qpos:root"), std::string::npos) << "the floating base's position is not a feature";
  EXPECT_NE(r.output.find("answered by people"), std::string::npos) << r.output;
  r = run_command(kTask + " init /usr/share/mujoco/model/humanoid/humanoid.xml --out " + yaml);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("exists: not overwritten"), std::string::npos) << r.output;
  std::remove(yaml.c_str());

  // printed, for a fixed-base model, under a name of one's own; the reacher's hinges all turn about z: seen from above
  r = run_command(kTask + " init " + kConfig + "/../models/reacher.xml --name arm");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("name: \"arm\"\n"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("  - {type: qpos}"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\ncamera: {elevation: -90}"), std::string::npos) << "a planar arm: the view from above";
  EXPECT_EQ(r.output.find("{type: act}"), std::string::npos) << "the reacher's motors have no activation";
  // the cart-pole's pole swings about y: not planar in x-y, so the model's framing
  r = run_command(kTask + " init " + kConfig + "/../models/cartpole.xml");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("# camera:"), std::string::npos) << "no floating base, not planar in x-y: the model's framing";
  EXPECT_EQ(r.output.find("\ncamera:"), std::string::npos) << r.output;
  // Debian's muscle arm: its hinges turn about z too, and its muscles' activations are features; check accepts it
  const std::string arm = dir + "/arm26_init.yaml";
  std::remove(arm.c_str());
  r = run_command(kTask + " init /usr/share/mujoco/model/tendon_arm/arm26.xml --out " + arm);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string arm_text = read(arm);
  for (const char* want : {"  - {type: act}", "\ncamera: {elevation: -90}"})
    EXPECT_NE(arm_text.find(want), std::string::npos) << want << " in\n" << arm_text;
  r = run_command(kTask + " check " + arm + " --steps 20");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("act:SF"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("elevation -90 (lookat and distance: the model's framing)"), std::string::npos) << r.output;
  std::remove(arm.c_str());

  std::ofstream(dir + "/still.xml") << "<mujoco><worldbody><body><joint/><geom size='0.1'/></body></worldbody></mujoco>";
  r = run_command(kTask + " init " + dir + "/still.xml");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("has no actuators"), std::string::npos) << r.output;
}

// What people will see of the robot before any session: the random steps as a clip, through the task's camera.
TEST(BringYourOwnRobot, CheckRendersTheRandomStepsAsAClip) {
  const std::string gif = ::testing::TempDir() + "/reacher_check.gif";
  std::remove(gif.c_str());
  RunResult r = run_command(kTask + " check reacher --steps 30 --clip " + gif);
  ASSERT_EQ(r.status, 0) << r.output;
  // 20 frames a second of 0.02 s steps: every 3rd of the 31 states
  EXPECT_NE(r.output.find("clip: " + gif + " (11 frames, 30 control steps)"), std::string::npos) << r.output;
  EXPECT_EQ(read(gif).substr(0, 6), "GIF89a");
  std::remove(gif.c_str());
  r = run_command(kTask + " check reacher --clip " + ::testing::TempDir() + "/reacher.avi");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--clip needs a .gif or .mp4 file"), std::string::npos) << r.output;
}

// Features a learned reward can do nothing with, or that swamp the others: flagged, and the task still passes.
TEST(BringYourOwnRobot, CheckWarnsOfConstantAndUnscaledFeatures) {
  const std::string dir = ::testing::TempDir();
  std::ofstream(dir + "/lint.xml") << R"(<mujoco><worldbody><body name="base" pos="0 0 1"><geom size="0.1"/></body>
      <body name="wheel"><joint name="spin" type="hinge" axis="0 0 1" damping="0.001"/>
        <geom type="cylinder" size="0.2 0.05" mass="0.01"/></body></worldbody>
      <actuator><motor name="m" joint="spin" gear="50"/></actuator></mujoco>)";
  const std::string yaml = dir + "/lint.yaml";
  std::ofstream(yaml) << "name: lint\nmodel_file: lint.xml\nfeatures:\n  - {type: qvel}\n  - {type: body_z, names: [base]}\n"
                         "  - {type: ctrl}\n";
  RunResult r = run_command(kTask + " check " + yaml);
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("warning: features constant over the random steps (they cannot tell states apart): body_z:base\n"),
            std::string::npos) << r.output;
  EXPECT_NE(r.output.find("beyond +-100 over the random steps"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("qvel:spin ("), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("each entry's largest |value|: [0] qvel "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(", [1] body_z 1, [2] ctrl "), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("ctrl:m"), r.output.rfind("ctrl:m")) << "the actions vary and stay in [-1, 1]: not flagged";
  // clipped, the velocity is no longer flagged
  std::ofstream(yaml) << "name: lint\nmodel_file: lint.xml\nfeatures:\n  - {type: qvel, clip: 10}\n  - {type: ctrl}\n";
  r = run_command(kTask + " check " + yaml);
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find("warning:"), std::string::npos) << r.output;
  // or scaled down to the others' size, likewise; a scale that is no number > 0 is refused, naming the entry
  std::ofstream(yaml) << "name: lint\nmodel_file: lint.xml\nfeatures:\n  - {type: ctrl}\n  - {type: qvel, scale: 0.01}\n";
  r = run_command(kTask + " check " + yaml);
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find("warning:"), std::string::npos) << r.output;
  std::ofstream(yaml) << "name: lint\nmodel_file: lint.xml\nfeatures:\n  - {type: ctrl}\n  - {type: qvel, scale: 0}\n";
  r = run_command(kTask + " check " + yaml);
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("task.features[1].scale: must be finite and > 0"), std::string::npos) << r.output;
}

// A model from elsewhere as it comes (Debian's muscle arm, libmujoco-samples): each actuator's tendon and muscle
// named, the muscles' activations as features, a task without a reward.
TEST(BringYourOwnRobot, CheckShowsAMuscleModelsTendonsAndActivations) {
  const std::string path = ::testing::TempDir() + "/arm26.yaml";
  std::ofstream(path) << "name: arm26\nmodel_file: /usr/share/mujoco/model/tendon_arm/arm26.xml\n"
                         "features:\n  - {type: qpos}\n  - {type: act}\n";
  const RunResult r = run_command(kTask + " check " + path);
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* want : {"0.005 s a control step", "tendon SF, muscle", "tendon BE, muscle",
                           "features (the learned reward's input, 8)", "qpos:shoulder, qpos:elbow, act:SF", "act:BE",
                           "ground-truth reward: none", "clips' camera: looking at", "(the model's framing"})
    EXPECT_NE(r.output.find(want), std::string::npos) << want << " in\n" << r.output;
  std::remove(path.c_str());
}

TEST(BringYourOwnRobot, ABrokenTaskFileIsRefusedWithTheReason) {
  struct Case {
    std::string from, to, why;
  };
  for (const Case& c : std::vector<Case>{
           {"tip_x: site.fingertip.x", "tip_x: site.fingertp.x", "no site named 'fingertp'"},
           {"(1 - 0.1 * (u1^2", "(1 - 0.1 * (u1^^2", "task.true_reward.expression"},
           {"names: [shoulder, elbow]}\n  - {type: qvel", "names: [shoulder, wrist]}\n  - {type: qvel", "no joint named 'wrist'"},
           {"../../models/reacher.xml", "../../models/no_such_arm.xml", "task.model_file: cannot open"},
           {"frame_skip: 2", "frame_skip: 0", "task.frame_skip: must be >= 1"},
           {"(1 - 0.1 * (u1^2", "(log(-1) - 0.1 * (u1^2", "the reward is not finite at the start state"}}) {
    const std::string path = broken_copy(c.from, c.to);
    const RunResult r = run_command(kTask + " check " + path);
    EXPECT_EQ(r.status, 1) << c.to << "\n" << r.output;
    EXPECT_NE(r.output.find(c.why), std::string::npos) << c.why << " in\n" << r.output;
    EXPECT_EQ(r.output.find("ok: task"), std::string::npos) << r.output;
    std::remove(path.c_str());
  }
  const RunResult r = run_command(kTask + " check no_such_task");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("unknown task 'no_such_task'"), std::string::npos) << r.output;
}

TEST(BringYourOwnRobot, ASessionWithASyntheticTeacherRunsOnTheExample) {
  const std::string out = ::testing::TempDir() + "/byo_reacher";
  run_command("rm -rf " + out);  // a fresh session (hsbc_session refuses a directory that holds one)
  const std::string args = " --config " + kConfig +
                           "/session.yaml task=reacher rounds=4 members=8 max_rollouts_per_round=3 "
                           "task_overrides.random_rounds=2 task_overrides.eval_length=60 eval_clip=false output_dir=" + out;
  // --print-settings names what decides the results, and runs nothing
  const RunResult settings = run_command(std::string(HSBC_SESSION_EXE) + " --print-settings" + args);
  ASSERT_EQ(settings.status, 0) << settings.output;
  EXPECT_FALSE(std::filesystem::exists(out)) << "--print-settings made the output directory";
  for (const char* want : {"{\"build\": \"compiler ", "\"settings\": {\"task\": \"reacher\", \"task.fingerprint\": ",
                           "\"task.eval_length\": \"60\"", "\"members\": \"8\"", "\"hsbc.max_steps\": \"",
                           "\"evaluation_settings\": [\"task.eval_length\", \"task.eval_mppi.samples\", ",
                           "\"task.eval_mppi.knots\", \"eval_rollouts\", \"eval_oracle\"]}"})
    EXPECT_NE(settings.output.find(want), std::string::npos) << want << " in\n" << settings.output;
  const RunResult r = run_command(std::string(HSBC_SESSION_EXE) + args);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("task=reacher"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("final: learned return"), std::string::npos) << r.output;
  const std::string summary = read(out + "/summary.json");
  EXPECT_NE(summary.find("\"task\": \"reacher\""), std::string::npos) << summary;
  const std::string reacher_file = std::filesystem::canonical(kConfig + "/tasks/reacher.yaml").string();
  EXPECT_NE(summary.find("\"task_file\": \"" + reacher_file + "\""), std::string::npos) << summary;
  EXPECT_NE(r.output.find("task file " + reacher_file), std::string::npos) << r.output;
  EXPECT_NE(summary.find("\"ground_truth\": true"), std::string::npos) << summary;
  EXPECT_EQ(summary.find("\"oracle_return\": null"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"labels\": 40"), std::string::npos) << summary;
  // the summary records the same build and settings, so that a table can tell a session of other settings
  const std::string printed = settings.output.substr(1, settings.output.rfind('}') - 1);  // inside the outer braces
  EXPECT_NE(summary.find("  " + printed + "\n}"), std::string::npos) << printed << "\nin\n" << summary;
  // the learning curves, drawn from rounds.csv and summary.json
  EXPECT_NE(r.output.find("learning_curve.png"), std::string::npos) << r.output;
  EXPECT_EQ(read(out + "/learning_curve.png").substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  // with people: teacher none is for the ROS session (hsbc_session asks its own teacher) and says so
  const RunResult p = run_command(std::string(HSBC_SESSION_EXE) + " --config " + kConfig + "/session.yaml task=reacher teacher=none");
  EXPECT_EQ(p.status, 1);
  EXPECT_NE(p.output.find("learn.launch teacher:=none"), std::string::npos) << p.output;
}
