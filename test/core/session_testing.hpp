#pragma once
// Test helpers for sessions with files: a fresh temporary directory, reading and writing whole files, and the small
// cartpole session of test/ros/resume.test (6 rounds, M = 8, small MPPI) that the checkpoint tests run.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "hsbc_alignment/config/config_loader.hpp"

namespace hsbc_test {

/// A path under the test's temporary directory, removed if it exists: <tmp>/<prefix>_<name>_<pid>.
inline std::string fresh_dir(const std::string& prefix, const std::string& name) {
  const std::string d = ::testing::TempDir() + prefix + "_" + name + "_" + std::to_string(::getpid());
  std::system(("rm -rf '" + d + "'").c_str());
  return d;
}
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
inline void spit(const std::string& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

/// The small session writing into dir; `more` overrides come last, so they win.
inline hsbc::SessionConfig small_session(const std::string& dir, const std::vector<std::string>& more = {}) {
  std::vector<std::string> ov{"task=cartpole", "method=hsbc", "teacher=flips:2", "gamma=0.2", "seed=7", "rounds=6",
                              "threads=2", "members=8", "max_rollouts_per_round=3",
                              "task_overrides.random_rounds=2", "task_overrides.train_length=60",
                              "task_overrides.eval_length=30", "task_overrides.train_mppi.samples=64",
                              "task_overrides.train_mppi.horizon=10", "task_overrides.eval_mppi.samples=64",
                              "task_overrides.eval_mppi.horizon=10", "output_dir=" + dir};
  ov.insert(ov.end(), more.begin(), more.end());
  const std::string cd = HSBC_TEST_CONFIG_DIR;
  return hsbc::load_session(cd + "/session.yaml", ov, cd);
}

}  // namespace hsbc_test
