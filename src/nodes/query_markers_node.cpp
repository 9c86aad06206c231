// query_markers: see include/hsbc_alignment/ros/query_markers.hpp
#include "hsbc_alignment/ros/query_markers.hpp"
#include "hsbc_alignment/ros/node_main.hpp"

int main(int argc, char** argv) { return hsbc_ros::run_node<hsbc_ros::QueryMarkersNode>(argc, argv, "query_markers"); }
