// query_markers: see include/hsbc_alignment/ros/query_markers.hpp
#include <ros/ros.h>

#include "hsbc_alignment/ros/query_markers.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "query_markers");
  ros::NodeHandle nh, pnh("~");
  try {
    hsbc_ros::QueryMarkersNode node(nh, pnh);
    ros::spin();  // the markers are built in the timer's callback (kinematics only: cheap)
  } catch (const std::exception& e) {
    ROS_FATAL("query_markers: %s", e.what());
    return 1;
  }
  return 0;
}
