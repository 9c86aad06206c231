// clip_renderer: see include/hsbc_alignment/ros/clip_renderer.hpp
#include <ros/ros.h>

#include "hsbc_alignment/ros/clip_renderer.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "clip_renderer");
  ros::NodeHandle nh, pnh("~");
  try {
    hsbc_ros::ClipRenderer node(nh, pnh);
    ros::spin();  // rendering runs in the node's worker thread
  } catch (const std::exception& e) {
    ROS_FATAL("clip_renderer: %s", e.what());
    return 1;
  }
  return 0;
}
