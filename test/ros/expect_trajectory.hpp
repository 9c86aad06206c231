#pragma once
// Shared by the ROS test suites: two trajectories hold exactly the same steps.
#include <gtest/gtest.h>

#include "hsbc_alignment/core/trajectory.hpp"

inline void expect_same_steps(const hsbc::Trajectory& a, const hsbc::Trajectory& b) {
  ASSERT_EQ(a.length(), b.length());
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_TRUE(a.features == b.features);
  EXPECT_TRUE(a.qpos == b.qpos);
  EXPECT_TRUE(a.qvel == b.qvel);
  EXPECT_TRUE(a.actions == b.actions);
  EXPECT_EQ(a.true_reward, b.true_reward);
}
