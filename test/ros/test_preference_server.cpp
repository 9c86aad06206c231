// rostest: the preference server node. Submitted queries are listed (service and latched topic); a good answer is
// acknowledged only once it is on disk and is published; every kind of bad answer is refused with a message and
// records nothing; an expired query is announced and can be asked again.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <fstream>
#include <sstream>

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/AnswerQuery.h>
#include <hsbc_alignment/GetAnswers.h>
#include <hsbc_alignment/ListPending.h>
#include <hsbc_alignment/PendingQueries.h>
#include <hsbc_alignment/SubmitQueries.h>

#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/ros/conversions.hpp"

namespace {
hsbc::Query query(int64_t id, hsbc::Rng& rng) {
  hsbc::Query q;
  q.id = id;
  for (hsbc::Segment* s : {&q.first, &q.second}) {
    s->features = hsbc::MatrixXf::Random(3, 4);
    s->true_reward = {rng.uniform(), rng.uniform(), rng.uniform(), rng.uniform()};
  }
  return q;
}
std::string slurp(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
template <class Pred>
bool spin_until(Pred p, double seconds) {
  const ros::WallTime t0 = ros::WallTime::now();
  while (ros::ok() && !p()) {
    if ((ros::WallTime::now() - t0).toSec() > seconds) return false;
    ros::spinOnce();
    ros::WallDuration(0.01).sleep();
  }
  return true;
}
}  // namespace

TEST(PreferenceServerNode, BadAnswersAreRefusedAndNothingIsRecorded) {
  ros::NodeHandle nh, pnh("~");
  std::string dataset;
  ASSERT_TRUE(pnh.getParam("dataset", dataset));
  ASSERT_TRUE(ros::service::waitForService("/preference_server/submit", ros::Duration(30)));
  hsbc_alignment::PendingQueries latest;
  std::vector<hsbc_alignment::Answer> heard;
  auto s1 = nh.subscribe<hsbc_alignment::PendingQueries>("/preference_server/pending_queries", 10,
                                                         [&](const hsbc_alignment::PendingQueries::ConstPtr& m) { latest = *m; });
  auto s2 = nh.subscribe<hsbc_alignment::Answer>("/preference_server/answers", 10,
                                                 [&](const hsbc_alignment::Answer::ConstPtr& m) { heard.push_back(*m); });
  ASSERT_TRUE(spin_until([&] { return s2.getNumPublishers() > 0 && s1.getNumPublishers() > 0; }, 10));

  hsbc::Rng rng(1);
  hsbc_alignment::SubmitQueries sub;
  sub.request.group = 1;
  for (int64_t id : {1, 2, 3}) sub.request.queries.push_back(hsbc_ros::to_msg(query(id, rng)));
  ASSERT_TRUE(ros::service::call("/preference_server/submit", sub));
  ASSERT_TRUE(sub.response.success) << sub.response.message;
  ASSERT_TRUE(spin_until([&] { return latest.queries.size() == 3; }, 10)) << "the latched topic lists the queries";
  hsbc_alignment::ListPending list;
  list.request.with_segments = false;
  ASSERT_TRUE(ros::service::call("/preference_server/pending", list));
  ASSERT_EQ(list.response.headers.size(), 3u);
  EXPECT_EQ(list.response.headers[0].id, 1);
  EXPECT_EQ(list.response.headers[2].id, 3);
  EXPECT_EQ(list.response.headers[0].group, 1);
  EXPECT_GT(list.response.headers[0].posted.toSec(), 0.0);
  EXPECT_TRUE(list.response.queries.empty()) << "no segments unless asked for";
  list.request.with_segments = true;
  ASSERT_TRUE(ros::service::call("/preference_server/pending", list));
  ASSERT_EQ(list.response.queries.size(), 3u);
  ASSERT_EQ(list.response.headers.size(), 3u);
  EXPECT_EQ(list.response.queries[1].id, list.response.headers[1].id);
  EXPECT_FALSE(list.response.queries[0].first.features.empty());

  hsbc_alignment::AnswerQuery ok;
  ok.request.query_id = 2;
  ok.request.answer = hsbc_alignment::Answer::SECOND;
  ok.request.answerer = "alice";
  ASSERT_TRUE(ros::service::call("/preference_server/answer", ok));
  ASSERT_TRUE(ok.response.success) << ok.response.message;
  // acknowledged means on disk
  const hsbc::DatasetContents c = hsbc::read_dataset(dataset);
  ASSERT_EQ(c.answers.size(), 1u);
  EXPECT_EQ(c.answers[0].query.id, 2);
  EXPECT_EQ(c.answers[0].answer, hsbc::Answer::kSecond);
  ASSERT_TRUE(spin_until([&] { return heard.size() == 1; }, 10));
  EXPECT_EQ(heard[0].query_id, 2);
  EXPECT_EQ(heard[0].answerer, "alice");

  // ~get_answers: the accepted answers of the ids asked, in that order; pending and unknown ids left out
  hsbc_alignment::GetAnswers got;
  got.request.query_ids = {99, 1, 2, -4};
  ASSERT_TRUE(ros::service::call("/preference_server/get_answers", got));
  ASSERT_EQ(got.response.answers.size(), 1u);
  EXPECT_EQ(got.response.answers[0].query_id, 2);
  EXPECT_EQ(got.response.answers[0].answer, hsbc_alignment::Answer::SECOND);
  EXPECT_EQ(got.response.answers[0].answerer, "alice");

  const std::string before = slurp(dataset);
  struct Bad {
    int64_t id;
    uint8_t answer;
    std::string who, expect;
  };
  for (const Bad& b : {Bad{99, 0, "alice", "unknown"}, Bad{2, 0, "bob", "already answered"}, Bad{1, 7, "alice", "invalid"},
                       Bad{1, 4, "alice", "invalid"}, Bad{1, 0, "", "answerer"}}) {
    hsbc_alignment::AnswerQuery srv;
    srv.request.query_id = b.id;
    srv.request.answer = b.answer;
    srv.request.answerer = b.who;
    ASSERT_TRUE(ros::service::call("/preference_server/answer", srv));
    EXPECT_FALSE(srv.response.success) << b.id << " " << int(b.answer);
    EXPECT_NE(srv.response.message.find(b.expect), std::string::npos) << srv.response.message;
  }
  // a duplicate id in a submission is refused as a whole
  hsbc_alignment::SubmitQueries dup;
  dup.request.queries.push_back(hsbc_ros::to_msg(query(4, rng)));
  dup.request.queries.push_back(hsbc_ros::to_msg(query(3, rng)));
  ASSERT_TRUE(ros::service::call("/preference_server/submit", dup));
  EXPECT_FALSE(dup.response.success);
  hsbc_alignment::SubmitQueries malformed;
  malformed.request.queries.push_back(hsbc_ros::to_msg(query(5, rng)));
  malformed.request.queries[0].first.features.pop_back();
  ASSERT_TRUE(ros::service::call("/preference_server/submit", malformed));
  EXPECT_FALSE(malformed.response.success);
  EXPECT_NE(malformed.response.message.find("segment.features"), std::string::npos) << malformed.response.message;
  EXPECT_EQ(slurp(dataset), before) << "refused calls must not touch the dataset";
  ros::spinOnce();
  EXPECT_EQ(heard.size(), 1u) << "refused answers are not published";

  // expiry: announced on the pending topic, then refused, then it can be asked again
  hsbc_alignment::SubmitQueries shortlived;
  shortlived.request.group = 10;
  shortlived.request.ttl = 0.2;
  shortlived.request.queries.push_back(hsbc_ros::to_msg(query(10, rng)));
  ASSERT_TRUE(ros::service::call("/preference_server/submit", shortlived));
  ASSERT_TRUE(shortlived.response.success);
  ASSERT_TRUE(spin_until([&] { return std::find(latest.expired.begin(), latest.expired.end(), 10) != latest.expired.end(); }, 10));
  hsbc_alignment::AnswerQuery late;
  late.request.query_id = 10;
  late.request.answer = hsbc_alignment::Answer::FIRST;
  late.request.answerer = "alice";
  ASSERT_TRUE(ros::service::call("/preference_server/answer", late));
  EXPECT_FALSE(late.response.success);
  EXPECT_NE(late.response.message.find("expired"), std::string::npos);
  shortlived.request.ttl = 0;
  ASSERT_TRUE(ros::service::call("/preference_server/submit", shortlived));
  EXPECT_TRUE(shortlived.response.success) << shortlived.response.message;
  ASSERT_TRUE(ros::service::call("/preference_server/answer", late));
  EXPECT_TRUE(late.response.success) << late.response.message;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_ros_preference_server");
  return RUN_ALL_TESTS();
}
