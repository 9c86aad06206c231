// planner: see include/hsbc_alignment/ros/planner_node.hpp
#include "hsbc_alignment/ros/planner_node.hpp"
#include "hsbc_alignment/ros/node_main.hpp"

int main(int argc, char** argv) { return hsbc_ros::run_node<hsbc_ros::PlannerNode>(argc, argv, "planner"); }
