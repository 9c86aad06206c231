// preference_server: see include/hsbc_alignment/ros/preference_server.hpp
#include "hsbc_alignment/ros/preference_server.hpp"
#include "hsbc_alignment/ros/node_main.hpp"

int main(int argc, char** argv) { return hsbc_ros::run_node<hsbc_ros::PreferenceServer>(argc, argv, "preference_server"); }
