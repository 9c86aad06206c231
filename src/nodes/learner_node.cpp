// learner: see include/hsbc_alignment/ros/learner_node.hpp
#include <ros/ros.h>

#include "hsbc_alignment/ros/learner_node.hpp"
#include "hsbc_alignment/ros/node_main.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "learner");
  if (const std::string dir = hsbc_ros::use_launch_directory(); !dir.empty())
    ROS_INFO("learner: relative paths are taken from %s, where roslaunch was started", dir.c_str());
  ros::NodeHandle nh, pnh("~");
  try {
    hsbc_ros::LearnerNode node(nh, pnh);
    ros::AsyncSpinner spinner(2);  // callbacks run beside the session thread
    spinner.start();
    const int rc = node.run();
    ros::Duration(0.5).sleep();  // let the last latched status go out
    spinner.stop();
    return rc;
  } catch (const std::exception& e) {
    ROS_FATAL("learner: %s", e.what());
    return 1;
  }
}
