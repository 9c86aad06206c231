#pragma once
// Small numerical pieces the learners share: logistic functions, segment-return differences of a forward pass,
// and the checks of a labelled pair's segments.
#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc::learner_math {

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

inline double sigmoid(double z) { return z >= 0 ? 1.0 / (1.0 + std::exp(-z)) : std::exp(z) / (1.0 + std::exp(z)); }
inline double log_sigmoid(double z) { return z >= 0 ? -std::log1p(std::exp(-z)) : z - std::log1p(std::exp(z)); }

/// Segment-mean differences R(seg0) - R(seg1) of a forward pass laid out [seg0 | seg1] per pair.
void pair_differences(const Eigen::Matrix<float, 1, Eigen::Dynamic>& out, int pairs, int L, std::vector<float>& diff);

/// The same from per-state rewards r, where idx maps the batch's columns (laid out [seg0 | seg1] per pair) to
/// entries of r.
void indexed_differences(int pairs, int L, const int* idx, const float* r, std::vector<float>& diff);

/// Adds w / L to dout at the states of a pair's first segment and -w / L at its second's.
inline void add_pair_gradient(int L, const int* idx, double w, float* dout) {
  const float per = static_cast<float>(w / L);
  for (int t = 0; t < L; ++t) dout[idx[t]] += per;
  for (int t = 0; t < L; ++t) dout[idx[L + t]] -= per;
}

/// std::invalid_argument naming the query unless both segments have input_dim rows and the same, non-zero length.
void check_segments(const LabeledQuery& l, int input_dim);

}  // namespace hsbc::learner_math
