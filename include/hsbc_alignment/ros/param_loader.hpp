#pragma once
// Reading node parameters: a missing required parameter or a value of the wrong type throws std::invalid_argument
// naming it (the node logs it and exits non-zero).
#include <ros/ros.h>

#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "hsbc_alignment/config/config_loader.hpp"

namespace hsbc_ros {

/// What a parameter of type T must be, for the message when it is not.
template <class T>
std::string param_kind() {
  if constexpr (std::is_same_v<T, std::string>) return "a string (a launch file's <param> of digits needs type=\"str\")";
  else return hsbc::value_kind<T>();
}

template <class T>
T required_param(const ros::NodeHandle& nh, const std::string& name) {
  T v;
  if (!nh.hasParam(name)) throw std::invalid_argument("parameter " + nh.resolveName(name) + " is required");
  if (!nh.getParam(name, v)) throw std::invalid_argument("parameter " + nh.resolveName(name) + " must be " + param_kind<T>());
  return v;
}

template <class T>
T param_or(const ros::NodeHandle& nh, const std::string& name, const T& def) {
  if (!nh.hasParam(name)) return def;
  T v;
  if (!nh.getParam(name, v)) throw std::invalid_argument("parameter " + nh.resolveName(name) + " must be " + param_kind<T>());
  return v;
}

/// Splits "key=value key=value" (the session executable's override syntax, e.g. the ~args parameter); a token
/// without '=' throws std::invalid_argument naming the parameter.
inline std::vector<std::string> split_overrides(const std::string& s, const std::string& param) {
  std::vector<std::string> out;
  std::istringstream is(s);
  std::string tok;
  while (is >> tok) {
    if (tok.find('=') == std::string::npos) throw std::invalid_argument("parameter " + param + ": '" + tok + "' is not key=value");
    out.push_back(tok);
  }
  return out;
}

/// The session settings a node is started with: ~config (a session YAML; default: the package's
/// config/session.yaml) with the overrides of ~args. Throws std::invalid_argument naming a bad parameter or key.
inline hsbc::SessionConfig session_from_params(const ros::NodeHandle& pnh) {
  const std::string config_dir = hsbc::default_config_dir();
  const std::string config = param_or<std::string>(pnh, "config", config_dir + "/session.yaml");
  return hsbc::load_session(config, split_overrides(param_or<std::string>(pnh, "args", ""), pnh.resolveName("args")),
                            config_dir);
}

}  // namespace hsbc_ros
