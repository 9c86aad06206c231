#pragma once
// The planner node: owns a task (a MuJoCo model) and an MPPI planner, and plans rollouts for whoever asks through
// the ~plan action (hsbc_alignment/PlanTrajectory): MPPI on a reward ensemble sent with the goal, on the task's
// ground-truth reward, or the random policy; from a given start state or one drawn with the goal's seed. The same
// goal gives the same trajectory on every planner node of the task, whatever its thread count, so a learner may
// spread its rollouts over several planner nodes, on one machine or several.
//   action    ~plan (PlanTrajectory): feedback = steps done; cancel stops the rollout and returns the steps done
//             (preempted); a goal for another task (fingerprint), or a malformed one, is aborted with a message.
//             One goal at a time (actionlib's SimpleActionServer: a new goal preempts the running one).
//   topics    ~joint_states (sensor_msgs/JointState: hinge and slide joints), /tf (every body, in ~frame_id), both
//             while a rollout executes, at most ~publish_rate Hz
//   params    ~config (session YAML; default: the package's config/session.yaml), ~args (the session's
//             "key=value ..." overrides: task=..., task_overrides.*, threads=...; the learner's are fine),
//             ~threads (MPPI worker threads; default: the config's threads), ~publish_rate (Hz, default 30; 0: off),
//             ~frame_id (default "world"), ~frame_prefix (default "<node name>/": tf frames are prefix + body name)
#include <actionlib/server/simple_action_server.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <tf2_ros/transform_broadcaster.h>

#include <memory>
#include <string>
#include <vector>

#include <hsbc_alignment/PlanTrajectoryAction.h>

#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/task.hpp"

namespace hsbc_ros {

class PlannerNode {
 public:
  /// Throws std::invalid_argument naming a bad parameter or config key.
  PlannerNode(ros::NodeHandle nh, ros::NodeHandle pnh);
  const std::string& fingerprint() const { return fingerprint_; }

 private:
  using Server = actionlib::SimpleActionServer<hsbc_alignment::PlanTrajectoryAction>;
  void execute(const hsbc_alignment::PlanTrajectoryGoalConstPtr& goal);
  void publish_state(const mjData& d);

  ros::NodeHandle nh_, pnh_;
  std::shared_ptr<const hsbc::Task> task_;
  std::unique_ptr<hsbc::MppiPlanner> planner_;
  std::string fingerprint_;
  double publish_period_ = 1.0 / 30;
  std::string frame_id_, frame_prefix_;
  hsbc::DataPtr viz_;                    // kinematics of the executed state, for tf
  std::vector<int> joints_;              // hinge and slide joints, published in JointState
  sensor_msgs::JointState joint_msg_;
  std::vector<std::string> body_frames_;
  ros::Publisher joint_pub_;
  std::unique_ptr<tf2_ros::TransformBroadcaster> tf_;
  std::unique_ptr<Server> server_;
};

}  // namespace hsbc_ros
