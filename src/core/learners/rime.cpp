// RIME (Cheng et al., "RIME: Robust Preference-based Reinforcement Learning with Noisy Preferences", ICML 2024), the
// paper's strongest robust baseline, as a learner of this pipeline. Registered as method "rime"; settings `rime:`.
//
// A Bradley-Terry ensemble (as "bt", members kept from round to round: the warm start) whose every round first
// sorts the stored labels by how far the ensemble's prediction is from them, KL_i = -log P(label_i) with P the
// members' mean probability:
//   - trusted: KL_i < tau = -ln(x) + alpha x + min(beta(t) var, max_uncertainty), where x and var are running
//     statistics (max and variance) of the trusted labels' KL so far: the lower bound on the KL of a false label
//     the paper derives, widened early by an uncertainty term whose weight beta(t) falls linearly from beta_init to
//     beta_min over decay_updates rounds;
//   - flipped: KL_i > -ln(flip_tau), labels the ensemble is sure are wrong, trained on with the other answer;
//   - the rest sit the round out.
// Then every member trains on the trusted and flipped labels, and the statistics take the trusted labels' KL.
// Not here: RIME's pre-training of the reward model on intrinsic rewards during an unsupervised exploration phase
// (this pipeline has no such phase; its first rounds plan with a random policy instead).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "hsbc_alignment/core/learner.hpp"
#include "hsbc_alignment/core/learner_math.hpp"
#include "hsbc_alignment/core/learners/bt.hpp"

namespace hsbc {
namespace {

using namespace learner_math;

[[noreturn]] void bad(const std::string& field, const std::string& what) { throw std::invalid_argument(field + ": " + what); }

// The fit's settings (lr, weight_decay, steps, minibatch; temperature from the task) and their defaults are BT's; the
// loss stays the cross-entropy.
struct RimeSettings : LearnerSettings, BtFit {
  int members = kDefaultMembers;  // M (the session's)
  double alpha = 1.0;
  double beta_init = 2.0;
  double beta_min = 0.1;
  int decay_updates = 60;
  double flip_tau = 1e-3;
  double max_uncertainty = 3.0;
  double stats_rate = 0.1;

  void bind(LearnerParams& p) override {
    p.add("lr", lr, "Adam learning rate")
        .add("weight_decay", weight_decay, "L2 weight decay added to the gradient")
        .add("steps", steps, "Adam steps per member and round, on the trusted and flipped labels")
        .add("minibatch", minibatch, "pairs per step, drawn without replacement (all pairs when fewer)")
        .add("alpha", alpha, "trust bound -ln(x) + alpha x, x the running max KL of trusted labels")
        .add("beta_init", beta_init, "weight of the uncertainty term (KL variance) in the first round")
        .add("beta_min", beta_min, "its weight after decay_updates rounds")
        .add("decay_updates", decay_updates, "rounds over which the uncertainty weight falls linearly")
        .add("flip_tau", flip_tau, "labels with P(label) < flip_tau under the ensemble are trained on reversed")
        .add("max_uncertainty", max_uncertainty, "cap on the uncertainty term")
        .add("stats_rate", stats_rate, "rate at which the running mean and max KL follow each round's trusted labels");
  }
  RimeSettings in(const LearnerContext& c) const {
    RimeSettings s = *this;
    s.members = c.members;
    if (c.task) s.temperature = c.task->bt_temperature;
    return s;
  }
  void check() const {
    if (members < 2) bad("members", "must be >= 2");
    if (!(temperature > 0)) bad("bt_temperature", "must be > 0");
    if (!(lr > 0)) bad("rime.lr", "must be > 0");
    if (!(weight_decay >= 0)) bad("rime.weight_decay", "must be >= 0");
    if (steps < 1) bad("rime.steps", "must be >= 1");
    if (minibatch < 1) bad("rime.minibatch", "must be >= 1");
    if (!(alpha >= 0)) bad("rime.alpha", "must be >= 0");
    if (!(beta_init >= 0)) bad("rime.beta_init", "must be >= 0");
    if (!(beta_min >= 0 && beta_min <= beta_init)) bad("rime.beta_min", "must be in [0, beta_init]");
    if (decay_updates < 1) bad("rime.decay_updates", "must be >= 1");
    if (!(flip_tau > 0 && flip_tau < 0.5)) bad("rime.flip_tau", "must be in (0, 0.5)");
    if (!(max_uncertainty >= 0)) bad("rime.max_uncertainty", "must be >= 0");
    if (!(stats_rate > 0 && stats_rate <= 1)) bad("rime.stats_rate", "must be in (0, 1]");
  }
  void validate(const LearnerContext& c) const override { in(c).check(); }
  std::unique_ptr<PreferenceLearner> make(const LearnerContext& c) const override;
};

// Running statistics of the trusted labels' KL (RIME's): mean and max follow each round's at stats_rate, the
// variance is the pooled variance of every trusted KL so far.
struct KlStats {
  double mean = 0, var = 1, max = 0, count = 0;
  void update(const std::vector<double>& kl, double rate) {
    if (kl.empty()) return;
    double m = 0, mx = kl[0];
    for (double v : kl) {
      m += v;
      mx = std::max(mx, v);
    }
    m /= static_cast<double>(kl.size());
    double v2 = 0;
    for (double v : kl) v2 += (v - m) * (v - m);
    v2 /= static_cast<double>(kl.size());
    const double n = static_cast<double>(kl.size()), total = count + n, delta = m - mean;
    var = (var * count + v2 * n + delta * delta * count * n / total) / total;
    mean += delta * rate;
    max += (mx - max) * rate;
    count = total;
  }
};

class RimeLearner : public PreferenceLearner {
 public:
  RimeLearner(int input_dim, const RimeSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool)
      : s_(s), seed_(seed), pool_(std::move(pool)) {
    s_.check();
    if (!pool_) pool_ = std::make_shared<ThreadPool>(1);
    ensemble_ = RewardEnsemble(s_.members, input_dim, mix_seed(seed, 0x52494D45));
  }
  void add_batch(const std::vector<LabeledQuery>& batch) override { store_batch(batch, ensemble_.input_dim()); }
  UpdateStats update(int round) override;
  const RewardEnsemble& ensemble() const override { return ensemble_; }
  RewardEnsemble& mutable_ensemble() override { return ensemble_; }
  std::string method() const override { return "rime"; }
  std::string save_state() const override {
    char b[256];
    std::snprintf(b, sizeof b, "rime %d %a %a %a %a\n", updates_, stats_.mean, stats_.var, stats_.max, stats_.count);
    return b;
  }
  void load_state(const std::string& bytes) override {
    std::istringstream is(bytes);
    std::string tag, mean, var, max, count;
    int updates = -1;
    if (!(is >> tag >> updates >> mean >> var >> max >> count) || tag != "rime" || updates < 0)
      throw std::runtime_error("rime: malformed state (expected 'rime UPDATES MEAN VAR MAX COUNT')");
    KlStats k;
    double* out[] = {&k.mean, &k.var, &k.max, &k.count};
    const std::string* in[] = {&mean, &var, &max, &count};
    for (int i = 0; i < 4; ++i) {
      char* end = nullptr;
      *out[i] = std::strtod(in[i]->c_str(), &end);
      if (end == in[i]->c_str() || *end != '\0' || !std::isfinite(*out[i]))
        throw std::runtime_error("rime: malformed state (not a number: '" + *in[i] + "')");
    }
    updates_ = updates;
    stats_ = k;
  }

 private:
  /// The members' mean probability that each label's first segment is preferred.
  std::vector<double> predicted_first() const;
  RimeSettings s_;
  uint64_t seed_;
  std::shared_ptr<ThreadPool> pool_;
  RewardEnsemble ensemble_;
  KlStats stats_;
  int updates_ = 0;
};

std::unique_ptr<PreferenceLearner> RimeSettings::make(const LearnerContext& c) const {
  return std::make_unique<RimeLearner>(c.input_dim, in(c), c.seed, c.pool);
}

std::vector<double> RimeLearner::predicted_first() const {
  const int n = static_cast<int>(labels_.size()), M = ensemble_.members();
  std::vector<std::vector<double>> per(M, std::vector<double>(n));
  pool_->parallel_for(M, [&](int m, int) {
    MlpWorkspace ws;
    std::vector<float> diff;
    for (int i = 0; i < n; ++i) {
      const auto& q = labels_[i].query;
      const int L = q.first.length();
      MatrixXf x(ensemble_.input_dim(), 2 * L);
      x.leftCols(L) = q.first.features;
      x.rightCols(L) = q.second.features;
      ensemble_.forward(m, x, ws);
      pair_differences(ws.out, 1, L, diff);
      per[m][i] = sigmoid(s_.temperature * diff[0]);
    }
  });
  std::vector<double> p(n, 0.0);
  for (int i = 0; i < n; ++i) {
    for (int m = 0; m < M; ++m) p[i] += per[m][i];  // summed in member order: the same on any thread count
    p[i] /= M;
  }
  return p;
}

UpdateStats RimeLearner::update(int round) {
  UpdateStats st;
  const auto t0 = Clock::now();
  const int M = ensemble_.members();
  st.survivors = M;
  if (labels_.empty()) return st;
  const std::vector<double> p = predicted_first();
  const double x = stats_.max;
  const double beta = std::max(s_.beta_min, s_.beta_init - (s_.beta_init - s_.beta_min) * updates_ / s_.decay_updates);
  const double tau = -std::log(std::max(x, 1e-8)) + s_.alpha * x + std::min(beta * stats_.var, s_.max_uncertainty);
  const double flip_above = -std::log(s_.flip_tau);
  std::vector<BtSample> samples;
  std::vector<double> trusted_kl;
  const double eps = 1e-12;
  for (size_t i = 0; i < labels_.size(); ++i) {
    const double y = bt_target(labels_[i].answer);
    const double kl = -(y * std::log(std::max(p[i], eps)) + (1 - y) * std::log(std::max(1 - p[i], eps)));
    if (labels_[i].answer != Answer::kEqual && kl > flip_above) {
      samples.push_back({&labels_[i], 1.0 - y});  // sure it is wrong: trained on the other answer
    } else if (kl < tau) {
      samples.push_back({&labels_[i], y});
      trusted_kl.push_back(kl);
    }
  }
  const BtFit& fit = s_;
  std::vector<double> losses(M, 0.0);
  if (!samples.empty()) {
    pool_->parallel_for(M, [&](int m, int) {
      Rng rng(mix_seed(seed_, 0x52494D54, static_cast<uint64_t>(round), static_cast<uint64_t>(m)));
      losses[m] = fit_bradley_terry(ensemble_, m, samples, fit, rng);
    });
    st.steps_run = M * s_.steps;
  }
  stats_.update(trusted_kl, s_.stats_rate);
  ++updates_;
  for (double l : losses) st.loss += l;
  st.train_seconds = seconds_since(t0);
  return st;
}

}  // namespace
}  // namespace hsbc

HSBC_REGISTER_LEARNER(rime, "RIME: Bradley-Terry on the labels it trusts (KL under a bound that tightens with training), "
                            "the ones it is sure are wrong reversed", hsbc::RimeSettings)
