#include "hsbc_alignment/core/evaluation.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace hsbc {

void EvalSettings::validate() const {
  if (rollouts < 1) throw std::invalid_argument("eval.rollouts: must be >= 1");
  if (length < 1) throw std::invalid_argument("eval.length: must be >= 1");
  if (pearson_steps < 2) throw std::invalid_argument("eval.pearson_steps: must be >= 2");
  mppi.validate("eval.mppi");
}

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = std::min(a.size(), b.size());
  if (n < 2) return std::numeric_limits<double>::quiet_NaN();
  double ma = 0, mb = 0;
  for (size_t i = 0; i < n; ++i) ma += a[i], mb += b[i];
  ma /= n, mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  if (saa <= 0 || sbb <= 0) return std::numeric_limits<double>::quiet_NaN();
  return sab / std::sqrt(saa * sbb);
}

std::vector<RolloutRequest> evaluation_requests(const RewardEnsemble* ensemble, const EvalSettings& s, uint64_t seed) {
  s.validate();
  std::vector<RolloutRequest> reqs;
  for (int i = 0; i < s.rollouts; ++i) {
    RolloutRequest req;
    req.mode = PolicyMode::kMppi;
    req.ensemble = ensemble;
    req.mppi = s.mppi;
    req.length = s.length;
    req.seed = mix_seed(seed, 0x4556414C, static_cast<uint64_t>(i));
    reqs.push_back(req);
  }
  return reqs;
}

EvalResult score_evaluation(const std::vector<Trajectory>& rollouts, const RewardEnsemble* corr, const EvalSettings& s) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EvalResult r;
  MlpWorkspace ws;
  for (const Trajectory& t : rollouts) {
    r.returns.push_back(t.true_return());  // NaN without a ground truth
    double p = nan, learned = nan;
    if (corr && t.length() > 0) {
      std::vector<float> rb(t.length());
      corr->forward_mean(t.features, ws, rb.data());
      learned = 0;
      for (float v : rb) learned += v;
      if (!t.true_reward.empty()) {  // over the first pearson_steps, from their own pass (the same bits as always)
        const int n = std::min(t.length(), s.pearson_steps);
        std::vector<float> rn(n);
        corr->forward_mean(t.features.leftCols(n), ws, rn.data());
        std::vector<double> a(rn.begin(), rn.end()), b(t.true_reward.begin(), t.true_reward.begin() + n);
        p = pearson(a, b);
      }
    }
    r.pearson.push_back(p);
    r.learned_reward_returns.push_back(learned);
  }
  if (r.returns.empty()) throw std::invalid_argument("evaluation: no rollout to score");
  auto mean_std = [](const std::vector<double>& v, double& mean, double* sd) {
    double sum = 0, sq = 0;
    for (double x : v) sum += x;
    mean = sum / v.size();
    for (double x : v) sq += (x - mean) * (x - mean);
    if (sd) *sd = v.size() > 1 ? std::sqrt(sq / (v.size() - 1)) : 0.0;
  };
  mean_std(r.returns, r.mean_return, &r.std_return);
  mean_std(r.learned_reward_returns, r.mean_learned_reward_return, nullptr);
  double ps = 0;
  int pn = 0;
  for (double v : r.pearson)
    if (std::isfinite(v)) ps += v, ++pn;
  r.mean_pearson = pn ? ps / pn : nan;
  r.rollouts = rollouts;
  return r;
}

EvalResult evaluate(RolloutProvider& provider, const Task& task, const RewardEnsemble* ensemble, const EvalSettings& s,
                    uint64_t seed, const RewardEnsemble* scored) {
  if (!task.has_true_reward() && !ensemble)
    throw std::invalid_argument("evaluation: task '" + task.spec().name + "' has no ground-truth reward to plan on");
  const auto t0 = std::chrono::steady_clock::now();
  EvalResult r = score_evaluation(plan_all(provider, evaluation_requests(ensemble, s, seed)), ensemble ? ensemble : scored, s);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

EvalResult evaluate(MppiPlanner& planner, const RewardEnsemble* ensemble, const EvalSettings& s, uint64_t seed,
                    const RewardEnsemble* scored) {
  LocalRolloutProvider local(planner);
  return evaluate(local, planner.task(), ensemble, s, seed, scored);
}

}  // namespace hsbc
