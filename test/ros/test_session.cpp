// rostest: a short session over the real nodes (learner, planner nodes, preference server, synthetic teacher). The
// status reaches the last round, the dataset holds every answer exactly once, the published ensemble changes with
// the cuts, and the session has the same labels and survivors as the ROS-free Session with the same seed and
// settings. With ~planners = N, every planner node serves rollouts (seen on its action's result topic) and the
// learner's per-planner counts add up to every rollout of the session.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <fstream>
#include <map>
#include <sstream>

#include <hsbc_alignment/LearningStatus.h>
#include <hsbc_alignment/PlanTrajectoryActionResult.h>
#include <sensor_msgs/JointState.h>
#include <hsbc_alignment/RewardEnsemble.h>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/session.hpp"

namespace {
std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  std::string t;
  while (is >> t) out.push_back(t);
  return out;
}
std::vector<std::vector<std::string>> read_csv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> r;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) r.push_back(c);
    rows.push_back(r);
  }
  return rows;
}
}  // namespace

TEST(RosSession, ASessionOverTheRealNodesMatchesTheRosFreeSession) {
  ros::NodeHandle nh, pnh("~");
  std::string dir, args;
  ASSERT_TRUE(pnh.getParam("session_dir", dir));
  ASSERT_TRUE(pnh.getParam("args", args));
  const int planners = pnh.param("planners", 0);
  std::vector<int> results(planners, 0), joint_states(planners, 0);
  std::vector<ros::Subscriber> planner_subs;
  for (int i = 0; i < planners; ++i) {
    const std::string ns = "/planner_" + std::to_string(i + 1);
    planner_subs.push_back(nh.subscribe<hsbc_alignment::PlanTrajectoryActionResult>(
        ns + "/plan/result", 100, [&results, i](const hsbc_alignment::PlanTrajectoryActionResult::ConstPtr& m) {
          if (m->status.status == actionlib_msgs::GoalStatus::SUCCEEDED) ++results[i];
        }));
    planner_subs.push_back(nh.subscribe<sensor_msgs::JointState>(
        ns + "/joint_states", 100, [&joint_states, i](const sensor_msgs::JointState::ConstPtr& m) {
          if (m->name.size() == 2 && m->position.size() == 2) ++joint_states[i];
        }));
  }

  hsbc_alignment::LearningStatus last;
  bool have_status = false;
  std::vector<hsbc_alignment::RewardEnsemble> ensembles;
  auto s1 = nh.subscribe<hsbc_alignment::LearningStatus>("/learner/status", 10, [&](const hsbc_alignment::LearningStatus::ConstPtr& m) {
    last = *m;
    have_status = true;
  });
  auto s2 = nh.subscribe<hsbc_alignment::RewardEnsemble>("/learner/ensemble", 10, [&](const hsbc_alignment::RewardEnsemble::ConstPtr& m) {
    ensembles.push_back(*m);
  });
  const ros::WallTime t0 = ros::WallTime::now();
  while (ros::ok() && (ros::WallTime::now() - t0).toSec() < 240 && !(have_status && (last.state == "done" || last.state == "failed"))) {
    ros::spinOnce();
    ros::WallDuration(0.02).sleep();
  }
  ASSERT_TRUE(have_status) << "no status from /learner/status";
  ASSERT_EQ(last.state, "done") << last.message;
  EXPECT_EQ(last.round, last.rounds);
  EXPECT_TRUE(std::isfinite(last.last_eval_return));

  // the published ensemble changed with the cuts
  ASSERT_GE(ensembles.size(), 2u) << "expected the ensemble of several rounds";
  EXPECT_LT(ensembles.front().round, ensembles.back().round);
  EXPECT_EQ(ensembles.back().round, last.rounds);
  EXPECT_NE(ensembles.front().params, ensembles.back().params);

  // the dataset holds every answer exactly once, and every answered query was asked
  const hsbc::DatasetContents ds = hsbc::read_dataset(dir + "/preferences.log");
  std::map<int64_t, hsbc::Answer> answers;
  for (const auto& a : ds.answers) {
    EXPECT_EQ(answers.count(a.query.id), 0u) << "query " << a.query.id << " answered twice";
    answers[a.query.id] = a.answer;
    EXPECT_EQ(a.answerer, "teacher:flips:2");
  }
  EXPECT_EQ(answers.size(), ds.queries.size()) << "every asked query is answered";
  EXPECT_EQ(static_cast<int>(answers.size()), last.total_labels + 0) << "no skips with flips:2";

  // the same seed and settings without ROS: the same labels and survivors
  auto ov = split(args);
  ov.push_back("output_dir=");  // the reference writes nothing
  const hsbc::SessionConfig cfg = hsbc::load_session(hsbc::default_config_dir() + "/session.yaml", ov,
                                                     hsbc::default_config_dir());
  hsbc::Session ref(cfg);
  std::vector<int> survivors;
  for (int r = 0; r < cfg.rounds; ++r) survivors.push_back(ref.run_round().survivors);
  const auto& labels = ref.learner().labels();
  ASSERT_EQ(labels.size(), answers.size());
  for (const auto& l : labels) {
    ASSERT_EQ(answers.count(l.query.id), 1u) << l.query.id;
    EXPECT_EQ(answers[l.query.id], l.answer) << "query " << l.query.id;
  }
  const auto rows = read_csv(dir + "/rounds.csv");
  ASSERT_EQ(rows.size(), survivors.size() + 1);
  int col = -1;
  for (size_t i = 0; i < rows[0].size(); ++i)
    if (rows[0][i] == "survivors") col = static_cast<int>(i);
  ASSERT_GE(col, 0);
  for (size_t r = 0; r < survivors.size(); ++r) EXPECT_EQ(std::stoi(rows[r + 1][col]), survivors[r]) << "round " << r;
  EXPECT_EQ(cfg.rounds, last.rounds);

  // planner nodes: each served work, and the learner's counts cover every rollout of the session
  ASSERT_EQ(static_cast<int>(last.planners.size()), planners);
  ASSERT_EQ(static_cast<int>(last.planner_rollouts.size()), planners);
  if (planners > 0) {
    int rollouts = 0, served = 0;
    for (size_t r = 1; r < rows.size(); ++r) rollouts += std::stoi(rows[r][2]);  // rounds.csv column "rollouts"
    rollouts += cfg.eval_rollouts * (cfg.eval_oracle ? 2 : 1);                // the final evaluation
    for (int i = 0; i < planners; ++i) {
      EXPECT_GT(last.planner_rollouts[i], 0) << last.planners[i] << " served nothing";
      EXPECT_GT(results[i], 0) << "no result on " << last.planners[i] << "/result";
      EXPECT_GT(joint_states[i], 0) << "no joint_states from planner_" << i + 1;
      served += last.planner_rollouts[i];
    }
    EXPECT_EQ(served, rollouts);
  }
  EXPECT_EQ(ensembles.back().params.size(), static_cast<size_t>(cfg.members) * ref.learner().ensemble().num_params());
  std::vector<float> ref_params;
  for (int m = 0; m < cfg.members; ++m)
    ref_params.insert(ref_params.end(), ref.learner().ensemble().params(m),
                      ref.learner().ensemble().params(m) + ref.learner().ensemble().num_params());
  EXPECT_EQ(ensembles.back().params, ref_params) << "the node's final ensemble is the ROS-free session's";
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_ros_session");
  return RUN_ALL_TESTS();
}
