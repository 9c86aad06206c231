#include "hsbc_alignment/core/trajectory.hpp"

#include <limits>
#include <numeric>
#include <stdexcept>

namespace hsbc {

double Trajectory::true_return() const {
  if (true_reward.empty()) return std::numeric_limits<double>::quiet_NaN();
  return std::accumulate(true_reward.begin(), true_reward.end(), 0.0);
}

double Segment::mean_true_reward() const {
  if (true_reward.empty()) return std::numeric_limits<double>::quiet_NaN();
  return std::accumulate(true_reward.begin(), true_reward.end(), 0.0) / static_cast<double>(true_reward.size());
}

Segment make_segment(const Trajectory& t, int start, int length) {
  if (start < 0 || length < 1 || start + length > t.length())
    throw std::out_of_range("segment [" + std::to_string(start) + ", " + std::to_string(start + length) +
                            ") outside a trajectory of length " + std::to_string(t.length()));
  Segment s;
  s.features = t.features.middleCols(start, length);
  if (!t.true_reward.empty()) s.true_reward.assign(t.true_reward.begin() + start, t.true_reward.begin() + start + length);
  s.qpos = t.qpos.middleCols(start, length);
  s.qvel = t.qvel.middleCols(start, length);
  s.traj_seed = t.seed;
  s.start = start;
  return s;
}

const char* answer_name(Answer a) {
  switch (a) {
    case Answer::kFirst: return "FIRST";
    case Answer::kSecond: return "SECOND";
    case Answer::kEqual: return "EQUAL";
    case Answer::kSkip: return "SKIP";
  }
  return "?";
}

}  // namespace hsbc
