// Ground-truth rewards of the built-in tasks (the spec's formulas), registered by name.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "hsbc_alignment/core/task.hpp"

namespace hsbc {

namespace {

int need_joint(const mjModel* m, const char* name, const char* reward) {
  const int j = mj_name2id(m, mjOBJ_JOINT, name);
  if (j < 0)
    throw std::invalid_argument(std::string("task.true_reward: '") + reward + "' needs a joint named '" + name + "'");
  return j;
}

TrueRewardFn cartpole_swingup(const mjModel* m) {
  const int slider = need_joint(m, "slider", "cartpole_swingup");
  const int hinge = need_joint(m, "hinge", "cartpole_swingup");
  const int qx = m->jnt_qposadr[slider], qth = m->jnt_qposadr[hinge], vth = m->jnt_dofadr[hinge];
  return [=](const mjData* d, const double* u) {
    const double x = d->qpos[qx], th = d->qpos[qth], thdot = d->qvel[vth];
    return (std::cos(th) + 1.0) / 2.0 * std::exp(-x * x) * (4.0 + std::exp(-4.0 * u[0] * u[0])) / 5.0 *
           (1.0 + std::exp(-0.5 * thdot * thdot)) / 2.0;
  };
}

TrueRewardFn walker_walk(const mjModel* m) {
  const int rootz = need_joint(m, "rootz", "walker_walk");
  const int rootx = need_joint(m, "rootx", "walker_walk");
  const int rooty = need_joint(m, "rooty", "walker_walk");
  const int qz = m->jnt_qposadr[rootz], qpitch = m->jnt_qposadr[rooty], vx = m->jnt_dofadr[rootx];
  return [=](const mjData* d, const double*) {
    const double z = d->qpos[qz];  // torso height offset from the standing height of the model's qpos0
    const double pitch = d->qpos[qpitch];
    const double stand = (3.0 * std::clamp(1.0 - std::abs(z), 0.0, 1.0) + (std::cos(pitch) + 1.0) / 2.0) / 4.0;
    return stand * std::clamp(d->qvel[vx], 0.0, 1.0);
  };
}

TrueRewardFn humanoid_standup(const mjModel* m) {
  const int torso = mj_name2id(m, mjOBJ_BODY, "torso");
  if (torso < 0) throw std::invalid_argument("task.true_reward: 'humanoid_standup' needs a body named 'torso'");
  const int head = mj_name2id(m, mjOBJ_GEOM, "head");
  return [=](const mjData* d, const double*) {
    const double z = head >= 0 ? d->geom_xpos[3 * head + 2] : d->xpos[3 * torso + 2];
    mjtNum vel[6];
    mj_objectVelocity(m, d, mjOBJ_BODY, torso, vel, 0);  // world frame: angular (3), linear (3)
    const double vxy = std::hypot(vel[3], vel[4]);
    return std::clamp(z / 1.2, 0.0, 1.0) * std::exp(-0.1 * vxy - 0.3 * std::abs(vel[2]));
  };
}

}  // namespace

RewardRegistry::RewardRegistry() {
  factories_["cartpole_swingup"] = cartpole_swingup;
  factories_["walker_walk"] = walker_walk;
  factories_["humanoid_standup"] = humanoid_standup;
}

RewardRegistry& RewardRegistry::instance() {
  static RewardRegistry r;
  return r;
}

void RewardRegistry::add(const std::string& name, TrueRewardFactory factory) { factories_[name] = std::move(factory); }

bool RewardRegistry::has(const std::string& name) const { return factories_.count(name) > 0; }

std::vector<std::string> RewardRegistry::names() const {
  std::vector<std::string> out;
  for (const auto& kv : factories_) out.push_back(kv.first);
  return out;
}

TrueRewardFn RewardRegistry::make(const std::string& name, const mjModel* m) const {
  auto it = factories_.find(name);
  if (it == factories_.end()) {
    std::string known;
    for (const auto& kv : factories_) known += (known.empty() ? "" : ", ") + kv.first;
    throw std::invalid_argument("task.true_reward: unknown reward '" + name + "' (known: " + known + ")");
  }
  return it->second(m);
}

}  // namespace hsbc
