#pragma once
// Reading node parameters: a missing required parameter or a value of the wrong type throws std::invalid_argument
// naming it (the node logs it and exits non-zero).
#include <ros/ros.h>

#include <stdexcept>
#include <string>

namespace hsbc_ros {

template <class T>
T required_param(const ros::NodeHandle& nh, const std::string& name) {
  T v;
  if (!nh.hasParam(name)) throw std::invalid_argument("parameter " + nh.resolveName(name) + " is required");
  if (!nh.getParam(name, v)) throw std::invalid_argument("parameter " + nh.resolveName(name) + " has the wrong type");
  return v;
}

template <class T>
T param_or(const ros::NodeHandle& nh, const std::string& name, const T& def) {
  if (!nh.hasParam(name)) return def;
  T v;
  if (!nh.getParam(name, v)) throw std::invalid_argument("parameter " + nh.resolveName(name) + " has the wrong type");
  return v;
}

}  // namespace hsbc_ros
