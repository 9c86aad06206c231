// clip_renderer: see include/hsbc_alignment/ros/clip_renderer.hpp
#include "hsbc_alignment/ros/clip_renderer.hpp"
#include "hsbc_alignment/ros/node_main.hpp"

int main(int argc, char** argv) { return hsbc_ros::run_node<hsbc_ros::ClipRenderer>(argc, argv, "clip_renderer"); }
