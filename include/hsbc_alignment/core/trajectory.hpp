#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/core/reward_ensemble.hpp"

namespace hsbc {

/// An executed rollout: states x_t, actions u_t, reward-input features of (x_t, u_t) and the true reward.
struct Trajectory {
  std::string task;
  uint64_t seed = 0;
  double dt = 0.0;                 // seconds per control step
  MatrixXf features;               // feature_dim x T
  std::vector<double> true_reward; // T; empty when the task has no ground-truth reward
  Eigen::MatrixXd qpos, qvel;      // nq x T, nv x T: the states x_t
  Eigen::MatrixXd actions;         // nu x T, normalised to [-1, 1]
  int dropped_samples = 0;         // MPPI sample rollouts dropped as unstable while planning this trajectory
  bool unstable = false;           // the executed simulation went unstable; the trajectory stops before it
  int length() const { return static_cast<int>(features.cols()); }
  double true_return() const;      // NaN without a ground truth
};

/// A segment of a trajectory, copied out so it outlives the trajectory buffer.
struct Segment {
  MatrixXf features;               // feature_dim x L
  std::vector<double> true_reward; // L; empty without a ground truth
  Eigen::MatrixXd qpos, qvel;      // for rendering / replay
  uint64_t traj_seed = 0;
  int start = 0;
  int length() const { return static_cast<int>(features.cols()); }
  double mean_true_reward() const; // NaN without a ground truth
};

Segment make_segment(const Trajectory& t, int start, int length);

enum class Answer { kFirst = 0, kSecond = 1, kEqual = 2, kSkip = 3 };
const char* answer_name(Answer a);

/// A preference query: two segments the hypotheses disagree on.
struct Query {
  int64_t id = -1;
  int round = 0;
  double disagreement = 0.0;
  Segment first, second;
  bool buffer_pair = false;  // drawn between two buffered trajectories (buffer_resample), not new-vs-buffer
};

/// A query and its answer, as stored in the preference dataset.
struct LabeledQuery {
  Query query;
  Answer answer = Answer::kFirst;
  std::string answerer;
  int batch = -1;                 // index of the batch this label was cut with (-1 for EQUAL)
};

}  // namespace hsbc
