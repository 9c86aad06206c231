#pragma once
// Where a session's rollouts are planned. A RolloutRequest fixes everything a trajectory depends on (mode, reward,
// MPPI settings, length, seed, exploration noise), and MPPI is bit-identical whatever the thread count, so every
// provider -- the session's own planner, or planner nodes elsewhere -- returns the same trajectories for the same
// requests, and a session's results do not depend on which provider, or how many planners, did the work.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/core/mppi.hpp"

namespace hsbc {

class RolloutProvider {
 public:
  virtual ~RolloutProvider() = default;
  /// Plans every request (in any order, on any number of planners) and returns the trajectories in request order.
  /// Throws std::runtime_error when a request cannot be served (the message says why).
  virtual std::vector<Trajectory> plan(const std::vector<RolloutRequest>& requests) = 0;
};

/// provider.plan(requests), checked: throws std::runtime_error when it returns a different number of trajectories.
std::vector<Trajectory> plan_all(RolloutProvider& provider, const std::vector<RolloutRequest>& requests);

/// Plans the requests one after the other on an in-process MPPI planner.
class LocalRolloutProvider : public RolloutProvider {
 public:
  explicit LocalRolloutProvider(MppiPlanner& planner) : planner_(planner) {}
  std::vector<Trajectory> plan(const std::vector<RolloutRequest>& requests) override;

 private:
  MppiPlanner& planner_;
};

/// A digest of everything about a task that a trajectory depends on (the compiled model with its timestep and
/// options, frame skip, start-state distribution, reward-input features, ground-truth reward). Two processes that
/// loaded the same task agree on it; a planner serving a learner checks it so it never plans on another task.
std::string task_fingerprint(const Task& task);

}  // namespace hsbc
