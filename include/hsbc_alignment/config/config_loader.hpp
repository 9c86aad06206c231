#pragma once
// YAML loaders for task and session configs (yaml-cpp; kept out of the ROS-free core, which uses std only).
// Every key is checked: an unknown key, a missing required key or a value of the wrong type throws
// std::invalid_argument naming the key and the file.
#include <map>
#include <string>
#include <type_traits>
#include <vector>

#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/core/task.hpp"

namespace hsbc {

/// What a value of type T must be, for the message that refuses one of another type ("a whole number >= 0", "a list
/// of numbers", ...): the config keys' and the ROS parameters'.
template <class T> struct is_vector : std::false_type {};
template <class T, class A> struct is_vector<std::vector<T, A>> : std::true_type {};
template <class T> struct is_map : std::false_type {};
template <class K, class V, class C, class A> struct is_map<std::map<K, V, C, A>> : std::true_type {};
template <class T>
std::string value_kind(bool plural = false) {
  if constexpr (std::is_same_v<T, bool>) return plural ? "true or false values" : "true or false";
  else if constexpr (std::is_integral_v<T> && std::is_unsigned_v<T>) return plural ? "whole numbers >= 0" : "a whole number >= 0";
  else if constexpr (std::is_integral_v<T>) return plural ? "whole numbers" : "a whole number";
  else if constexpr (std::is_floating_point_v<T>) return plural ? "numbers" : "a number";
  else if constexpr (std::is_same_v<T, std::string>) return plural ? "strings" : "a string";
  else if constexpr (is_vector<T>::value) return "a list of " + value_kind<typename T::value_type>(true);
  else if constexpr (is_map<T>::value) return "a mapping";
  else return plural ? "values" : "of the type the key takes";
}

/// Loads a task YAML; model_file relative paths resolve against the YAML file's directory.
TaskSpec load_task_file(const std::string& path);
/// A declared reward (a `true_reward:` block: expression, quantities, constants) stored under `name` in a YAML file
/// of several, e.g. config/rewards/builtin_declared.yaml.
RewardExpressionSpec load_declared_reward(const std::string& path, const std::string& name);

/// Finds a task by name (config/tasks/<name>.yaml under the package's config directory) or by path (any value with a
/// "/" or ending in .yaml or .yml; a relative one from the working directory).
std::string resolve_task(const std::string& name_or_path, const std::string& config_dir);

/// Loads a session YAML and applies overrides "key=value" (dotted keys, e.g. hsbc.max_steps=200).
/// The task is given by the `task` key (a name or a path) and resolved via resolve_task.
SessionConfig load_session(const std::string& path, const std::vector<std::string>& overrides,
                           const std::string& config_dir);

/// The package's config directory: $HSBC_CONFIG_DIR, else the source tree's config/ (compiled in).
std::string default_config_dir();

}  // namespace hsbc
