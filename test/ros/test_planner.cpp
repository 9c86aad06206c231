// rostest: the planner node's action. A goal gives exactly the trajectory of an in-process planner (ensemble,
// ground truth, random policy, given start state); feedback counts steps; cancel returns the steps done; a goal for
// another task or a malformed goal (out of range, not finite) is refused with a message naming the field; JointState
// and tf are published while it executes.
#include <actionlib/client/simple_action_client.h>
#include <gtest/gtest.h>

#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>

#include <functional>
#include <limits>
#include <set>

#include <hsbc_alignment/PlanTrajectoryAction.h>

#include "expect_trajectory.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/rollout_provider.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace {
using Client = actionlib::SimpleActionClient<hsbc_alignment::PlanTrajectoryAction>;
using State = actionlib::SimpleClientGoalState;

struct Fixture : ::testing::Test {
  void SetUp() override {
    ros::NodeHandle pnh("~");
    const auto ov = hsbc_ros::split_overrides(pnh.param<std::string>("args", ""), "args");
    cfg = hsbc::load_session(hsbc::default_config_dir() + "/session.yaml", ov, hsbc::default_config_dir());
    task = std::make_shared<hsbc::Task>(cfg.task);
    local = std::make_unique<hsbc::MppiPlanner>(task, 1);
    client = std::make_unique<Client>("/planner/plan", true);
    ASSERT_TRUE(client->waitForServer(ros::Duration(30))) << "no /planner/plan";
  }
  hsbc::RolloutRequest request(uint64_t seed, int length) const {
    hsbc::RolloutRequest r;
    r.mppi = cfg.task.train_mppi;
    r.length = length;
    r.seed = seed;
    return r;
  }
  hsbc::SessionConfig cfg;
  std::shared_ptr<hsbc::Task> task;
  std::unique_ptr<hsbc::MppiPlanner> local;
  std::unique_ptr<Client> client;
};
}  // namespace

TEST_F(Fixture, GoalsGiveTheInProcessPlannersTrajectories) {
  const std::string fp = hsbc::task_fingerprint(*task);
  hsbc::RewardEnsemble ens(4, task->feature_dim(), 11);
  std::vector<hsbc::RolloutRequest> reqs{request(5, 30), request(6, 30), request(7, 40)};
  reqs[0].ensemble = &ens;
  reqs[0].exploration_noise = 0.2;
  reqs[2].mode = hsbc::PolicyMode::kRandom;  // reqs[1]: the ground-truth reward
  for (const auto& r : reqs) {
    int feedback = 0, last_done = 0;
    client->sendGoal(hsbc_ros::to_goal(r, fp), Client::SimpleDoneCallback(), Client::SimpleActiveCallback(),
                     [&](const hsbc_alignment::PlanTrajectoryFeedbackConstPtr& f) {
                       ++feedback;
                       last_done = f->steps_done;
                       EXPECT_EQ(f->length, r.length);
                     });
    ASSERT_TRUE(client->waitForResult(ros::Duration(60)));
    ASSERT_EQ(client->getState(), State::SUCCEEDED) << client->getResult()->message;
    EXPECT_EQ(client->getResult()->trajectory.task_fingerprint, fp);
    expect_same_steps(hsbc_ros::from_msg(client->getResult()->trajectory), local->rollout(r));
    ros::WallDuration(0.05).sleep();  // feedback travels on its own topic
    // a short rollout may send none (none within ~0.1 s of its end); a long one's progress: CancelReturnsTheStepsDone
    if (feedback > 0) {
      EXPECT_GT(last_done, 0);
    }
    EXPECT_LT(last_done, r.length) << "the last step is reported by the result, not by feedback";
  }
}

TEST_F(Fixture, AGivenStartStateIsUsed) {
  auto goal = hsbc_ros::to_goal(request(3, 20), "");
  goal.start_qpos = {0.3, 0.1};
  goal.start_qvel = {0.0, -0.5};
  client->sendGoal(goal);
  ASSERT_TRUE(client->waitForResult(ros::Duration(60)));
  ASSERT_EQ(client->getState(), State::SUCCEEDED);
  const hsbc::Trajectory t = hsbc_ros::from_msg(client->getResult()->trajectory);
  EXPECT_EQ(t.qpos(0, 0), 0.3);
  EXPECT_EQ(t.qpos(1, 0), 0.1);
  EXPECT_EQ(t.qvel(1, 0), -0.5);
}

TEST_F(Fixture, CancelReturnsTheStepsDone) {
  auto goal = hsbc_ros::to_goal(request(4, 100000), hsbc::task_fingerprint(*task));
  int done = 0;
  client->sendGoal(goal, Client::SimpleDoneCallback(), Client::SimpleActiveCallback(),
                   [&](const hsbc_alignment::PlanTrajectoryFeedbackConstPtr& f) { done = f->steps_done; });
  const ros::WallTime t0 = ros::WallTime::now();
  while (done < 5 && (ros::WallTime::now() - t0).toSec() < 30) ros::WallDuration(0.01).sleep();
  ASSERT_GE(done, 5) << "no progress";
  client->cancelGoal();
  ASSERT_TRUE(client->waitForResult(ros::Duration(30))) << "cancel did not stop the rollout";
  EXPECT_EQ(client->getState(), State::PREEMPTED);
  const hsbc::Trajectory t = hsbc_ros::from_msg(client->getResult()->trajectory);
  EXPECT_GE(t.length(), done);
  EXPECT_LT(t.length(), 100000);
  EXPECT_NE(client->getResult()->message.find("cancelled"), std::string::npos);
}

TEST_F(Fixture, GoalsForAnotherTaskOrMalformedAreRefused) {
  auto expect_refused = [&](const hsbc_alignment::PlanTrajectoryGoal& g, const std::string& says) {
    client->sendGoal(g);
    ASSERT_TRUE(client->waitForResult(ros::Duration(30)));
    EXPECT_EQ(client->getState(), State::ABORTED);
    EXPECT_NE(client->getResult()->message.find(says), std::string::npos) << client->getResult()->message;
  };
  auto g = hsbc_ros::to_goal(request(1, 10), "0123456789abcdef");
  expect_refused(g, "fingerprint");
  g = hsbc_ros::to_goal(request(1, 0), "");
  expect_refused(g, "goal.length");
  g = hsbc_ros::to_goal(request(1, 10), "");
  g.reward = 7;
  expect_refused(g, "goal.reward");
  hsbc::RewardEnsemble wrong(2, task->feature_dim() + 1, 1);
  auto r = request(1, 10);
  r.ensemble = &wrong;
  expect_refused(hsbc_ros::to_goal(r, ""), "input dimension");
  g = hsbc_ros::to_goal(request(1, 10), "");
  g.start_qpos = {0.0};
  g.start_qvel = {0.0};
  expect_refused(g, "nq = 2");
  g = hsbc_ros::to_goal(request(1, 10), "");
  g.temperature = 0;
  expect_refused(g, "goal.temperature");
  // out of range and not finite: each refused naming its field
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  struct Bad {
    std::function<void(hsbc_alignment::PlanTrajectoryGoal&)> edit;
    std::string says;
  };
  for (const Bad& b : std::vector<Bad>{
           {[](auto& x) { x.length = -5; }, "goal.length"},
           {[](auto& x) { x.length = 2000000000; }, "goal.length"},
           {[&](auto& x) { x.exploration_noise = nan; }, "goal.exploration_noise"},
           {[&](auto& x) { x.exploration_noise = inf; }, "goal.exploration_noise"},
           {[&](auto& x) { x.start_qpos = {nan, 0.0}, x.start_qvel = {0.0, 0.0}; }, "goal.start_qpos"},
           {[&](auto& x) { x.start_qpos = {0.0, 0.0}, x.start_qvel = {0.0, inf}; }, "goal.start_qvel"},
           {[](auto& x) { x.start_qpos = {0.0, 0.0}, x.start_qvel.clear(); }, "give both or neither"},
           {[](auto& x) { x.samples = 0; }, "goal.samples"},
           {[](auto& x) { x.samples = 2000000000; }, "goal.samples"},
           {[](auto& x) { x.horizon = -1; }, "goal.horizon"},
           {[&](auto& x) { x.sigma = nan; }, "goal.sigma"},
           {[&](auto& x) { x.temperature = inf; }, "goal.lambda"},
           {[](auto& x) { x.planner = "cem"; }, "unknown planner"},
           {[](auto& x) { x.planner = "spline", x.knots = 1; }, "goal.knots"}}) {
    g = hsbc_ros::to_goal(request(1, 10), "");
    b.edit(g);
    expect_refused(g, b.says);
  }
  // and the planner still serves a good goal afterwards
  client->sendGoal(hsbc_ros::to_goal(request(2, 10), ""));
  ASSERT_TRUE(client->waitForResult(ros::Duration(30)));
  EXPECT_EQ(client->getState(), State::SUCCEEDED);
}

TEST_F(Fixture, ExecutionIsPublishedAsJointStatesAndTf) {
  ros::NodeHandle nh;
  std::vector<sensor_msgs::JointState> js;
  std::set<std::string> frames;
  auto s1 = nh.subscribe<sensor_msgs::JointState>("/planner/joint_states", 100,
                                                  [&](const sensor_msgs::JointState::ConstPtr& m) { js.push_back(*m); });
  auto s2 = nh.subscribe<tf2_msgs::TFMessage>("/tf", 100, [&](const tf2_msgs::TFMessage::ConstPtr& m) {
    for (const auto& t : m->transforms) {
      EXPECT_EQ(t.header.frame_id, "world");
      frames.insert(t.child_frame_id);
    }
  });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  const ros::WallTime t0 = ros::WallTime::now();
  while ((s1.getNumPublishers() == 0 || s2.getNumPublishers() == 0) && (ros::WallTime::now() - t0).toSec() < 10)
    ros::WallDuration(0.02).sleep();
  client->sendGoal(hsbc_ros::to_goal(request(8, 60), ""));
  ASSERT_TRUE(client->waitForResult(ros::Duration(60)));
  ros::WallDuration(0.3).sleep();
  spinner.stop();
  ASSERT_FALSE(js.empty());
  ASSERT_EQ(js.back().name.size(), 2u);
  EXPECT_EQ(js.back().position.size(), 2u);
  const hsbc::Trajectory t = hsbc_ros::from_msg(client->getResult()->trajectory);
  // every joint state published is a state the rollout went through (or the one it ended in)
  for (const auto& m : js) {
    bool found = false;
    for (int k = 0; k < t.length() && !found; ++k) found = m.position[0] == t.qpos(0, k) && m.position[1] == t.qpos(1, k);
    if (!found) {
      EXPECT_EQ(&m, &js.back()) << "a published state that is not in the trajectory";
    }
  }
  for (int b = 1; b < task->model()->nbody; ++b)
    EXPECT_EQ(frames.count(std::string("planner/") + mj_id2name(task->model(), mjOBJ_BODY, b)), 1u)
        << mj_id2name(task->model(), mjOBJ_BODY, b);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_ros_planner");
  ros::NodeHandle nh;  // keeps the node up across the fixtures
  return RUN_ALL_TESTS();
}
