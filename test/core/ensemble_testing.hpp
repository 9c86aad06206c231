#pragma once
// Hand-built reward networks for tests of the learners' rules.
#include <algorithm>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc_test {

/// Member m computes r(x) = tanh(relu(sign * x0)): zero everywhere but one path through the network.
inline void set_member(hsbc::RewardEnsemble& e, int m, float sign) {
  const int h = e.hidden(), d = e.input_dim();
  float* p = e.params(m);
  std::fill(p, p + e.num_params(), 0.f);
  const int w1 = 0, w2 = h * d + h, w3 = w2 + h * h + h, w4 = w3 + h * h + h;
  p[w1] = sign;
  p[w2] = 1.f;
  p[w3] = 1.f;
  p[w4] = 1.f;
}

/// A segment of L steps of d features, x0 = v at every step and every other feature 0 (no true reward to speak of:
/// zeros).
inline hsbc::Segment constant_segment(int d, int L, float v) {
  hsbc::Segment s;
  s.features = hsbc::MatrixXf::Zero(d, L);
  s.features.row(0).setConstant(v);
  s.true_reward.assign(L, 0.0);
  return s;
}

}  // namespace hsbc_test
