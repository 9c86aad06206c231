// synthetic_teacher: see include/hsbc_alignment/ros/synthetic_teacher.hpp
#include "hsbc_alignment/ros/synthetic_teacher.hpp"
#include "hsbc_alignment/ros/node_main.hpp"

int main(int argc, char** argv) { return hsbc_ros::run_node<hsbc_ros::SyntheticTeacher>(argc, argv, "synthetic_teacher"); }
