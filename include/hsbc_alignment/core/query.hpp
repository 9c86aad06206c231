#pragma once
// Disagreement queries: each new trajectory is paired with the last `buffer_size` trajectories (newest first),
// with `pairs_per_traj` random segment pairs each; a pair is a candidate when the ensemble disagrees on it.
#include <deque>
#include <memory>
#include <vector>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

/// d = 4 n+ n- / M^2 with p_m = [R_m(first) > R_m(second)], segment returns as means.
double disagreement(const RewardEnsemble& e, const Segment& first, const Segment& second, MlpWorkspace& ws);
/// Same from per-member segment returns.
double disagreement_from_returns(const std::vector<double>& r_first, const std::vector<double>& r_second);

struct QuerySettings {
  int buffer_size = 20;
  int segment_length = 50;
  int pairs_per_traj = 2;
  double eta = 0.75;
  void validate() const;
};

class QueryGenerator {
 public:
  explicit QueryGenerator(const QuerySettings& s);
  /// Pairs `traj` with the buffer, scores every pair (disagreement set on each), pushes traj into the buffer.
  /// Returns every scored pair; those with disagreement > eta are the candidates.
  std::vector<Query> add_trajectory(std::shared_ptr<const Trajectory> traj, const RewardEnsemble& e, Rng& rng);
  /// Draws n extra pairs between two different buffered trajectories (random segments), scored like the above.
  /// (Not in the reference: a cheap supplement when a rollout yields too few disagreed pairs.)
  std::vector<Query> resample_buffer(int n, const RewardEnsemble& e, Rng& rng);
  const QuerySettings& settings() const { return s_; }
  size_t buffered() const { return buffer_.size(); }
  void clear() { buffer_.clear(); }
  /// The buffered trajectories, newest first (checkpoints save them; restore_buffer puts them back).
  const std::deque<std::shared_ptr<const Trajectory>>& buffer() const { return buffer_; }
  void restore_buffer(std::deque<std::shared_ptr<const Trajectory>> b) { buffer_ = std::move(b); }

 private:
  std::vector<Query> score(std::vector<std::pair<Segment, Segment>>& pairs, const RewardEnsemble& e);
  QuerySettings s_;
  std::deque<std::shared_ptr<const Trajectory>> buffer_;  // newest first
  MlpWorkspace ws_;
};

}  // namespace hsbc
