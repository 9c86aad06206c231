#include "hsbc_alignment/ros/action_rollout_provider.hpp"

#include <deque>
#include <stdexcept>

#include "hsbc_alignment/ros/conversions.hpp"

namespace hsbc_ros {

ActionRolloutProvider::ActionRolloutProvider(const std::vector<std::string>& actions, const std::string& fingerprint,
                                             double wait)
    : names_(actions), fingerprint_(fingerprint), wait_(wait) {
  if (actions.empty()) throw std::invalid_argument("planners: no planner action given");
  for (const auto& a : actions) {
    Planner p;
    p.name = a;
    p.client = std::make_unique<Client>(a, true);  // its own spinner thread
    planners_.push_back(std::move(p));
  }
}

std::vector<int> ActionRolloutProvider::served() const {
  std::vector<int> s;
  for (const auto& p : planners_) s.push_back(p.served);
  return s;
}

std::vector<hsbc::Trajectory> ActionRolloutProvider::plan(const std::vector<hsbc::RolloutRequest>& requests) {
  using State = actionlib::SimpleClientGoalState;
  std::vector<hsbc::Trajectory> out(requests.size());
  std::deque<int> todo;
  for (size_t i = 0; i < requests.size(); ++i) todo.push_back(static_cast<int>(i));
  size_t remaining = requests.size();
  ros::WallTime last_connected = ros::WallTime::now();
  auto give_back = [&](Planner& p, const std::string& why) {
    ROS_WARN("learner: planner %s: %s; its rollout goes to another planner", p.name.c_str(), why.c_str());
    todo.push_front(p.job);
    p.job = -1;
  };
  while (remaining > 0) {
    if (!ros::ok()) {
      for (auto& p : planners_)
        if (p.job >= 0) p.client->cancelGoal();
      throw std::runtime_error("ROS is shutting down; planning stopped");
    }
    bool any_connected = false;
    for (auto& p : planners_) {
      const bool connected = p.client->isServerConnected();
      any_connected = any_connected || connected;
      if (p.job >= 0) {
        const State st = p.client->getState();
        if (st.isDone() && st != State::LOST && !*p.finished) continue;  // its done callback has not run yet
        if (st == State::SUCCEEDED) {
          const auto res = p.client->getResult();
          const hsbc::RolloutRequest& req = requests[static_cast<size_t>(p.job)];
          if (!res) {
            give_back(p, "succeeded without a result");
            continue;
          }
          if (res->trajectory.task_fingerprint != fingerprint_ || res->trajectory.seed != req.seed)
            throw std::runtime_error("planner " + p.name + " returned a trajectory of another task or request (fingerprint " +
                                     res->trajectory.task_fingerprint + ", seed " + std::to_string(res->trajectory.seed) + ")");
          out[static_cast<size_t>(p.job)] = from_msg(res->trajectory);
          --remaining;
          ++p.served;
          p.job = -1;
        } else if (st == State::ABORTED || st == State::REJECTED) {
          const auto res = p.client->getResult();
          throw std::runtime_error("planner " + p.name + " refused a rollout: " +
                                   (res && !res->message.empty() ? res->message : st.getText()));
        } else if (st == State::PREEMPTED || st == State::RECALLED || st == State::LOST) {
          give_back(p, std::string("goal ") + st.toString());
        } else if (!connected) {
          give_back(p, "disconnected");
        }
      }
    }
    if (any_connected) last_connected = ros::WallTime::now();
    for (auto& p : planners_) {
      if (todo.empty()) break;
      if (p.job >= 0 || !p.client->isServerConnected()) continue;
      p.job = todo.front();
      todo.pop_front();
      *p.finished = false;
      p.client->sendGoal(to_goal(requests[static_cast<size_t>(p.job)], fingerprint_),
                         [f = p.finished](const State&, const hsbc_alignment::PlanTrajectoryResultConstPtr&) { *f = true; });
    }
    if (!any_connected && (ros::WallTime::now() - last_connected).toSec() > wait_) {
      std::string names;
      for (const auto& p : planners_) names += (names.empty() ? "" : ", ") + p.name;
      throw std::runtime_error("no planner node answers (" + names + ") for " + std::to_string(wait_) + " s");
    }
    if (!any_connected) ROS_INFO_THROTTLE(5, "learner: waiting for a planner node");
    ros::WallDuration(0.002).sleep();
  }
  return out;
}

}  // namespace hsbc_ros
