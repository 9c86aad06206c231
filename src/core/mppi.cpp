#include "hsbc_alignment/core/mppi.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace hsbc {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
constexpr uint64_t kSampleStream = 0x53414D50;
constexpr uint64_t kExploreStream = 0x4558504C;
constexpr uint64_t kStartStream = 0x53544152;

// Spline plans: P knots of nu values at times tau_j = j (H - 1) / (P - 1) control steps from now.
double knot_time(int j, int P, int H) { return static_cast<double>(j) * (H - 1) / (P - 1); }
// The plan's action at time tau (linear between knots; the last knot held beyond it).
void spline_at(const double* knots, int P, int H, int nu, double tau, double* out) {
  const double span = static_cast<double>(H - 1) / (P - 1);
  const double x = std::max(0.0, tau) / span;
  const int j = std::min(P - 2, static_cast<int>(x));
  const double f = std::min(1.0, x - j);
  const double* a = knots + static_cast<size_t>(j) * nu;
  const double* b = a + nu;
  for (int i = 0; i < nu; ++i) out[i] = a[i] + f * (b[i] - a[i]);
}
}  // namespace

MppiPlanner::MppiPlanner(std::shared_ptr<const Task> task, int threads)
    : MppiPlanner(task, std::make_shared<ThreadPool>(threads)) {}

MppiPlanner::MppiPlanner(std::shared_ptr<const Task> task, std::shared_ptr<ThreadPool> pool)
    : task_(std::move(task)), pool_(std::move(pool)) {
  if (!task_) throw std::invalid_argument("MppiPlanner: task is null");
  workers_.resize(pool_->size());
  for (auto& w : workers_) w.data = task_->make_data();
}

Trajectory MppiPlanner::rollout(const RolloutRequest& req) {
  DataPtr env = task_->make_data();
  Rng rng(mix_seed(req.seed, kStartStream));
  task_->reset(env.get(), rng);
  return run(req, env.get());
}

Trajectory MppiPlanner::rollout_from(const RolloutRequest& req, const mjData* start) {
  DataPtr env = task_->make_data();
  task_->copy_state(start, env.get());
  mj_forward(task_->model(), env.get());
  return run(req, env.get());
}

void MppiPlanner::plan_step(const RolloutRequest& req, const mjData* state, int step, std::vector<double>& nominal) {
  const Task& task = *task_;
  const int K = req.mppi.samples, H = req.mppi.horizon, nu = task.nu(), d = task.feature_dim();
  const int C = req.mppi.samples_per_chunk;
  const int chunks = (K + C - 1) / C;
  const bool spline = req.mppi.method == "spline";
  const int P = spline ? req.mppi.knots : H;  // parameters per actuator: knots, or every step's action
  samples_.resize(static_cast<size_t>(K) * P * nu);
  returns_.assign(K, 0.0);
  const auto t0 = Clock::now();
  std::atomic<long long> dropped{0};

  pool_->parallel_for(chunks, [&](int chunk, int wi) {
    Worker& w = workers_[wi];
    const int k0 = chunk * C, k1 = std::min(K, k0 + C), nk = k1 - k0;
    Rng rng(mix_seed(req.seed, kSampleStream, static_cast<uint64_t>(step), static_cast<uint64_t>(chunk)));
    const bool learned = req.ensemble != nullptr;
    if (learned) w.feats.resize(d, static_cast<Eigen::Index>(nk) * H);
    std::vector<double> true_r(learned ? 0 : static_cast<size_t>(nk) * H);
    std::vector<char> ok(nk, 1);
    const auto ts = Clock::now();
    if (spline) w.actions.resize(static_cast<size_t>(H) * nu);
    for (int k = k0; k < k1; ++k) {
      double* a = samples_.data() + static_cast<size_t>(k) * P * nu;
      if (spline && k == 0) {  // the nominal plan itself is a candidate
        std::copy(nominal.begin(), nominal.end(), a);
      } else {
        for (int i = 0; i < P * nu; ++i) a[i] = std::clamp(nominal[i] + req.mppi.sigma * rng.normal(), -1.0, 1.0);
      }
      if (spline) {
        for (int h = 0; h < H; ++h) spline_at(a, P, H, nu, h, w.actions.data() + static_cast<size_t>(h) * nu);
        a = w.actions.data();
      }
      task.copy_state(state, w.data.get());
      const int kk = k - k0;
      for (int h = 0; h < H; ++h) {
        const int col = kk * H + h;
        float* f = learned ? w.feats.col(col).data() : nullptr;
        double* r = learned ? nullptr : &true_r[col];
        if (!task.step(w.data.get(), a + h * nu, f, r)) {
          ok[kk] = 0;
          w.steps += static_cast<long long>(h + 1) * task.spec().frame_skip;
          break;
        }
      }
      if (ok[kk]) w.steps += static_cast<long long>(H) * task.spec().frame_skip;
    }
    w.sim_s += seconds_since(ts);
    if (learned) {
      const auto tr = Clock::now();
      w.rewards.resize(static_cast<size_t>(nk) * H);
      req.ensemble->forward_mean(w.feats, w.ws, w.rewards.data());
      w.reward_s += seconds_since(tr);
      w.states += static_cast<long long>(nk) * H;
    }
    for (int kk = 0; kk < nk; ++kk) {
      if (!ok[kk]) {
        returns_[k0 + kk] = -std::numeric_limits<double>::infinity();
        dropped.fetch_add(1);
        continue;
      }
      double sum = 0;
      for (int h = 0; h < H; ++h) sum += learned ? w.rewards[kk * H + h] : true_r[kk * H + h];
      returns_[k0 + kk] = sum / H;
    }
  });

  double best = -std::numeric_limits<double>::infinity();
  for (double r : returns_) best = std::max(best, r);
  if (std::isfinite(best)) {
    std::vector<double> mean(static_cast<size_t>(P) * nu, 0.0);
    double wsum = 0;
    for (int k = 0; k < K; ++k) {
      if (!std::isfinite(returns_[k])) continue;
      const double wk = std::exp(-(best - returns_[k]) / req.mppi.lambda);
      wsum += wk;
      const double* a = samples_.data() + static_cast<size_t>(k) * P * nu;
      for (int i = 0; i < P * nu; ++i) mean[i] += wk * a[i];
    }
    for (int i = 0; i < P * nu; ++i) nominal[i] = mean[i] / wsum;
  }
  counters_.dropped_samples += dropped.load();
  counters_.wall_seconds += seconds_since(t0);
}

Trajectory MppiPlanner::run(const RolloutRequest& req, mjData* env) {
  const Task& task = *task_;
  if (req.length < 1) throw std::invalid_argument("length: must be >= 1");
  if (req.mode == PolicyMode::kMppi) req.mppi.validate("mppi");
  if (req.random_hold < 1) throw std::invalid_argument("random_hold: must be >= 1");
  if (req.ensemble && req.ensemble->input_dim() != task.feature_dim())
    throw std::invalid_argument("ensemble: input dimension " + std::to_string(req.ensemble->input_dim()) +
                                " does not match the task's " + std::to_string(task.feature_dim()) + " features");
  if (!req.ensemble && req.mode == PolicyMode::kMppi && !task.has_true_reward())
    throw std::invalid_argument("reward: task '" + task.spec().name + "' has no ground-truth reward to plan on");
  for (auto& w : workers_) w.sim_s = w.reward_s = 0, w.steps = w.states = 0;
  const long long dropped0 = counters_.dropped_samples;

  const int nu = task.nu(), d = task.feature_dim(), T = req.length;
  Trajectory traj;
  traj.task = task.spec().name;
  traj.seed = req.seed;
  traj.dt = task.model()->opt.timestep * task.spec().frame_skip;
  traj.features.resize(d, T);
  const bool truth = task.has_true_reward();
  if (truth) traj.true_reward.assign(T, 0.0);
  traj.qpos.resize(task.nq(), T);
  traj.qvel.resize(task.nv(), T);
  traj.actions.resize(nu, T);

  Rng explore(mix_seed(req.seed, kExploreStream));
  const bool spline = req.mode == PolicyMode::kMppi && req.mppi.method == "spline";
  const int P = spline ? req.mppi.knots : req.mppi.horizon;
  std::vector<double> nominal(static_cast<size_t>(P) * nu, 0.0), shifted(nominal.size());
  std::vector<double> u(nu, 0.0);
  int done = 0;
  for (int t = 0; t < T; ++t) {
    if (req.mode == PolicyMode::kMppi) {
      plan_step(req, env, t, nominal);
      for (int i = 0; i < nu; ++i) u[i] = nominal[i];
    } else if (t % req.random_hold == 0) {
      for (int i = 0; i < nu; ++i) u[i] = explore.uniform(-1.0, 1.0);
    }
    std::vector<double> applied = u;
    if (req.exploration_noise > 0)
      for (int i = 0; i < nu; ++i) applied[i] = std::clamp(u[i] + req.exploration_noise * explore.normal(), -1.0, 1.0);
    for (int i = 0; i < task.nq(); ++i) traj.qpos(i, t) = env->qpos[i];
    for (int i = 0; i < task.nv(); ++i) traj.qvel(i, t) = env->qvel[i];
    for (int i = 0; i < nu; ++i) traj.actions(i, t) = applied[i];
    double r = 0;
    const bool ok = task.step(env, applied.data(), traj.features.col(t).data(), truth ? &r : nullptr);
    if (truth) traj.true_reward[t] = r;
    done = t + 1;
    if (!ok) {
      traj.unstable = true;
      done = t;  // the step that went unstable is not kept
      break;
    }
    if (req.mode == PolicyMode::kMppi) {
      if (spline) {  // the knots move one step along the plan (the last one held)
        for (int j = 0; j < P; ++j)
          spline_at(nominal.data(), P, req.mppi.horizon, nu, knot_time(j, P, req.mppi.horizon) + 1.0,
                    shifted.data() + static_cast<size_t>(j) * nu);
        nominal.swap(shifted);
      } else {
        std::rotate(nominal.begin(), nominal.begin() + nu, nominal.end());
        std::fill(nominal.end() - nu, nominal.end(), 0.0);
      }
    }
    if (req.progress && !req.progress(done, *env)) break;
  }
  if (done < T) {
    traj.features.conservativeResize(d, done);
    if (truth) traj.true_reward.resize(done);
    traj.qpos.conservativeResize(task.nq(), done);
    traj.qvel.conservativeResize(task.nv(), done);
    traj.actions.conservativeResize(nu, done);
  }
  for (auto& w : workers_) {
    counters_.sim_seconds += w.sim_s;
    counters_.reward_seconds += w.reward_s;
    counters_.sim_steps += w.steps;
    counters_.reward_states += w.states;
  }
  traj.dropped_samples = static_cast<int>(counters_.dropped_samples - dropped0);
  return traj;
}

}  // namespace hsbc
