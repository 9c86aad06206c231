#pragma once
// YAML loaders for task and session configs (yaml-cpp; kept out of the ROS-free core, which uses std only).
// Every key is checked: an unknown key, a missing required key or a value of the wrong type throws
// std::invalid_argument naming the key and the file.
#include <string>
#include <vector>

#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/core/task.hpp"

namespace hsbc {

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
