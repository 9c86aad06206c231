#pragma once
// The main() of the session's helper nodes (preference server, synthetic teacher, planner, clip renderer, query
// markers): construct the node class, spin, and end with the session. With the parameter ~session_status set to the
// learner's status topic (the launch files set /learner/status), the node shuts down cleanly once that topic says
// "done" or "failed", so that a launched session ends by itself when the learner does: exit status 0, every node
// "finished cleanly", no "REQUIRED process has died". Without it (the default) the node runs until it is stopped.
#include <ros/ros.h>

#include <exception>
#include <string>

#include <hsbc_alignment/LearningStatus.h>

#include "hsbc_alignment/ros/launch_directory.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

/// Shuts the node down when the session it serves ends (see above); a no-op subscriber when the topic is empty.
inline ros::Subscriber end_with_session(ros::NodeHandle& nh, const ros::NodeHandle& pnh, const std::string& node) {
  const std::string topic = param_or<std::string>(pnh, "session_status", "");
  if (topic.empty()) return {};
  return nh.subscribe<hsbc_alignment::LearningStatus>(
      topic, 1, [node, topic](const hsbc_alignment::LearningStatus::ConstPtr& m) {
        if (m->state != "done" && m->state != "failed") return;
        ROS_INFO("%s: the session has ended (%s: %s); exiting", node.c_str(), topic.c_str(), m->state.c_str());
        ros::requestShutdown();
      });
}

/// init, Node(nh, pnh), spin until shutdown (or the session's end); a constructor's exception is logged as fatal and
/// gives exit status 1.
template <class Node>
int run_node(int argc, char** argv, const char* name) {
  ros::init(argc, argv, name);
  if (const std::string dir = use_launch_directory(); !dir.empty())
    ROS_DEBUG("%s: relative paths are taken from %s, where roslaunch was started", name, dir.c_str());
  ros::NodeHandle nh, pnh("~");
  try {
    Node node(nh, pnh);
    const ros::Subscriber end = end_with_session(nh, pnh, name);
    ros::spin();  // a node's own threads (action server, renderer) run beside it
  } catch (const std::exception& e) {
    ROS_FATAL("%s: %s", name, e.what());
    return 1;
  }
  return 0;
}

}  // namespace hsbc_ros
