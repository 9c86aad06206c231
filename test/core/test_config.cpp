// Session and task configs: loading, overrides, and every kind of bad input (an error naming the field or file,
// a non-zero exit from hsbc_session, never a crash).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/learner.hpp"
#include "run_command.hpp"

using namespace hsbc;

namespace {
const std::string kConfig = HSBC_TEST_CONFIG_DIR;

std::string load_error(const std::vector<std::string>& overrides, const std::string& file = kConfig + "/session.yaml") {
  try {
    load_session(file, overrides, kConfig);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "config accepted";
  return "";
}

RunResult run_session(const std::string& args) { return run_command(std::string(HSBC_SESSION_EXE) + " " + args); }

std::string write_tmp(const std::string& name, const std::string& text) {
  const std::string p = ::testing::TempDir() + name;
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(Config, DefaultSessionLoads) {
  const SessionConfig c = load_session(kConfig + "/session.yaml", {}, kConfig);
  EXPECT_EQ(c.task.name, "cartpole");
  // the task file it came from, absolute (summary.json names it: the provenance of a session's task)
  const std::string cartpole_file = std::filesystem::canonical(kConfig + "/tasks/cartpole.yaml").string();
  EXPECT_EQ(c.task.source_file, cartpole_file);
  EXPECT_EQ(c.method, "hsbc");
  EXPECT_EQ(c.members, 16);
  EXPECT_EQ(c.batch_size, 10);
  EXPECT_DOUBLE_EQ(c.gamma, 0.3);
  EXPECT_EQ(c.task.train_mppi.samples, 256);
  EXPECT_EQ(c.task.eval_mppi.horizon, 25);
  EXPECT_DOUBLE_EQ(c.task.beta, 10.0);
}

TEST(Config, OverridesApply) {
  const SessionConfig c = load_session(kConfig + "/session.yaml",
                                       {"task=walker", "method=bt", "gamma=0.3", "seed=7", "hsbc.max_steps=50",
                                        "task_overrides.train_mppi.samples=32", "teacher=stoc:5+mistake:0.1"},
                                       kConfig);
  EXPECT_EQ(c.task.name, "walker");
  EXPECT_EQ(c.method, "bt");
  EXPECT_DOUBLE_EQ(c.gamma, 0.3);
  EXPECT_EQ(c.seed, 7u);
  EXPECT_EQ(c.learner_params.at("hsbc").at("max_steps"), "50");
  EXPECT_EQ(c.task.train_mppi.samples, 32);
  EXPECT_EQ(c.task.train_mppi.horizon, 25);  // the rest of the task block is kept
  EXPECT_EQ(c.teacher, "stoc:5+mistake:0.1");
  // overridden task fields keep the file they were loaded from
  EXPECT_EQ(c.task.source_file, std::filesystem::canonical(kConfig + "/tasks/walker.yaml").string());
}

TEST(Config, BadValuesNameTheField) {
  struct Case {
    std::string override_, field;
  };
  const std::vector<Case> cases{{"members=1", "members"},
                                {"batch_size=0", "batch_size"},
                                {"gamma=1", "gamma"},
                                {"gamma=-0.1", "gamma"},
                                {"task_overrides.eta=1.5", "task.eta"},
                                {"task_overrides.eta=-0.1", "task.eta"},
                                {"task=no_such_task", "task"},
                                {"teacher=bogus", "teacher"},
                                {"method=dpo", "method"},
                                {"rounds=abc", "rounds"},
                                {"no_such_key=3", "no_such_key"},
                                {"hsbc.no_such=1", "hsbc.no_such"},
                                {"hsbc.check_every=0", "hsbc.check_every"},
                                {"hsbc.max_steps=abc", "hsbc.max_steps"},
                                {"hsbc.max_steps=2.5", "hsbc.max_steps"},
                                {"hsbc.lr=nan", "hsbc.lr"},
                                {"hsbc.trainer=sgd", "hsbc.trainer"},
                                {"hsbc.early_stop=false", "hsbc.early_stop"},
                                {"bt.steps=0", "bt.steps"},  // a section other than the method's is checked too
                                {"bt={steps: [1, 2]}", "bt.steps"},
                                {"threads=0", "threads"}};
  for (const auto& c : cases) {
    const std::string msg = load_error({c.override_});
    EXPECT_EQ(msg.rfind(c.field, 0), 0u) << c.override_ << " -> " << msg;
  }
}

TEST(Config, BadTaskFilesNameTheFileOrField) {
  const std::string no_model = write_tmp("t_nomodel.yaml", "name: x\nfeatures: [{type: ctrl}]\n");
  std::string msg = load_error({"task=" + no_model});
  EXPECT_NE(msg.find("task.model_file"), std::string::npos) << msg;
  EXPECT_NE(msg.find("t_nomodel.yaml"), std::string::npos) << msg;
  const std::string missing_model =
      write_tmp("t_missing.yaml", "name: x\nmodel_file: /nope/model.xml\nfeatures: [{type: ctrl}]\n");
  SessionConfig c = load_session(kConfig + "/session.yaml", {"task=" + missing_model}, kConfig);  // loads: it is a path
  try {
    Task t(c.task);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nope/model.xml"), std::string::npos) << e.what();
  }
  const std::string bad_feature = write_tmp(
      "t_feature.yaml", "name: x\nmodel_file: " + kConfig + "/../models/cartpole.xml\nfeatures: [{type: torque}]\n");
  msg = load_error({"task=" + bad_feature});
  EXPECT_NE(msg.find("task.features[0].type"), std::string::npos) << msg;
  const std::string malformed = write_tmp("t_malformed.yaml", "name: [unclosed\n");
  msg = load_error({"task=" + malformed});
  EXPECT_NE(msg.find("t_malformed.yaml"), std::string::npos) << msg;
  const std::string unknown_key = write_tmp(
      "t_key.yaml", "name: x\nmodel_file: " + kConfig + "/../models/cartpole.xml\nfeatures: [{type: ctrl}]\nframeskip: 3\n");
  msg = load_error({"task=" + unknown_key});
  EXPECT_NE(msg.find("task.frameskip"), std::string::npos) << msg;
  // a value the task refuses names the field and the file it came from, or the session's task_overrides
  const std::string bad_value = write_tmp(
      "t_value.yaml", "name: x\nmodel_file: " + kConfig + "/../models/cartpole.xml\nfeatures: [{type: ctrl}]\nframe_skip: 0\n");
  msg = load_error({"task=" + bad_value});
  EXPECT_EQ(msg.rfind("task.frame_skip", 0), 0u) << msg;
  EXPECT_NE(msg.find("t_value.yaml"), std::string::npos) << msg;
  msg = load_error({"task_overrides.frame_skip=0"});
  EXPECT_EQ(msg.rfind("task.frame_skip", 0), 0u) << msg;
  EXPECT_NE(msg.find("(from the override 'task_overrides.frame_skip=0')"), std::string::npos) << msg;
}

// A value with a "/" or ending in .yaml / .yml is a path; a relative one that is missing says where it was looked for.
TEST(Config, TaskPathsAndNames) {
  const std::string yml = write_tmp("t_task.yml", "x: 1\n");
  EXPECT_EQ(resolve_task(yml, kConfig), yml);
  EXPECT_EQ(resolve_task("cartpole", kConfig), kConfig + "/tasks/cartpole.yaml");
  const auto refused = [&](const std::string& task) {  // resolve_task's message; "" (and a failure) if it resolved
    try {
      resolve_task(task, kConfig);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    ADD_FAILURE() << task << " resolved";
    return std::string();
  };
  const std::string cwd = std::filesystem::current_path().string();
  for (const std::string rel : {"no_such_robot.yml", "no_such_robot.yaml", "no_such_dir/robot"})
    EXPECT_NE(refused(rel).find("cannot open task file '" + rel + "' (a relative path, taken from the working directory " +
                                cwd + ")"), std::string::npos) << refused(rel);
  EXPECT_NE(refused(::testing::TempDir()).find("is a directory, not a task file"), std::string::npos);
  EXPECT_EQ(refused("/no/such/robot.yaml"), "task: cannot open task file '/no/such/robot.yaml'");
  const std::string unknown = refused("robot_yml");
  EXPECT_NE(unknown.find("unknown task 'robot_yml'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("known: cartpole, humanoid, reacher, walker;"), std::string::npos) << unknown;
}

// A key given on the command line is named as such, not blamed on the file it was laid over.
TEST(Config, ErrorsNameTheOverrideAKeyCameFrom) {
  struct Case {
    std::vector<std::string> overrides;
    std::string start, origin;
  };
  const std::string file = "(in " + kConfig + "/session.yaml)";
  for (const auto& k : std::vector<Case>{
           {{"round=6"}, "round: unknown key", "(from the override 'round=6')"},
           {{"members=x"}, "members: must be a whole number ('x')", "(from the override 'members=x')"},
           {{"seed=-1"}, "seed: must be a whole number >= 0 ('-1')", "(from the override 'seed=-1')"},
           {{"gamma=x"}, "gamma: must be a number or auto", "(from the override 'gamma=x')"},
           {{"task_overrides.camera.lookat=5"}, "task.camera.lookat: must be a list of numbers ('5')",
            "(from the override 'task_overrides.camera.lookat=5')"},
           {{"teacher=flips:11"}, "teacher: flips:E flips E labels of each batch, and a batch holds batch_size = 10 (E = 11)",
            "(from the override 'teacher=flips:11')"},
           {{"members=1"}, "members:", "(from the override 'members=1')"},
           {{"hsbc.patiance=0"}, "hsbc.patiance", "(from the override 'hsbc.patiance=0')"},
           {{"noise.stat=1"}, "noise.stat: unknown key", "(from the override 'noise.stat=1')"},
           {{"task_overrides.train_mpi.samples=32"}, "task.train_mpi: unknown key",
            "(from the override 'task_overrides.train_mpi.samples=32')"},
           {{"task_overrides.train_mppi.samples=0"}, "task.train_mppi.samples",
            "(from the override 'task_overrides.train_mppi.samples=0')"}}) {
    const std::string msg = load_error(k.overrides);
    EXPECT_EQ(msg.rfind(k.start, 0), 0u) << msg;
    EXPECT_NE(msg.find(k.origin), std::string::npos) << msg;
    EXPECT_EQ(msg.find(file), std::string::npos) << msg;
  }
  // a key of the file itself is still named with the file
  const std::string session = write_tmp("s_badkey.yaml", "rounds: 3\nround: 6\n");
  std::string msg = load_error({"seed=2"}, session);
  EXPECT_NE(msg.find("round: unknown key (in " + session + ")"), std::string::npos) << msg;
  // a task key from the session file's task_overrides is named with them
  const std::string with_task = write_tmp("s_taskkey.yaml", "task_overrides: {frame_skp: 2}\n");
  msg = load_error({}, with_task);
  EXPECT_NE(msg.find("task.frame_skp: unknown key (from task_overrides in " + with_task + ")"), std::string::npos) << msg;
}

// A task file may carry defaults for learners' settings (a robot whose members need longer training); they replace
// the built-in defaults, the session's own settings win key by key, and checkpoints see the values in force.
TEST(Config, TaskLearnerDefaultsApplyUnderTheSessionsOwn) {
  const std::string head = "name: x\nmodel_file: " + kConfig + "/../models/cartpole.xml\nfeatures: [{type: qpos}, {type: ctrl}]\n";
  const std::string task =
      write_tmp("t_learners.yaml", head + "learner_defaults:\n  hsbc: {patience: 0, max_steps: 300}\n  bt: {steps: 77}\n");
  auto value = [](const SessionConfig& c, const std::string& key) {
    for (const auto& kv : learner_param_values(c.method, c.method_params()))
      if (kv.first == key) return kv.second;
    return std::string("(missing)");
  };
  const SessionConfig builtin = load_session(kConfig + "/session.yaml", {}, kConfig);
  ASSERT_EQ(value(builtin, "hsbc.patience"), "40");  // the built-in default, for contrast
  const SessionConfig c = load_session(kConfig + "/session.yaml", {"task=" + task}, kConfig);
  EXPECT_EQ(value(c, "hsbc.patience"), "0");
  EXPECT_EQ(value(c, "hsbc.max_steps"), "300");
  EXPECT_EQ(c.params_for("bt").at("steps"), "77");
  EXPECT_TRUE(c.learner_params.empty());  // the session gave none of its own
  // the session's own setting wins for its key only
  const SessionConfig own = load_session(kConfig + "/session.yaml", {"task=" + task, "hsbc.max_steps=50"}, kConfig);
  EXPECT_EQ(value(own, "hsbc.max_steps"), "50");
  EXPECT_EQ(value(own, "hsbc.patience"), "0");
  // a checkpoint records the values in force: the same as a session that gives them itself
  const SessionConfig given =
      load_session(kConfig + "/session.yaml", {"task=" + write_tmp("t_plain.yaml", head), "hsbc.patience=0",
                                               "hsbc.max_steps=300"}, kConfig);
  const Task tk(c.task);
  EXPECT_EQ(checkpoint_settings(c, tk), checkpoint_settings(given, tk));
  EXPECT_NE(checkpoint_settings(builtin, tk), checkpoint_settings(c, tk));
  // bad defaults name the task's field, or the learner's key when its value fails against the session
  struct Case {
    std::string block, field;
  };
  for (const auto& k : std::vector<Case>{{"learner_defaults: {hsbc: {patiance: 0}}", "task.learner_defaults.hsbc.patiance"},
                                         {"learner_defaults: {hsbc: {patience: soon}}", "task.learner_defaults.hsbc.patience"},
                                         {"learner_defaults: {dpo: {beta: 1}}", "task.learner_defaults.dpo"},
                                         {"learner_defaults: {hsbc: 3}", "task.learner_defaults.hsbc"},
                                         {"learner_defaults: {hsbc: {patience: [1]}}", "task.learner_defaults.hsbc.patience"},
                                         {"learner_defaults: 5", "task.learner_defaults"},
                                         {"learner_defaults: {hsbc: {patience: -1}}", "hsbc.patience"},
                                         {"learner_defaults: {bt: {steps: 0}}", "bt.steps"}}) {
    const std::string msg = load_error({"task=" + write_tmp("t_badlearner.yaml", head + k.block + "\n")});
    EXPECT_EQ(msg.rfind(k.field, 0), 0u) << k.block << " -> " << msg;
  }
}

TEST(SessionExecutable, BadInputExitsNonZeroWithAMessage) {
  RunResult r = run_session("--config " + kConfig + "/session.yaml members=1 rounds=1");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("members"), std::string::npos) << r.output;
  r = run_session("--config /nonexistent.yaml");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("/nonexistent.yaml"), std::string::npos) << r.output;
  r = run_session("--config " + kConfig + "/session.yaml task=" + write_tmp("t_badxml.yaml",
      "name: x\nmodel_file: " + write_tmp("bad.xml", "<mujoco><worldbody>") + "\nfeatures: [{type: ctrl}]\n"));
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("bad.xml"), std::string::npos) << r.output;
  r = run_session("--bogus-flag");
  EXPECT_EQ(r.status, 2) << r.output;
}

TEST(Config, EveryKeyRefusesWrongTypesAndNumbersThatAreNotFinite) {
  // every session key, every key of every learner's section and the task keys a session overrides, each given a
  // word, NaN and infinities (as words and as YAML's .nan / .inf), an overflowing number, a list, a map and -1: a
  // number key takes none but -1 (refused or not by its range), and a refusal names the key, never another error
  std::vector<std::pair<std::string, bool>> keys;  // key, takes a number
  for (const char* k : {"seed", "rounds", "threads", "members", "batch_size", "buffer_size", "max_rollouts_per_round",
                        "parallel_rollouts", "buffer_resample", "eval_every", "eval_rollouts", "gamma", "noise.start",
                        "noise.decay", "noise.floor"})
    keys.emplace_back(k, true);
  for (const char* k : {"new_pairs_first", "eval_oracle", "eval_clip"}) keys.emplace_back(k, false);
  for (const auto& m : learner_names())
    for (const auto& kv : learner_param_values(m, {})) {
      char* end = nullptr;
      std::strtod(kv.second.c_str(), &end);
      keys.emplace_back(kv.first, !kv.second.empty() && *end == '\0');
    }
  for (const char* k : {"timestep", "frame_skip", "train_length", "eval_length", "segment_length", "beta",
                        "bt_temperature", "eta", "random_rounds", "segment_pairs_per_traj", "train_mppi.samples",
                        "train_mppi.horizon", "train_mppi.sigma", "train_mppi.lambda", "eval_mppi.samples",
                        "eval_mppi.horizon", "eval_mppi.sigma", "eval_mppi.lambda", "start.qpos_noise",
                        "start.qvel_noise"})
    keys.emplace_back(std::string("task_overrides.") + k, true);
  ASSERT_GT(keys.size(), 40u);
  int refused = 0;
  for (const auto& [key, numeric] : keys) {
    const std::string field = key.rfind("task_overrides.", 0) == 0 ? "task." + key.substr(15) : key;
    for (const std::string v : {"abc", "nan", ".nan", "inf", ".inf", "-.inf", "1e999", "[1, 2]", "{a: 1}", "-1"}) {
      const bool must_refuse = v == "[1, 2]" || v == "{a: 1}" || (numeric && v != "-1") || (!numeric && v == "nan");
      try {
        load_session(kConfig + "/session.yaml", {key + "=" + v}, kConfig);
        EXPECT_FALSE(must_refuse) << key << "=" << v << " was accepted";
      } catch (const std::invalid_argument& e) {
        ++refused;
        const std::string msg = e.what();
        EXPECT_NE(msg.find(field), std::string::npos) << key << "=" << v << " -> " << msg;
      } catch (const std::exception& e) {
        ADD_FAILURE() << key << "=" << v << " -> not std::invalid_argument: " << e.what();
      }
    }
  }
  EXPECT_GT(refused, static_cast<int>(keys.size()) * 5);
}
