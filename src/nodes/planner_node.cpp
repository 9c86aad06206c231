// planner: see include/hsbc_alignment/ros/planner_node.hpp
#include <ros/ros.h>

#include "hsbc_alignment/ros/planner_node.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "planner");
  ros::NodeHandle nh, pnh("~");
  try {
    hsbc_ros::PlannerNode node(nh, pnh);
    ros::spin();  // the action server executes goals in its own thread
  } catch (const std::exception& e) {
    ROS_FATAL("planner: %s", e.what());
    return 1;
  }
  return 0;
}
