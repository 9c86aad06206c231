// The robust baselines, reached through the registry as a session would. RIME (src/core/learners/rime.cpp): a label
// the ensemble is sure is wrong is learnt reversed (where Bradley-Terry learns it as given), its state (the trust
// statistics) comes back exactly, bad settings and state are refused by name. MAE and t-CE (bt.cpp): labels the
// ensemble is sure are wrong pull it far less than under cross-entropy.
#include <gtest/gtest.h>

#include <algorithm>

#include "ensemble_testing.hpp"
#include "hsbc_alignment/core/learner.hpp"

using namespace hsbc;

namespace {
constexpr int kD = 3, kL = 5;

using hsbc_test::set_member;

Segment seg(float x0) { return hsbc_test::constant_segment(kD, kL, x0); }

// first: x0 = 1 (reward tanh(1) = 0.76), second: x0 = 0 (reward 0); answered SECOND: against a reward sure of FIRST
std::vector<LabeledQuery> against_the_reward(int n, Answer a = Answer::kSecond) {
  std::vector<LabeledQuery> b;
  for (int i = 0; i < n; ++i) {
    LabeledQuery l;
    l.query.id = i;
    l.query.first = seg(1.f);
    l.query.second = seg(0.f);
    l.answer = a;
    b.push_back(l);
  }
  return b;
}

// A task whose Bradley-Terry temperature is 10 (the figures in the comments below are worked out with it).
const TaskSpec& sharp_task() {
  static const TaskSpec t = [] {
    TaskSpec t;
    t.bt_temperature = 10;
    return t;
  }();
  return t;
}

std::unique_ptr<PreferenceLearner> make(const std::string& method, const std::map<std::string, std::string>& p = {}) {
  LearnerContext c;
  c.task = &sharp_task();
  c.input_dim = kD;
  c.members = 2;
  c.seed = 3;
  return learner_settings(method, p)->make(c);
}

double margin_of_first(const PreferenceLearner& l) {  // the mean over members of R(first) - R(second), x0 1 vs 0
  MlpWorkspace ws;
  MatrixXf x = MatrixXf::Zero(kD, 2);
  x(0, 0) = 1.f;
  std::vector<float> r(2);
  l.ensemble().forward_mean(x, ws, r.data());
  return r[0] - r[1];
}
}  // namespace

TEST(Rime, LearnsALabelItIsSureOfReversedWhereBradleyTerryLearnsItAsGiven) {
  const std::map<std::string, std::string> few{{"steps", "20"}};
  for (const std::string method : {"rime", "bt"}) {
    SCOPED_TRACE(method);
    auto l = make(method, few);
    for (int m = 0; m < 2; ++m) set_member(l->mutable_ensemble(), m, 1.f);
    l->add_batch(against_the_reward(10));  // P(SECOND) = sigmoid(-10 * 0.76) = 5e-4 < flip_tau 1e-3
    const double before = margin_of_first(*l);
    l->update(0);
    const double after = margin_of_first(*l);
    if (method == "rime")
      EXPECT_GE(after, before) << "RIME learnt the label it was sure was wrong as given";
    else
      EXPECT_LT(after, before) << "BT did not learn the label as given";
  }
  // With a flip threshold below that probability, RIME too takes the label as given (it is trusted: the first
  // round's bound is wide).
  auto l = make("rime", {{"steps", "20"}, {"flip_tau", "1e-5"}});
  for (int m = 0; m < 2; ++m) set_member(l->mutable_ensemble(), m, 1.f);
  l->add_batch(against_the_reward(10));
  const double before = margin_of_first(*l);
  l->update(0);
  EXPECT_LT(margin_of_first(*l), before);
}

TEST(Rime, StateComesBackExactlyAndBadStateIsRefused) {
  auto a = make("rime", {{"steps", "5"}});
  a->add_batch(against_the_reward(10));
  a->update(0);
  a->update(1);
  const std::string state = a->save_state();
  EXPECT_EQ(state.rfind("rime 2 ", 0), 0u) << state;  // two updates, then the statistics in hex floats
  auto b = make("rime", {{"steps", "5"}});
  b->load_state(state);
  EXPECT_EQ(b->save_state(), state);
  for (const std::string& bad : {std::string(""), std::string("bt 1 0 0 0 0"), std::string("rime -1 0x0p+0 0x1p+0 0x0p+0 0x0p+0"),
                                std::string("rime 1 0x0p+0 nan 0x0p+0 0x0p+0"), std::string("rime 1 0x0p+0 x 0x0p+0 0x0p+0")}) {
    try {
      b->load_state(bad);
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("rime"), std::string::npos) << e.what();
    }
  }
}

TEST(Rime, SettingsAreCheckedByName) {
  LearnerContext c;
  c.input_dim = kD;
  for (const auto& kv : std::map<std::string, std::string>{{"flip_tau", "0.7"}, {"beta_min", "5"},
                                                           {"stats_rate", "0"}, {"decay_updates", "0"}, {"steps", "0"}}) {
    try {
      learner_settings("rime", {kv})->validate(c);
      ADD_FAILURE() << "accepted: " << kv.first << "=" << kv.second;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("rime." + kv.first), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(learner_settings("rime", {{"steps", "many"}}), std::invalid_argument);
}

// Half the labels contradict what the ensemble is sure of (x0 1 over 0 answered SECOND: P(label) = 5e-4), half
// agree with what it only leans to (x0 0.3 over 0.2 answered FIRST: P = 0.72). Cross-entropy follows the sure-wrong
// ones (its gradient there is ~1, against 0.28); MAE's and t-CE's vanish there (~P), so the others lead.
TEST(RobustLosses, FollowTheLabelsTheEnsembleLeansToOverTheOnesItIsSureAreWrong) {
  std::vector<LabeledQuery> b = against_the_reward(5);
  for (int i = 0; i < 5; ++i) {
    LabeledQuery l;
    l.query.id = 5 + i;
    l.query.first = seg(0.3f);
    l.query.second = seg(0.2f);
    l.answer = Answer::kFirst;
    b.push_back(l);
  }
  std::map<std::string, double> change;  // of the margin of x0 = 1 over x0 = 0 after 20 steps
  for (const std::string method : {"bt", "mae", "tce"}) {
    auto l = make(method, {{"steps", "20"}});
    EXPECT_EQ(l->method(), method);
    for (int m = 0; m < 2; ++m) set_member(l->mutable_ensemble(), m, 1.f);
    l->add_batch(b);
    const double before = margin_of_first(*l);
    l->update(0);
    change[method] = margin_of_first(*l) - before;
  }
  EXPECT_LT(change["bt"], 0) << "cross-entropy did not follow the labels it was sure were wrong";
  EXPECT_GT(change["mae"], 0);
  EXPECT_GT(change["tce"], 0);
  // t-CE of a high order is cross-entropy again
  auto high = make("tce", {{"steps", "20"}, {"order", "3000"}});
  for (int m = 0; m < 2; ++m) set_member(high->mutable_ensemble(), m, 1.f);
  high->add_batch(b);
  const double before = margin_of_first(*high);
  high->update(0);
  EXPECT_LT(margin_of_first(*high) - before, 0);
  LearnerContext c;
  c.input_dim = kD;
  EXPECT_THROW(learner_settings("tce", {{"order", "0"}})->validate(c), std::invalid_argument);
  EXPECT_THROW(learner_settings("mae", {{"order", "3"}}), std::invalid_argument);  // not a key of mae
}
