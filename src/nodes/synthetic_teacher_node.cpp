// synthetic_teacher: see include/hsbc_alignment/ros/synthetic_teacher.hpp
#include <ros/ros.h>

#include "hsbc_alignment/ros/synthetic_teacher.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "synthetic_teacher");
  ros::NodeHandle nh, pnh("~");
  try {
    hsbc_ros::SyntheticTeacher teacher(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("synthetic_teacher: %s", e.what());
    return 1;
  }
  return 0;
}
