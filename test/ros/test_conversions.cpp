// Message converters, without a master: core types survive a round trip through their messages exactly, and a
// malformed message is refused naming the field.
#include <gtest/gtest.h>

#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/ros/conversions.hpp"

using namespace hsbc_ros;

namespace {
hsbc::Segment segment(hsbc::Rng& rng, int L, int d) {
  hsbc::Segment s;
  s.features.resize(d, L);
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < d; ++i) s.features(i, t) = static_cast<float>(rng.normal());
  for (int t = 0; t < L; ++t) s.true_reward.push_back(rng.uniform());
  s.qpos = Eigen::MatrixXd::Random(3, L);
  s.qvel = Eigen::MatrixXd::Random(2, L);
  s.traj_seed = rng();
  s.start = 17;
  return s;
}
}  // namespace

TEST(Conversions, QueriesRoundTripExactly) {
  hsbc::Rng rng(4);
  hsbc::Query q;
  q.id = 42;
  q.round = 7;
  q.disagreement = 0.8125;
  q.first = segment(rng, 6, 4);
  q.second = segment(rng, 6, 4);
  const hsbc_alignment::Query m = to_msg(q, 40, 12.5, 20.0);
  EXPECT_EQ(m.group, 40);
  EXPECT_DOUBLE_EQ(m.posted.toSec(), 12.5);
  EXPECT_EQ(m.first.features.size(), 24u);
  EXPECT_EQ(m.first.features[1 * 4 + 2], q.first.features(2, 1)) << "features are step-major";
  const hsbc::Query back = from_msg(m);
  EXPECT_EQ(back.id, 42);
  EXPECT_EQ(back.round, 7);
  EXPECT_EQ(back.disagreement, q.disagreement);
  EXPECT_TRUE((back.first.features.array() == q.first.features.array()).all());
  EXPECT_TRUE((back.second.qpos.array() == q.second.qpos.array()).all());
  EXPECT_TRUE((back.second.qvel.array() == q.second.qvel.array()).all());
  EXPECT_EQ(back.first.true_reward, q.first.true_reward);
  EXPECT_EQ(back.second.traj_seed, q.second.traj_seed);
}

TEST(Conversions, MalformedSegmentsAreRefusedNamingTheField) {
  hsbc::Rng rng(5);
  hsbc_alignment::Segment m = to_msg(segment(rng, 5, 3));
  m.features.pop_back();
  try {
    from_msg(m);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("segment.features"), std::string::npos) << e.what();
  }
  m = to_msg(segment(rng, 5, 3));
  m.qvel.push_back(1.0);
  EXPECT_THROW(from_msg(m), std::invalid_argument);
  m = to_msg(segment(rng, 5, 3));
  m.length = 0;
  EXPECT_THROW(from_msg(m), std::invalid_argument);
}

TEST(Conversions, EnsemblesRoundTripAndPredictTheSame) {
  const hsbc::RewardEnsemble e(3, 6, 9);
  const hsbc_alignment::RewardEnsemble m = to_msg(e);
  EXPECT_EQ(m.members, 3);
  EXPECT_EQ(m.params.size(), static_cast<size_t>(3 * e.num_params()));
  const hsbc::RewardEnsemble back = from_msg(m);
  hsbc::MatrixXf x = hsbc::MatrixXf::Random(6, 10);
  hsbc::MatrixXf a, b;
  hsbc::MlpWorkspace ws;
  e.forward_all(x, ws, a);
  back.forward_all(x, ws, b);
  EXPECT_TRUE((a.array() == b.array()).all());
  hsbc_alignment::RewardEnsemble bad = m;
  bad.num_params += 1;
  EXPECT_THROW(from_msg(bad), std::invalid_argument);
  bad = m;
  bad.params.pop_back();
  EXPECT_THROW(from_msg(bad), std::invalid_argument);
}

TEST(Conversions, AnswerCodes) {
  hsbc::Answer a;
  for (hsbc::Answer x : {hsbc::Answer::kFirst, hsbc::Answer::kSecond, hsbc::Answer::kEqual, hsbc::Answer::kSkip}) {
    ASSERT_TRUE(from_answer_code(to_answer_code(x), a));
    EXPECT_EQ(a, x);
  }
  EXPECT_EQ(to_answer_code(hsbc::Answer::kSecond), hsbc_alignment::Answer::SECOND);
  EXPECT_FALSE(from_answer_code(4, a));
  EXPECT_FALSE(from_answer_code(255, a));
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
