#include "hsbc_alignment/ros/planner_node.hpp"

#include <algorithm>

#include <geometry_msgs/TransformStamped.h>

#include <sstream>
#include <stdexcept>

#include "hsbc_alignment/core/rollout_provider.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

PlannerNode::PlannerNode(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  const hsbc::SessionConfig cfg = session_from_params(pnh);
  const int threads = param_or<int>(pnh, "threads", cfg.threads);
  if (threads < 1) throw std::invalid_argument("parameter " + pnh.resolveName("threads") + " must be >= 1");
  const double rate = param_or<double>(pnh, "publish_rate", 30.0);
  if (!(rate >= 0)) throw std::invalid_argument("parameter " + pnh.resolveName("publish_rate") + " must be >= 0");
  publish_period_ = rate > 0 ? 1.0 / rate : 0.0;
  frame_id_ = param_or<std::string>(pnh, "frame_id", "world");
  std::string node = ros::this_node::getName();
  if (!node.empty() && node[0] == '/') node.erase(0, 1);
  frame_prefix_ = param_or<std::string>(pnh, "frame_prefix", node + "/");

  task_ = std::make_shared<hsbc::Task>(cfg.task);
  planner_ = std::make_unique<hsbc::MppiPlanner>(task_, threads);
  fingerprint_ = hsbc::task_fingerprint(*task_);
  viz_ = task_->make_data();
  const mjModel* m = task_->model();
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE) continue;
    joints_.push_back(j);
    const char* n = mj_id2name(m, mjOBJ_JOINT, j);
    joint_msg_.name.push_back(n ? n : "joint" + std::to_string(j));
  }
  joint_msg_.position.resize(joints_.size());
  joint_msg_.velocity.resize(joints_.size());
  for (int b = 0; b < m->nbody; ++b) {
    const char* n = mj_id2name(m, mjOBJ_BODY, b);
    body_frames_.push_back(frame_prefix_ + (n && *n ? n : "body" + std::to_string(b)));
  }
  joint_pub_ = pnh.advertise<sensor_msgs::JointState>("joint_states", 10);
  tf_ = std::make_unique<tf2_ros::TransformBroadcaster>();
  server_ = std::make_unique<Server>(pnh, "plan", [this](const auto& g) { execute(g); }, false);
  server_->start();
  ROS_INFO("planner: task %s (fingerprint %s), %d threads, action %s", task_->spec().name.c_str(), fingerprint_.c_str(),
           threads, pnh.resolveName("plan").c_str());
}

void PlannerNode::publish_state(const mjData& d) {
  const mjModel* m = task_->model();
  const ros::Time now = ros::Time::now();
  for (size_t i = 0; i < joints_.size(); ++i) {
    joint_msg_.position[i] = d.qpos[m->jnt_qposadr[joints_[i]]];
    joint_msg_.velocity[i] = d.qvel[m->jnt_dofadr[joints_[i]]];
  }
  joint_msg_.header.stamp = now;
  joint_pub_.publish(joint_msg_);
  mju_copy(viz_->qpos, d.qpos, m->nq);
  mj_kinematics(m, viz_.get());
  std::vector<geometry_msgs::TransformStamped> tfs;
  for (int b = 1; b < m->nbody; ++b) {  // body 0 is the world
    geometry_msgs::TransformStamped t;
    t.header.stamp = now;
    t.header.frame_id = frame_id_;
    t.child_frame_id = body_frames_[b];
    t.transform.translation.x = viz_->xpos[3 * b];
    t.transform.translation.y = viz_->xpos[3 * b + 1];
    t.transform.translation.z = viz_->xpos[3 * b + 2];
    t.transform.rotation.w = viz_->xquat[4 * b];
    t.transform.rotation.x = viz_->xquat[4 * b + 1];
    t.transform.rotation.y = viz_->xquat[4 * b + 2];
    t.transform.rotation.z = viz_->xquat[4 * b + 3];
    tfs.push_back(t);
  }
  tf_->sendTransform(tfs);
}

void PlannerNode::execute(const hsbc_alignment::PlanTrajectoryGoalConstPtr& goal) {
  hsbc_alignment::PlanTrajectoryResult result;
  auto abort = [&](const std::string& why) {
    ROS_WARN("planner: goal refused: %s", why.c_str());
    result.message = why;
    server_->setAborted(result, why);
  };
  if (!goal->task_fingerprint.empty() && goal->task_fingerprint != fingerprint_)
    return abort("task fingerprint " + goal->task_fingerprint + " is not this planner's task (" + task_->spec().name +
                 ", " + fingerprint_ + "): start the planner with the learner's task settings");
  std::unique_ptr<hsbc::RewardEnsemble> ensemble;
  hsbc::RolloutRequest req;
  try {
    req = from_goal(*goal, ensemble);
    if (!goal->start_qpos.empty() &&
        (goal->start_qpos.size() != static_cast<size_t>(task_->nq()) || goal->start_qvel.size() != static_cast<size_t>(task_->nv())))
      throw std::invalid_argument("goal.start_qpos/start_qvel: the task has nq = " + std::to_string(task_->nq()) +
                                  ", nv = " + std::to_string(task_->nv()));
  } catch (const std::exception& e) {
    return abort(e.what());
  }
  hsbc_alignment::PlanTrajectoryFeedback fb;
  fb.length = req.length;
  const ros::WallTime started = ros::WallTime::now();
  ros::WallTime last_fb = started, last_viz;
  req.progress = [&](int done, const mjData& d) {
    const ros::WallTime now = ros::WallTime::now();
    // at most 10 Hz, and none within ~0.1 s of the end: the result says it, and a feedback that arrives after the
    // result (another topic: the order is not kept) makes the client report a goal it is "not tracking"
    const double left = (now - started).toSec() / std::max(done, 1) * (req.length - done);
    if (done < req.length && (now - last_fb).toSec() >= 0.1 && left >= 0.1) {
      fb.steps_done = done;
      server_->publishFeedback(fb);
      last_fb = now;
    }
    if (publish_period_ > 0 && (now - last_viz).toSec() >= publish_period_) {
      publish_state(d);
      last_viz = now;
    }
    return ros::ok() && !server_->isPreemptRequested();
  };
  hsbc::Trajectory traj;
  try {
    if (goal->start_qpos.empty()) {
      traj = planner_->rollout(req);
    } else {
      hsbc::DataPtr start = task_->make_data();
      mju_copy(start->qpos, goal->start_qpos.data(), task_->nq());
      mju_copy(start->qvel, goal->start_qvel.data(), task_->nv());
      mj_forward(task_->model(), start.get());
      traj = planner_->rollout_from(req, start.get());
    }
  } catch (const std::exception& e) {
    return abort(e.what());
  }
  result.trajectory = to_msg(traj, fingerprint_);
  if (traj.length() < req.length && !traj.unstable) {  // cancelled
    result.message = "cancelled after " + std::to_string(traj.length()) + " of " + std::to_string(req.length) + " steps";
    server_->setPreempted(result, result.message);
    return;
  }
  if (traj.unstable) result.message = "the simulation went unstable after " + std::to_string(traj.length()) + " steps";
  server_->setSucceeded(result);
}

}  // namespace hsbc_ros
