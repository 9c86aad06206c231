#include "hsbc_alignment/core/rollout_provider.hpp"

#include <cstdio>
#include <stdexcept>
#include <vector>

#include "hsbc_alignment/core/fnv.hpp"

namespace hsbc {

std::vector<Trajectory> plan_all(RolloutProvider& provider, const std::vector<RolloutRequest>& requests) {
  std::vector<Trajectory> planned = provider.plan(requests);
  if (planned.size() != requests.size())
    throw std::runtime_error("rollout provider returned " + std::to_string(planned.size()) + " trajectories for " +
                             std::to_string(requests.size()) + " requests");
  return planned;
}

std::vector<Trajectory> LocalRolloutProvider::plan(const std::vector<RolloutRequest>& requests) {
  std::vector<Trajectory> out;
  out.reserve(requests.size());
  for (const auto& r : requests) out.push_back(planner_.rollout(r));
  return out;
}

std::string task_fingerprint(const Task& task) {
  Fnv f;
  const TaskSpec& s = task.spec();
  f.str(s.name);
  // the compiled model, timestep / integrator / contact overrides included
  const int size = mj_sizeModel(task.model());
  std::vector<unsigned char> buf(static_cast<size_t>(size));
  mj_saveModel(task.model(), nullptr, buf.data(), size);
  f.bytes(buf.data(), buf.size());
  f.pod(s.frame_skip);
  for (const auto& j : s.start_qpos) {
    f.str(j.joint);
    for (double v : j.values) f.pod(v);
  }
  f.pod(s.start_qpos_noise);
  f.pod(s.start_qvel_noise);
  f.pod(s.settle_steps);
  for (const auto& n : task.feature_names()) f.str(n);
  for (const auto& fs : s.features) f.pod(fs.clip);
  for (size_t i = 0; i < s.features.size(); ++i)  // only scales other than 1: earlier checkpoints stay valid
    if (s.features[i].scale != 1.0) f.pod(i), f.pod(s.features[i].scale);
  f.str(s.true_reward);
  if (!s.true_reward_expression.empty()) {  // a declared reward: its expression, short names and constants
    f.str(s.true_reward_expression.expression);
    for (const auto& kv : s.true_reward_expression.quantities) f.str(kv.first), f.str(kv.second);
    for (const auto& kv : s.true_reward_expression.constants) f.str(kv.first), f.pod(kv.second);
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(f.h));
  return hex;
}

}  // namespace hsbc
