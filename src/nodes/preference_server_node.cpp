// preference_server: see include/hsbc_alignment/ros/preference_server.hpp
#include <ros/ros.h>

#include "hsbc_alignment/ros/preference_server.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "preference_server");
  ros::NodeHandle nh, pnh("~");
  try {
    hsbc_ros::PreferenceServer server(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("preference_server: %s", e.what());
    return 1;
  }
  return 0;
}
