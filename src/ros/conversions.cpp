#include "hsbc_alignment/ros/conversions.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace hsbc_ros {

namespace {
[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument(field + ": " + what);
}
ros::Time stamp(double t) { return t > 0 ? ros::Time(t) : ros::Time(); }
}  // namespace

hsbc_alignment::Segment to_msg(const hsbc::Segment& s) {
  hsbc_alignment::Segment m;
  const int L = s.length(), d = static_cast<int>(s.features.rows());
  m.traj_seed = s.traj_seed;
  m.start = s.start;
  m.length = L;
  m.feature_dim = d;
  m.features.assign(s.features.data(), s.features.data() + static_cast<size_t>(d) * L);  // column-major = step-major
  m.true_reward = s.true_reward;
  m.nq = static_cast<int>(s.qpos.rows());
  m.nv = static_cast<int>(s.qvel.rows());
  m.qpos.assign(s.qpos.data(), s.qpos.data() + s.qpos.size());
  m.qvel.assign(s.qvel.data(), s.qvel.data() + s.qvel.size());
  return m;
}

hsbc::Segment from_msg(const hsbc_alignment::Segment& m) {
  if (m.length < 1) bad("segment.length", "must be >= 1");
  if (m.feature_dim < 1) bad("segment.feature_dim", "must be >= 1");
  const size_t L = static_cast<size_t>(m.length), d = static_cast<size_t>(m.feature_dim);
  if (m.features.size() != L * d)
    bad("segment.features", "has " + std::to_string(m.features.size()) + " values, length x feature_dim = " + std::to_string(L * d));
  if (!m.true_reward.empty() && m.true_reward.size() != L)
    bad("segment.true_reward", "must be empty or hold one value per step");
  if (m.nq < 0 || m.nv < 0) bad("segment.nq/nv", "must be >= 0");
  if (m.qpos.size() != static_cast<size_t>(m.nq) * (m.nq ? L : 0)) bad("segment.qpos", "must hold nq values per step");
  if (m.qvel.size() != static_cast<size_t>(m.nv) * (m.nv ? L : 0)) bad("segment.qvel", "must hold nv values per step");
  hsbc::Segment s;
  s.traj_seed = m.traj_seed;
  s.start = m.start;
  s.features = Eigen::Map<const hsbc::MatrixXf>(m.features.data(), m.feature_dim, m.length);
  s.true_reward = m.true_reward;
  s.qpos = Eigen::Map<const Eigen::MatrixXd>(m.qpos.data(), m.nq, m.nq ? m.length : 0);
  s.qvel = Eigen::Map<const Eigen::MatrixXd>(m.qvel.data(), m.nv, m.nv ? m.length : 0);
  return s;
}

hsbc_alignment::Query to_msg(const hsbc::Query& q, int64_t group, double posted, double expires) {
  hsbc_alignment::Query m;
  m.id = q.id;
  m.round = q.round;
  m.group = group;
  m.disagreement = q.disagreement;
  m.posted = stamp(posted);
  m.expires = stamp(expires);
  m.first = to_msg(q.first);
  m.second = to_msg(q.second);
  return m;
}

hsbc_alignment::Query to_msg(const hsbc::PendingQuery& p) { return to_msg(p.query, p.group, p.posted, p.expires); }

hsbc_alignment::QueryHeader to_header_msg(const hsbc::PendingQuery& p) {
  hsbc_alignment::QueryHeader h;
  h.id = p.query.id;
  h.round = p.query.round;
  h.group = p.group;
  h.disagreement = p.query.disagreement;
  h.posted = stamp(p.posted);
  h.expires = stamp(p.expires);
  return h;
}

hsbc::Query from_msg(const hsbc_alignment::Query& m) {
  hsbc::Query q;
  q.id = m.id;
  q.round = m.round;
  q.disagreement = m.disagreement;
  q.first = from_msg(m.first);
  q.second = from_msg(m.second);
  return q;
}

uint8_t to_answer_code(hsbc::Answer a) { return static_cast<uint8_t>(a); }

bool from_answer_code(uint8_t code, hsbc::Answer& out) {
  switch (code) {
    case hsbc_alignment::Answer::FIRST: out = hsbc::Answer::kFirst; return true;
    case hsbc_alignment::Answer::SECOND: out = hsbc::Answer::kSecond; return true;
    case hsbc_alignment::Answer::EQUAL: out = hsbc::Answer::kEqual; return true;
    case hsbc_alignment::Answer::SKIP: out = hsbc::Answer::kSkip; return true;
    default: return false;
  }
}

hsbc_alignment::RewardEnsemble to_msg(const hsbc::RewardEnsemble& e) {
  hsbc_alignment::RewardEnsemble m;
  m.members = e.members();
  m.input_dim = e.input_dim();
  m.hidden = e.hidden();
  m.num_params = e.num_params();
  m.params.reserve(static_cast<size_t>(e.members()) * e.num_params());
  for (int k = 0; k < e.members(); ++k) m.params.insert(m.params.end(), e.params(k), e.params(k) + e.num_params());
  return m;
}

hsbc::RewardEnsemble from_msg(const hsbc_alignment::RewardEnsemble& m) {
  if (m.members < 1) bad("ensemble.members", "must be >= 1");
  if (m.input_dim < 1) bad("ensemble.input_dim", "must be >= 1");
  if (m.hidden < 1) bad("ensemble.hidden", "must be >= 1");
  hsbc::RewardEnsemble e(m.members, m.input_dim, 0, m.hidden);
  if (m.num_params != e.num_params())
    bad("ensemble.num_params", std::to_string(m.num_params) + " does not match the architecture's " + std::to_string(e.num_params()));
  if (m.params.size() != static_cast<size_t>(m.members) * e.num_params())
    bad("ensemble.params", "must hold members x num_params values");
  for (int k = 0; k < m.members; ++k)
    std::copy(m.params.begin() + static_cast<size_t>(k) * e.num_params(),
              m.params.begin() + static_cast<size_t>(k + 1) * e.num_params(), e.params(k));
  return e;
}

hsbc_alignment::Trajectory to_msg(const hsbc::Trajectory& t, const std::string& fingerprint) {
  hsbc_alignment::Trajectory m;
  const int T = t.length();
  m.task = t.task;
  m.task_fingerprint = fingerprint;
  m.seed = t.seed;
  m.dt = t.dt;
  m.length = T;
  m.feature_dim = static_cast<int>(t.features.rows());
  m.features.assign(t.features.data(), t.features.data() + t.features.size());
  m.true_reward = t.true_reward;
  m.nq = static_cast<int>(t.qpos.rows());
  m.nv = static_cast<int>(t.qvel.rows());
  m.nu = static_cast<int>(t.actions.rows());
  m.qpos.assign(t.qpos.data(), t.qpos.data() + t.qpos.size());
  m.qvel.assign(t.qvel.data(), t.qvel.data() + t.qvel.size());
  m.actions.assign(t.actions.data(), t.actions.data() + t.actions.size());
  m.dropped_samples = t.dropped_samples;
  m.unstable = t.unstable;
  return m;
}

hsbc::Trajectory from_msg(const hsbc_alignment::Trajectory& m) {
  if (m.length < 0) bad("trajectory.length", "must be >= 0");
  if (m.feature_dim < 1) bad("trajectory.feature_dim", "must be >= 1");
  if (m.nq < 0 || m.nv < 0 || m.nu < 0) bad("trajectory.nq/nv/nu", "must be >= 0");
  const size_t T = static_cast<size_t>(m.length);
  auto check = [&](const char* field, size_t have, size_t per) {
    if (have != per * T)
      bad(std::string("trajectory.") + field, "has " + std::to_string(have) + " values, " + std::to_string(per) +
                                                   " per step x " + std::to_string(T) + " steps expected");
  };
  check("features", m.features.size(), static_cast<size_t>(m.feature_dim));
  if (!m.true_reward.empty()) check("true_reward", m.true_reward.size(), 1);  // empty: no ground truth
  check("qpos", m.qpos.size(), static_cast<size_t>(m.nq));
  check("qvel", m.qvel.size(), static_cast<size_t>(m.nv));
  check("actions", m.actions.size(), static_cast<size_t>(m.nu));
  hsbc::Trajectory t;
  t.task = m.task;
  t.seed = m.seed;
  t.dt = m.dt;
  t.features = Eigen::Map<const hsbc::MatrixXf>(m.features.data(), m.feature_dim, m.length);
  t.true_reward = m.true_reward;
  t.qpos = Eigen::Map<const Eigen::MatrixXd>(m.qpos.data(), m.nq, m.length);
  t.qvel = Eigen::Map<const Eigen::MatrixXd>(m.qvel.data(), m.nv, m.length);
  t.actions = Eigen::Map<const Eigen::MatrixXd>(m.actions.data(), m.nu, m.length);
  t.dropped_samples = m.dropped_samples;
  t.unstable = m.unstable;
  return t;
}

hsbc_alignment::PlanTrajectoryGoal to_goal(const hsbc::RolloutRequest& r, const std::string& fingerprint) {
  using G = hsbc_alignment::PlanTrajectoryGoal;
  G g;
  if (r.mode == hsbc::PolicyMode::kRandom) {
    g.reward = G::RANDOM;
  } else if (r.ensemble) {
    g.reward = G::ENSEMBLE;
    g.ensemble = to_msg(*r.ensemble);
  } else {
    g.reward = G::GROUND_TRUTH;
  }
  g.task_fingerprint = fingerprint;
  g.seed = r.seed;
  g.length = r.length;
  g.exploration_noise = r.exploration_noise;
  g.samples = r.mppi.samples;
  g.horizon = r.mppi.horizon;
  g.sigma = r.mppi.sigma;
  g.temperature = r.mppi.lambda;
  g.samples_per_chunk = r.mppi.samples_per_chunk;
  g.planner = r.mppi.method;
  g.knots = r.mppi.knots;
  g.random_hold = r.random_hold;
  return g;
}

hsbc::RolloutRequest from_goal(const hsbc_alignment::PlanTrajectoryGoal& g, std::unique_ptr<hsbc::RewardEnsemble>& ensemble) {
  using G = hsbc_alignment::PlanTrajectoryGoal;
  hsbc::RolloutRequest r;
  ensemble.reset();
  switch (g.reward) {
    case G::ENSEMBLE:
      r.mode = hsbc::PolicyMode::kMppi;
      ensemble = std::make_unique<hsbc::RewardEnsemble>(from_msg(g.ensemble));
      r.ensemble = ensemble.get();
      break;
    case G::GROUND_TRUTH: r.mode = hsbc::PolicyMode::kMppi; break;
    case G::RANDOM: r.mode = hsbc::PolicyMode::kRandom; break;
    default: bad("goal.reward", "unknown value " + std::to_string(g.reward) + " (ENSEMBLE 0, GROUND_TRUTH 1, RANDOM 2)");
  }
  // upper bounds far above any task's, so that a mistyped goal is refused instead of exhausting the planner's memory
  if (g.length < 1 || g.length > 1000000) bad("goal.length", "must be in [1, 1000000]");
  if (!(g.exploration_noise >= 0) || !std::isfinite(g.exploration_noise)) bad("goal.exploration_noise", "must be finite and >= 0");
  if (g.start_qpos.empty() != g.start_qvel.empty()) bad("goal.start_qpos/start_qvel", "give both or neither");
  for (double v : g.start_qpos)
    if (!std::isfinite(v)) bad("goal.start_qpos", "must be finite");
  for (double v : g.start_qvel)
    if (!std::isfinite(v)) bad("goal.start_qvel", "must be finite");
  if (g.samples > 1000000) bad("goal.samples", "must be <= 1000000");
  if (g.horizon > 100000) bad("goal.horizon", "must be <= 100000");
  r.seed = g.seed;
  r.length = g.length;
  r.exploration_noise = g.exploration_noise;
  r.mppi.samples = g.samples;
  r.mppi.horizon = g.horizon;
  r.mppi.sigma = g.sigma;
  r.mppi.lambda = g.temperature;
  if (r.mode == hsbc::PolicyMode::kMppi && !(g.temperature > 0)) bad("goal.temperature", "must be > 0");
  r.mppi.samples_per_chunk = g.samples_per_chunk > 0 ? g.samples_per_chunk : 16;
  r.mppi.method = g.planner.empty() ? "mppi" : g.planner;
  if (g.knots > 0) r.mppi.knots = g.knots;
  r.random_hold = g.random_hold > 0 ? g.random_hold : 10;
  if (r.mode == hsbc::PolicyMode::kMppi) r.mppi.validate("goal");
  return r;
}

}  // namespace hsbc_ros
