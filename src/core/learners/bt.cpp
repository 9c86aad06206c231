// The Bradley-Terry ensemble and its registration.
#include "hsbc_alignment/core/learners/bt.hpp"

#include <algorithm>
#include <stdexcept>

#include "hsbc_alignment/core/learner_math.hpp"

namespace hsbc {

using namespace learner_math;

namespace {
[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument(field + ": " + what);
}
}  // namespace

void BtSettings::bind(LearnerParams& p) {
  p.add("lr", lr, "Adam learning rate")
      .add("weight_decay", weight_decay, "L2 weight decay added to the gradient")
      .add("steps", steps, "Adam steps per member and round")
      .add("minibatch", minibatch, "pairs per step, drawn without replacement (all pairs when fewer)");
}

void BtSettings::validate() const {
  if (members < 2) bad("members", "must be >= 2");
  if (!(temperature > 0)) bad("bt_temperature", "must be > 0");
  if (!(lr > 0)) bad(name + ".lr", "must be > 0");
  if (!(weight_decay >= 0)) bad(name + ".weight_decay", "must be >= 0");
  if (steps < 1) bad(name + ".steps", "must be >= 1");
  if (minibatch < 1) bad(name + ".minibatch", "must be >= 1");
  if (tce_order < 1) bad(name + ".order", "must be >= 1");
}

BtSettings BtSettings::in(const LearnerContext& c) const {
  BtSettings s = *this;
  s.members = c.members;
  if (c.task) s.temperature = c.task->bt_temperature;
  return s;
}

void BtSettings::validate(const LearnerContext& c) const { in(c).validate(); }

std::unique_ptr<PreferenceLearner> BtSettings::make(const LearnerContext& c) const {
  return std::make_unique<BtLearner>(c.input_dim, in(c), c.seed, c.pool);
}

BtLearner::BtLearner(int input_dim, const BtSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool)
    : s_(s), seed_(seed), pool_(std::move(pool)) {
  s_.validate();
  if (!pool_) pool_ = std::make_shared<ThreadPool>(1);
  ensemble_ = RewardEnsemble(s_.members, input_dim, mix_seed(seed, 0x42544C4E));
}

void BtLearner::add_batch(const std::vector<LabeledQuery>& batch) {
  const size_t first = labels_.size();
  store_batch(batch, ensemble_.input_dim());
  for (size_t i = first; i < labels_.size(); ++i) usable_.push_back(static_cast<int>(i));
}

double fit_bradley_terry(RewardEnsemble& e, int m, const std::vector<BtSample>& samples, const BtFit& f, Rng& rng) {
  const int n = static_cast<int>(samples.size());
  if (n == 0) return 0;
  const int B = std::min(n, f.minibatch);
  const int P = e.num_params();
  Adam adam(P, f.lr, f.weight_decay);
  AlignedFloats grad(P);
  std::vector<float> diff;
  MlpWorkspace ws;
  std::vector<BtSample> pick(samples);
  const int L = samples[0].label->query.first.length();
  MatrixXf x(e.input_dim(), static_cast<Eigen::Index>(2 * B) * L);
  Eigen::Matrix<float, 1, Eigen::Dynamic> dout(1, x.cols());
  double loss = 0;
  for (int step = 0; step < f.steps; ++step) {
    if (B < n) {  // a fresh random minibatch without replacement
      for (int i = 0; i < B; ++i) std::swap(pick[i], pick[i + static_cast<int>(rng.below(n - i))]);
    }
    for (int j = 0; j < B; ++j) {
      const auto& q = pick[j].label->query;
      if (q.first.length() != L) throw std::invalid_argument("bt: every segment must have the same length");
      x.middleCols(static_cast<Eigen::Index>(2 * j) * L, L) = q.first.features;
      x.middleCols(static_cast<Eigen::Index>(2 * j + 1) * L, L) = q.second.features;
    }
    e.forward(m, x, ws);
    pair_differences(ws.out, B, L, diff);
    std::fill(grad.begin(), grad.end(), 0.f);
    loss = 0;
    for (int j = 0; j < B; ++j) {
      const double y = pick[j].target;
      const double z = f.temperature * diff[j];
      double dz;  // dLoss / dz of the pair
      if (f.loss == BtLoss::kCrossEntropy) {
        loss -= (y * log_sigmoid(z) + (1 - y) * log_sigmoid(-z)) / B;
        dz = sigmoid(z) - y;
      } else {  // y L(P) + (1 - y) L(1 - P), L the loss of the probability given to the answer
        const double p = sigmoid(z), dp = p * (1 - p);  // dP / dz
        auto term = [&](double q, double& dq) {          // L(q) and dL/dq
          if (f.loss == BtLoss::kMae) {
            dq = -1;
            return 1 - q;
          }
          double l = 0, pw = 1;
          dq = 0;
          for (int i = 1; i <= f.tce_order; ++i) {
            dq -= pw;  // d/dq (1-q)^i / i = -(1-q)^(i-1)
            pw *= 1 - q;
            l += pw / i;
          }
          return l;
        };
        double d1, d0;
        const double l1 = term(p, d1), l0 = term(1 - p, d0);
        loss += (y * l1 + (1 - y) * l0) / B;
        dz = (y * d1 - (1 - y) * d0) * dp;
      }
      const float per = static_cast<float>(f.temperature * dz / B / L);
      dout.segment(static_cast<Eigen::Index>(2 * j) * L, L).setConstant(per);
      dout.segment(static_cast<Eigen::Index>(2 * j + 1) * L, L).setConstant(-per);
    }
    e.backward(m, x, dout, ws, grad.data());
    adam.step(e.params(m), grad.data());
  }
  return loss;
}

double bt_target(Answer a) { return a == Answer::kFirst ? 1.0 : a == Answer::kSecond ? 0.0 : 0.5; }

UpdateStats BtLearner::update(int round) {
  UpdateStats st;
  const auto t0 = Clock::now();
  const int M = ensemble_.members();
  st.survivors = M;
  if (usable_.empty()) return st;
  std::vector<BtSample> samples;
  for (int i : usable_) samples.push_back({&labels_[i], bt_target(labels_[i].answer)});
  const BtFit& fit = s_;
  std::vector<double> losses(M, 0.0);
  pool_->parallel_for(M, [&](int m, int) {
    Rng rng(mix_seed(seed_, 0x42544D42, static_cast<uint64_t>(round), static_cast<uint64_t>(m)));
    losses[m] = fit_bradley_terry(ensemble_, m, samples, fit, rng);
  });
  for (double l : losses) st.loss += l;
  st.steps_run = M * s_.steps;
  st.train_seconds = seconds_since(t0);
  return st;
}

}  // namespace hsbc

namespace hsbc {
namespace {
struct MaeSettings : BtSettings {
  MaeSettings() {
    name = "mae";
    loss = BtLoss::kMae;
  }
};
struct TceSettings : BtSettings {
  TceSettings() {
    name = "tce";
    loss = BtLoss::kTaylorCe;
  }
  void bind(LearnerParams& p) override {
    BtSettings::bind(p);
    p.add("order", tce_order, "terms of the Taylor series of -log P kept: sum_{i<=order} (1-P)^i / i");
  }
};
}  // namespace
}  // namespace hsbc

HSBC_REGISTER_LEARNER(mae, "Bradley-Terry ensemble trained on the mean absolute error 1 - P of the label's "
                           "probability (robust to false labels)", hsbc::MaeSettings)
HSBC_REGISTER_LEARNER(tce, "Bradley-Terry ensemble trained on the Taylor cross-entropy sum_{i<=order} (1-P)^i / i "
                           "(t-CE, Feng et al. 2020)", hsbc::TceSettings)
HSBC_REGISTER_LEARNER(bt, "the Bradley-Terry ensemble (PEBBLE's reward model): logistic likelihood of the labels",
                      hsbc::BtSettings)
