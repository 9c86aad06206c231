// Learners as plug-ins: a learner defined and registered in this file alone (as a user's would be in one new file)
// runs whole sessions by its name, through the same loader, checks and checkpoints as HSBC and BT; its settings
// section is read, type-checked, validated and compared on resume; its own state between rounds survives a stop
// and resume bit for bit. The registry lists every learner with its keys.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "session_testing.hpp"

using namespace hsbc;

namespace {

// A learner with state of its own: each update moves every parameter by `step` times a draw seeded by how many
// updates it has made so far (its state), not by the round, so a resume that lost the count would go another way.
class CountingLearner : public PreferenceLearner {
 public:
  CountingLearner(int input_dim, int members, double step, uint64_t seed)
      : step_(step), seed_(seed), ensemble_(members, input_dim, mix_seed(seed, 77)) {}
  void add_batch(const std::vector<LabeledQuery>& batch) override {
    for (const auto& l : batch) {
      labels_.push_back(l);
      labels_.back().batch = batches_;
    }
    ++batches_;
  }
  UpdateStats update(int /*round*/) override {
    Rng rng(mix_seed(seed_, 99, static_cast<uint64_t>(updates_)));
    for (int m = 0; m < ensemble_.members(); ++m)
      for (int i = 0; i < ensemble_.num_params(); ++i) ensemble_.params(m)[i] += static_cast<float>(step_ * rng.normal());
    ++updates_;
    UpdateStats st;
    st.survivors = ensemble_.members();
    return st;
  }
  const RewardEnsemble& ensemble() const override { return ensemble_; }
  RewardEnsemble& mutable_ensemble() override { return ensemble_; }
  std::string method() const override { return "counting_test"; }
  std::string save_state() const override { return "updates " + std::to_string(updates_); }
  void load_state(const std::string& bytes) override {
    if (bytes.rfind("updates ", 0) != 0) throw std::runtime_error("counting_test: not my state: '" + bytes + "'");
    updates_ = std::stoi(bytes.substr(8));
  }
  int updates() const { return updates_; }

 private:
  double step_;
  uint64_t seed_;
  int updates_ = 0;
  RewardEnsemble ensemble_;
};

struct CountingSettings : LearnerSettings {
  double step = 0.01;
  int offset = 0;  // only there to have a second key (and an integer one)
  void bind(LearnerParams& p) override {
    p.add("step", step, "noise per update").add("offset", offset, "unused");
  }
  void validate(const LearnerContext&) const override {
    if (!(step > 0)) throw std::invalid_argument("counting_test.step: must be > 0");
  }
  std::unique_ptr<PreferenceLearner> make(const LearnerContext& c) const override {
    return std::make_unique<CountingLearner>(c.input_dim, c.members, step, c.seed);
  }
};

}  // namespace

HSBC_REGISTER_LEARNER(counting_test, "a test learner with state of its own", CountingSettings)

namespace {

using hsbc_test::slurp;
SessionConfig small(const std::string& dir, std::vector<std::string> more = {}) {
  std::vector<std::string> ov{"method=counting_test", "seed=5", "rounds=5", "members=4", "eval_oracle=false"};
  ov.insert(ov.end(), more.begin(), more.end());
  return hsbc_test::small_session(dir, ov);
}
std::string tmpdir(const std::string& name) { return hsbc_test::fresh_dir("hsbc_plugin", name); }
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(LearnerRegistry, ListsEveryLearnerWithItsKeys) {
  const auto names = learner_names();
  for (const char* n : {"bt", "counting_test", "hsbc"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  const std::string d = describe_learners();
  EXPECT_NE(d.find("hsbc.trainer = active_set"), std::string::npos) << d;
  EXPECT_NE(d.find("bt.minibatch = 32"), std::string::npos) << d;
  EXPECT_NE(d.find("counting_test.step = 0.01"), std::string::npos) << d;
  EXPECT_THROW(register_learner({"hsbc", "again", [] { return std::unique_ptr<LearnerSettings>(new HsbcSettings()); }}),
               std::logic_error);
}

TEST(LearnerRegistry, SettingsByNameAreTypedAndExact) {
  HsbcSettings s;
  LearnerParams p("hsbc");
  s.bind(p);
  p.set("max_steps", " 120 ");
  p.set("lr", "0.1");
  p.set("trainer", "reference");
  EXPECT_EQ(s.max_steps, 120);
  EXPECT_EQ(s.lr, 0.1);
  EXPECT_EQ(s.trainer, "reference");
  for (const auto& kv : p.values()) {  // every value's text reads back bit for bit
    if (kv.first == "hsbc.lr") {
      EXPECT_EQ(kv.second, "0.1");
    }
    if (kv.first == "hsbc.densify_noise") {
      EXPECT_EQ(std::strtod(kv.second.c_str(), nullptr), 1e-4);
    }
  }
  EXPECT_NE(error_of([&] { p.set("max_steps", "1e3"); }).find("hsbc.max_steps: must be an integer"), std::string::npos);
  EXPECT_NE(error_of([&] { p.set("lr", "inf"); }).find("hsbc.lr: must be a finite number"), std::string::npos);
  EXPECT_NE(error_of([&] { p.set("early_stop", "true"); }).find("hsbc.trainer"), std::string::npos);
  const std::string unknown = error_of([&] { p.set("gama", "0.1"); });
  EXPECT_EQ(unknown.rfind("hsbc.gama: unknown key (hsbc takes kappa, mu,", 0), 0u) << unknown;
  EXPECT_EQ(s.max_steps, 120) << "a refused value leaves the field as it was";
}

TEST(LearnerRegistry, UnknownMethodsAndSectionsAreNamed) {
  const std::string cd = HSBC_TEST_CONFIG_DIR;
  const std::string m = error_of([&] { load_session(cd + "/session.yaml", {"method=dpo"}, cd); });
  EXPECT_EQ(m.rfind("method: unknown method 'dpo' (registered: " + learner_list() + ")", 0), 0u) << m;
  // the list in the message is every registered learner, in order (a learner added later joins it; no test names it)
  const std::vector<std::string> names = learner_names();
  EXPECT_TRUE(std::is_sorted(names.begin(), names.end()));
  std::string listed;
  for (const auto& n : names) listed += (listed.empty() ? "" : ", ") + n;
  EXPECT_EQ(learner_list(), listed);
  for (const std::string builtin : {"bt", "counting_test", "hsbc", "mae", "rime", "tce"})
    EXPECT_NE(std::find(names.begin(), names.end(), builtin), names.end()) << builtin;
  SessionConfig c = load_session(cd + "/session.yaml", {}, cd);
  c.learner_params["nope"]["x"] = "1";
  const std::string s = error_of([&] { c.validate(); });
  EXPECT_EQ(s.rfind("nope: not a registered learner's settings section", 0), 0u) << s;
  const std::string y = error_of([&] { load_session(cd + "/session.yaml", {"counting_test.step=0"}, cd); });
  EXPECT_EQ(y.rfind("counting_test.step: must be > 0", 0), 0u) << y;
}

// The plug-in runs a session by name, and a session stopped after round 2 and resumed ends as the uninterrupted
// one: its own state (the update count) came back from the checkpoint.
TEST(LearnerPlugin, RunsSessionsAndResumesWithItsOwnState) {
  const std::string a = tmpdir("whole"), b = tmpdir("resumed");
  {
    Session s(small(a));
    s.run();
    EXPECT_EQ(dynamic_cast<const CountingLearner&>(s.learner()).updates(), 5);
  }
  {
    auto s = std::make_unique<Session>(small(b));
    while (s->rounds_done() < 2) s->run_round();
    s.reset();
    s = Session::resume(small(b));
    EXPECT_EQ(s->rounds_done(), 2);
    EXPECT_EQ(dynamic_cast<const CountingLearner&>(s->learner()).updates(), 2);
    s->run();
  }
  EXPECT_FALSE(slurp(a + "/ensemble.txt").empty());
  EXPECT_EQ(slurp(a + "/ensemble.txt"), slurp(b + "/ensemble.txt"));
  EXPECT_EQ(slurp(a + "/labels.csv"), slurp(b + "/labels.csv"));
  EXPECT_NE(slurp(a + "/summary.json").find("\"method\": \"counting_test\""), std::string::npos);

  // its settings are compared like any other: another step is refused, naming it
  const std::string why = error_of([&] { Session::resume(small(b, {"counting_test.step=0.02"})); });
  EXPECT_NE(why.find("counting_test.step: 0.01 in the checkpoint, 0.02 now"), std::string::npos) << why;
  std::system(("rm -rf '" + a + "' '" + b + "'").c_str());
}

// A learner that keeps no state refuses a checkpoint that says it had some, instead of ignoring it.
TEST(LearnerPlugin, StatelessLearnersRefuseStateBytes) {
  HsbcSettings s;
  s.members = 4;
  HsbcLearner l(3, s, 1, nullptr);
  EXPECT_EQ(l.save_state(), "");
  EXPECT_NO_THROW(l.load_state(""));
  const std::string why = error_of([&] { l.load_state("xyz"); });
  EXPECT_NE(why.find("learner 'hsbc'"), std::string::npos) << why;
}
