#pragma once
// Test helpers for task files: the reason a task is refused with.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "hsbc_alignment/core/task.hpp"

namespace hsbc_test {

/// The std::invalid_argument message a Task built from s throws; a test failure (and "") when it is accepted.
inline std::string refusal(const hsbc::TaskSpec& s) {
  try {
    hsbc::Task t(s);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "task accepted";
  return "";
}

}  // namespace hsbc_test
