// HSBC rules on hand-built ensembles: disagreement, the cut with its conservative vote, densify.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>

#include "hsbc_alignment/core/learners/bt.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"
#include "hsbc_alignment/core/query.hpp"
#include "ensemble_testing.hpp"

using namespace hsbc;

namespace {
constexpr int kD = 3, kH = 4, kL = 5;

using hsbc_test::set_member;

Segment seg(float x0) { return hsbc_test::constant_segment(kD, kL, x0); }

// first has x0 = +1, second x0 = -1: a "+" member prefers first, a "-" member prefers second.
LabeledQuery labeled(Answer a, int64_t id) {
  LabeledQuery l;
  l.query.id = id;
  l.query.first = seg(1.f);
  l.query.second = seg(-1.f);
  l.answer = a;
  return l;
}

std::vector<LabeledQuery> batch(int firsts, int seconds) {
  std::vector<LabeledQuery> b;
  for (int i = 0; i < firsts; ++i) b.push_back(labeled(Answer::kFirst, i));
  for (int i = 0; i < seconds; ++i) b.push_back(labeled(Answer::kSecond, firsts + i));
  return b;
}

RewardEnsemble signs_ensemble(const std::vector<float>& signs) {
  RewardEnsemble e(static_cast<int>(signs.size()), kD, 1, kH);
  for (size_t m = 0; m < signs.size(); ++m) set_member(e, static_cast<int>(m), signs[m]);
  return e;
}
}  // namespace

TEST(Disagreement, FromVotes) {
  const std::vector<double> a(16, 1.0);
  std::vector<double> b(16, 0.0);
  EXPECT_DOUBLE_EQ(disagreement_from_returns(a, b), 0.0);  // all members prefer first
  for (int m = 0; m < 8; ++m) b[m] = 2.0;
  EXPECT_DOUBLE_EQ(disagreement_from_returns(a, b), 1.0);  // 8 vs 8
  std::fill(b.begin(), b.end(), 0.0);
  for (int m = 0; m < 4; ++m) b[m] = 2.0;
  EXPECT_DOUBLE_EQ(disagreement_from_returns(a, b), 0.75);  // 12 vs 4: 4*12*4/256
  EXPECT_DOUBLE_EQ(disagreement_from_returns(a, a), 0.0);    // ties vote "not first"
  EXPECT_THROW(disagreement_from_returns(a, std::vector<double>(3, 0.0)), std::invalid_argument);
}

TEST(Disagreement, OnHandBuiltEnsembles) {
  MlpWorkspace ws;
  const Segment first = seg(1.f), second = seg(-1.f);
  EXPECT_DOUBLE_EQ(disagreement(signs_ensemble({1, 1, 1, 1}), first, second, ws), 0.0);
  EXPECT_DOUBLE_EQ(disagreement(signs_ensemble({1, -1, 1, -1}), first, second, ws), 1.0);
  EXPECT_DOUBLE_EQ(disagreement(signs_ensemble({1, 1, 1, -1}), first, second, ws), 0.75);
  EXPECT_DOUBLE_EQ(disagreement(signs_ensemble({1, -1, -1, -1, -1, -1, -1, -1}), first, second, ws), 4.0 * 7 / 64);
}

TEST(CutRule, Threshold) {
  EXPECT_EQ(cut_threshold(0.0, 10), 10);
  EXPECT_EQ(cut_threshold(0.1, 10), 9);
  EXPECT_EQ(cut_threshold(0.2, 10), 8);
  EXPECT_EQ(cut_threshold(0.3, 10), 7);  // (1 - 0.3) * 10 is 6.9999... in floating point
  EXPECT_EQ(cut_threshold(0.7, 10), 3);
  EXPECT_EQ(cut_threshold(0.25, 9), 6);
  EXPECT_EQ(cut_threshold(0.2, 1), 0);
}

TEST(CutRule, ConservativeVoteKeepsMembersWithinTheBudget) {
  HsbcSettings s;
  s.members = 2;
  s.gamma = 0.2;  // a member may disagree with 2 of 10
  HsbcLearner l(kD, s, 1, nullptr);
  set_member(l.mutable_ensemble(), 0, 1.f);
  set_member(l.mutable_ensemble(), 1, -1.f);
  l.add_batch(batch(8, 2));  // "+" agrees with 8, "-" with 2
  ASSERT_EQ(l.packed().size(), 1u);
  EXPECT_EQ(l.packed()[0].cut, 8);
  MlpWorkspace ws;
  EXPECT_EQ(hard_votes(l.ensemble(), 0, l.packed()[0], ws), 8);
  EXPECT_EQ(hard_votes(l.ensemble(), 1, l.packed()[0], ws), 2);
  EXPECT_EQ(l.survivors(), (std::vector<char>{1, 0}));
  l.add_batch(batch(7, 3));  // now "+" disagrees with 3 > 2 in the second batch: every batch stays in force
  EXPECT_EQ(l.survivors(), (std::vector<char>{0, 0}));
}

TEST(CutRule, ADeadConstantNetworkNeverAgrees) {
  HsbcSettings s;
  s.members = 2;
  s.gamma = 0.3;
  HsbcLearner l(kD, s, 1, nullptr);
  set_member(l.mutable_ensemble(), 0, 1.f);
  float* p = l.mutable_ensemble().params(1);
  std::fill(p, p + l.ensemble().num_params(), 0.f);  // every weight zero: r = tanh(b4) for every state
  p[l.ensemble().num_params() - 1] = 0.3f;
  l.add_batch(batch(7, 3));
  MlpWorkspace ws;
  EXPECT_EQ(hard_votes(l.ensemble(), 1, l.packed()[0], ws), 0);  // ties (equal returns) are not agreement
  EXPECT_EQ(l.survivors(), (std::vector<char>{1, 0}));
}

TEST(CutRule, GammaZeroKeepsOnlyFullAgreement) {
  HsbcSettings s;
  s.members = 2;
  s.gamma = 0.0;
  HsbcLearner l(kD, s, 1, nullptr);
  set_member(l.mutable_ensemble(), 0, 1.f);
  set_member(l.mutable_ensemble(), 1, 1.f);
  l.add_batch(batch(10, 0));
  EXPECT_EQ(l.survivors(), (std::vector<char>{1, 1}));
  l.add_batch(batch(9, 1));
  EXPECT_EQ(l.survivors(), (std::vector<char>{0, 0}));
}

TEST(CutRule, TiesAreStoredButNeverCutAndSkipsAreRefused) {
  HsbcSettings s;
  s.members = 2;
  s.gamma = 0.0;
  HsbcLearner l(kD, s, 1, nullptr);
  set_member(l.mutable_ensemble(), 0, 1.f);
  set_member(l.mutable_ensemble(), 1, -1.f);
  auto b = batch(3, 0);
  b.push_back(labeled(Answer::kEqual, 99));
  l.add_batch(b);
  EXPECT_EQ(l.labels().size(), 4u);
  ASSERT_EQ(l.packed().size(), 1u);
  EXPECT_EQ(l.packed()[0].pairs(), 3);
  EXPECT_EQ(l.packed()[0].cut, 3);
  EXPECT_EQ(l.labels().back().batch, -1);
  std::vector<LabeledQuery> skip{labeled(Answer::kSkip, 100)};
  EXPECT_THROW(l.add_batch(skip), std::invalid_argument);
  EXPECT_EQ(l.labels().size(), 4u);  // nothing of the refused batch was stored
}

TEST(CutRule, SegmentsWithAFeatureThatIsNotFiniteAreRefusedByEveryLearner) {
  for (const std::string method : {"hsbc", "bt", "rime"}) {
    SCOPED_TRACE(method);
    LearnerContext c;
    c.input_dim = kD;
    c.members = 2;
    auto l = learner_settings(method)->make(c);
    auto b = batch(3, 1);
    b[2].query.first.features(1, 3) = std::numeric_limits<float>::quiet_NaN();
    try {
      l->add_batch(b);
      ADD_FAILURE() << "a NaN feature was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("query 2: a feature of the first segment is not finite"), std::string::npos)
          << e.what();
    }
    EXPECT_TRUE(l->labels().empty());  // nothing of the refused batch was stored
  }
}

TEST(Densify, TilesSurvivorsInOrderAndPerturbsOnlyTheCopies) {
  RewardEnsemble e(6, kD, 7, kH);
  const RewardEnsemble before = e;
  const std::vector<char> alive{0, 1, 0, 1, 1, 0};
  Rng rng(3);
  ASSERT_TRUE(densify(e, alive, 1e-4, rng));
  const int P = e.num_params();
  auto member = [&](const RewardEnsemble& x, int m) { return std::vector<float>(x.params(m), x.params(m) + P); };
  EXPECT_EQ(member(e, 0), member(before, 1));  // first block: exact survivors, in order
  EXPECT_EQ(member(e, 1), member(before, 3));
  EXPECT_EQ(member(e, 2), member(before, 4));
  const int src[3] = {1, 3, 4};
  for (int slot = 3; slot < 6; ++slot) {
    const auto a = member(e, slot), b = member(before, src[slot - 3]);
    EXPECT_NE(a, b);
    double max_dev = 0;
    for (int i = 0; i < P; ++i) max_dev = std::max(max_dev, static_cast<double>(std::abs(a[i] - b[i])));
    EXPECT_LT(max_dev, 1e-3);  // std 1e-4 noise
  }
}

TEST(Densify, NothingReplacedWhenAllOrAtMostOneSurvive) {
  RewardEnsemble e(4, kD, 7, kH);
  const auto orig = e.all_params();
  Rng rng(3);
  EXPECT_FALSE(densify(e, {1, 1, 1, 1}, 1e-4, rng));
  EXPECT_FALSE(densify(e, {0, 0, 1, 0}, 1e-4, rng));
  EXPECT_FALSE(densify(e, {0, 0, 0, 0}, 1e-4, rng));
  EXPECT_EQ(e.all_params(), orig);
}

TEST(HsbcSettings, ValidateNamesTheField) {
  HsbcSettings s;
  s.members = 1;
  try {
    s.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("members"), std::string::npos);
  }
  s.members = 4;
  s.gamma = 1.0;
  EXPECT_THROW(s.validate(), std::invalid_argument);
  s.gamma = -0.1;
  EXPECT_THROW(s.validate(), std::invalid_argument);
}
