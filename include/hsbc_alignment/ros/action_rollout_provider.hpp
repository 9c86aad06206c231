#pragma once
// Rollouts planned by planner nodes (hsbc_alignment/PlanTrajectory actions): the requests of one call are spread
// over every connected planner, one goal per planner at a time, and come back in request order. A planner that
// disappears, or whose goal is preempted or lost, has its rollout sent to another (a request gives the same
// trajectory on any planner of the task, so re-planning elsewhere changes nothing). Runs in the caller's thread
// (the learner's session thread, never a callback); the clients spin their own queues.
#include <actionlib/client/simple_action_client.h>

#include <atomic>
#include <memory>
#include <ros/ros.h>

#include <memory>
#include <string>
#include <vector>

#include <hsbc_alignment/PlanTrajectoryAction.h>

#include "hsbc_alignment/core/rollout_provider.hpp"

namespace hsbc_ros {

class ActionRolloutProvider : public hsbc::RolloutProvider {
 public:
  /// actions: the planners' action names (e.g. "planner_1/plan"); fingerprint: the learner's task
  /// (hsbc::task_fingerprint), sent with every goal and checked in every result; wait: seconds to wait for a
  /// planner when none is connected before plan() gives up.
  ActionRolloutProvider(const std::vector<std::string>& actions, const std::string& fingerprint, double wait);
  /// Throws std::runtime_error when a planner refuses a request (its message), when no planner is connected for
  /// `wait` seconds, or when ROS shuts down.
  std::vector<hsbc::Trajectory> plan(const std::vector<hsbc::RolloutRequest>& requests) override;
  const std::vector<std::string>& names() const { return names_; }
  /// Rollouts each planner has returned so far (a re-planned one counts where it finished).
  std::vector<int> served() const;

 private:
  using Client = actionlib::SimpleActionClient<hsbc_alignment::PlanTrajectoryAction>;
  struct Planner {
    std::string name;
    std::unique_ptr<Client> client;
    int job = -1;     // request index in flight, -1: idle
    int served = 0;
    // set by the goal's done callback: the client is through with the goal's last transition, so the next goal may
    // be sent (sending it before would make the client's thread report the old goal as "not tracking")
    std::shared_ptr<std::atomic<bool>> finished = std::make_shared<std::atomic<bool>>(false);
  };
  std::vector<std::string> names_;
  std::vector<Planner> planners_;
  std::string fingerprint_;
  double wait_;
};

}  // namespace hsbc_ros
