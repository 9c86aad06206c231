// HSBC: storing batches, the cut, the filter, densify, and its registration. The two trainers are in
// hsbc_reference_trainer.cpp and hsbc_active_set_trainer.cpp.
#include "hsbc_alignment/core/learners/hsbc.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "hsbc_alignment/core/learner_math.hpp"

namespace hsbc {

using namespace learner_math;

namespace {
[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument(field + ": " + what);
}
// The hard vote V_k from a batch's return differences: labels with s*(R0-R1) > margin (a tie never agrees).
int votes_for(const PackedBatch& b, const std::vector<float>& diff, double margin) {
  int v = 0;
  for (int j = 0; j < b.pairs(); ++j) v += (b.sign[j] * diff[j] > margin) ? 1 : 0;
  return v;
}
}  // namespace

// ---------------------------------------------------------------- settings

void HsbcSettings::bind(LearnerParams& p) {
  p.add("kappa", kappa, "surrogate sharpness: each batch's term is -log sigmoid(kappa (S_k - mu c_k))")
      .add("mu", mu, "share of the cut c_k the soft vote S_k is pushed above, in (0, 1]")
      .add("lr", lr, "Adam learning rate")
      .add("weight_decay", weight_decay, "L2 weight decay added to the gradient")
      .add("max_steps", max_steps, "Adam steps per member and round (reference: always all; active_set: at most)")
      .add("trainer", trainer, "active_set (train until every cut is met with margin) | reference (max_steps full steps)")
      .add("check_every", check_every, "active_set: steps between two evaluations on every stored batch")
      .add("stop_margin", stop_margin, "active_set: a label is met when s (R0 - R1) >= stop_margin (segment means)")
      .add("patience", patience, "active_set: checks without a new best shortfall before the filter decides (0: never)")
      .add("min_progress", min_progress, "active_set: relative fall of the shortfall that counts as a new best")
      .add("live_logit", live_logit, "active_set: labels with |beta s dR| >= this are held until the next check")
      .add("densify_noise", densify_noise, "std of the noise added to the survivors' copies that replace the cut members")
      .add("auto_members", auto_members, "gamma auto: 0: the learner's own ensemble judges the labels; > 0: a probe of this many members, an HSBC ensemble with the fixed cut auto_gamma")
      .add("auto_gamma", auto_gamma, "gamma auto: the probe's gamma (auto_members > 0)")
      .add("auto_z", auto_z, "gamma auto: normal quantile of the one-sided upper bound of the estimated share (1.645: 95 %)")
      .add("auto_estimate", auto_estimate, "gamma auto: mean (the share of contradicted labels) | censored (a binomial fit to the trained batches' counts, a count at its batch's allowance read as 'at least')")
      .add("auto_prior_labels", auto_prior_labels, "gamma auto, censored: the weight in labels of a prior on the share of false labels (0: none)")
      .add("auto_prior_rate", auto_prior_rate, "gamma auto, censored: the prior's share of false labels")
      .add("auto_spread", auto_spread, "gamma auto: batches (the auto_quantile of the stored batches' shares) | binomial (that of a batch whose labels each err at the estimated rate)")
      .add("auto_train", auto_train, "gamma auto: bound (members train toward the filter's cut) | estimate (toward the point estimate's tighter cut; the filter keeps the bound's)")
      .add("auto_share", auto_share, "gamma auto: the part of the labels counted, those the reward orders most clearly")
      .add("auto_quantile", auto_quantile, "gamma auto: quantile of the batches' contradicted shares the allowance covers (1: the worst batch; 0: off)")
      .add("auto_max_gamma", auto_max_gamma, "gamma auto: the largest gamma it sets (a member may contradict at most this share of a batch, at least one label)")
      .add("auto_full_training", auto_full_training, "gamma auto: while the gamma it sets is at most this, members train up to max_steps (patience off); 0.2 (the default): at most 2 labels of 10; 0: never");
  p.retired("early_stop", "use hsbc.trainer: active_set (early_stop true) or reference (early_stop false)")
      .retired("train_met_batches", "the active_set trainer always keeps the met batches' terms (it was true)")
      .retired("max_active_batches", "the active_set trainer trains every violated batch (it was 0)");
}

void HsbcSettings::validate() const {
  if (members < 2) bad("members", "must be >= 2");
  if (!gamma_auto && !(gamma >= 0.0 && gamma < 1.0)) bad("gamma", "must be in [0, 1) or auto");
  if (!(beta > 0)) bad("hsbc.beta", "must be > 0");
  if (!(kappa > 0)) bad("hsbc.kappa", "must be > 0");
  if (!(mu > 0 && mu <= 1)) bad("hsbc.mu", "must be in (0, 1]");
  if (!(lr > 0)) bad("hsbc.lr", "must be > 0");
  if (!(weight_decay >= 0)) bad("hsbc.weight_decay", "must be >= 0");
  if (max_steps < 1) bad("hsbc.max_steps", "must be >= 1");
  if (trainer != "active_set" && trainer != "reference")
    bad("hsbc.trainer", "unknown trainer '" + trainer + "' (active_set, reference)");
  if (check_every < 1) bad("hsbc.check_every", "must be >= 1");
  if (!(stop_margin >= 0)) bad("hsbc.stop_margin", "must be >= 0");
  if (patience < 0) bad("hsbc.patience", "must be >= 0 (0 = never give up before max_steps)");
  if (!(min_progress >= 0 && min_progress < 1)) bad("hsbc.min_progress", "must be in [0, 1)");
  if (!(live_logit > 0)) bad("hsbc.live_logit", "must be > 0");
  if (!(densify_noise >= 0)) bad("hsbc.densify_noise", "must be >= 0");
  if (auto_members < 0 || auto_members == 1) bad("hsbc.auto_members", "must be 0 (no probe) or >= 2");
  if (!(auto_gamma >= 0.0 && auto_gamma < 1.0)) bad("hsbc.auto_gamma", "must be in [0, 1)");
  if (!(auto_z >= 0 && auto_z <= 10)) bad("hsbc.auto_z", "must be in [0, 10]");
  if (auto_estimate != "mean" && auto_estimate != "censored")
    bad("hsbc.auto_estimate", "unknown estimate '" + auto_estimate + "' (mean, censored)");
  if (auto_prior_labels < 0) bad("hsbc.auto_prior_labels", "must be >= 0");
  if (auto_prior_labels > 0 && auto_estimate != "censored")
    bad("hsbc.auto_prior_labels", "needs hsbc.auto_estimate censored (the mean estimate takes no prior)");
  if (!(auto_prior_rate > 0 && auto_prior_rate < 1)) bad("hsbc.auto_prior_rate", "must be in (0, 1)");
  if (auto_spread != "batches" && auto_spread != "binomial")
    bad("hsbc.auto_spread", "unknown spread '" + auto_spread + "' (batches, binomial)");
  if (auto_train != "bound" && auto_train != "estimate")
    bad("hsbc.auto_train", "unknown target '" + auto_train + "' (bound, estimate)");
  if (!(auto_share > 0 && auto_share <= 1)) bad("hsbc.auto_share", "must be in (0, 1]");
  if (auto_estimate == "censored" && auto_share != 1.0)
    bad("hsbc.auto_share", "must be 1 with auto_estimate censored (it fits every judged label's batch count)");
  if (!(auto_quantile >= 0 && auto_quantile <= 1)) bad("hsbc.auto_quantile", "must be in [0, 1]");
  if (!(auto_max_gamma > 0 && auto_max_gamma < 1)) bad("hsbc.auto_max_gamma", "must be in (0, 1)");
  if (!(auto_full_training >= 0 && auto_full_training < 1)) bad("hsbc.auto_full_training", "must be in [0, 1)");
}

HsbcSettings HsbcSettings::in(const LearnerContext& c) const {
  HsbcSettings s = *this;
  s.members = c.members;
  s.gamma = c.gamma;
  s.gamma_auto = c.gamma_auto;
  if (c.task) s.beta = c.task->beta;
  return s;
}

void HsbcSettings::validate(const LearnerContext& c) const { in(c).validate(); }

std::unique_ptr<PreferenceLearner> HsbcSettings::make(const LearnerContext& c) const {
  return std::make_unique<HsbcLearner>(c.input_dim, in(c), c.seed, c.pool);
}

// ---------------------------------------------------------------- the cut, the filter, densify

int cut_threshold(double gamma, int n) { return static_cast<int>(std::floor((1.0 - gamma) * n + 1e-9)); }

void return_differences(const RewardEnsemble& e, int m, const PackedBatch& b, MlpWorkspace& ws, std::vector<float>& out) {
  e.forward(m, b.x, ws);
  pair_differences(ws.out, b.pairs(), b.length, out);
}

int hard_votes(const RewardEnsemble& e, int m, const PackedBatch& b, MlpWorkspace& ws, double margin) {
  std::vector<float> diff;
  return_differences(e, m, b, ws, diff);
  return votes_for(b, diff, margin);
}

bool densify(RewardEnsemble& e, const std::vector<char>& survives, double noise, Rng& rng) {
  const int M = e.members();
  std::vector<int> alive;
  for (int m = 0; m < M; ++m)
    if (survives[m]) alive.push_back(m);
  const int n = static_cast<int>(alive.size());
  if (n <= 1 || n == M) return false;
  const int P = e.num_params();
  const RewardEnsemble old = e;
  for (int slot = 0; slot < M; ++slot) {
    const int src = alive[slot % n];
    float* dst = e.params(slot);
    std::copy(old.params(src), old.params(src) + P, dst);
    if (slot >= n)
      for (int i = 0; i < P; ++i) dst[i] += static_cast<float>(noise * rng.normal());
  }
  return true;
}

// ---------------------------------------------------------------- the learner

ProbeHolder::ProbeHolder(std::unique_ptr<HsbcLearner> p) : p_(std::move(p)) {}
ProbeHolder::ProbeHolder(const ProbeHolder& o) : p_(o.p_ ? std::make_unique<HsbcLearner>(*o.p_) : nullptr) {}
ProbeHolder& ProbeHolder::operator=(const ProbeHolder& o) {
  if (this != &o) p_ = o.p_ ? std::make_unique<HsbcLearner>(*o.p_) : nullptr;
  return *this;
}
ProbeHolder::ProbeHolder(ProbeHolder&&) noexcept = default;
ProbeHolder& ProbeHolder::operator=(ProbeHolder&&) noexcept = default;
ProbeHolder::~ProbeHolder() = default;

HsbcLearner::HsbcLearner(int input_dim, const HsbcSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool)
    : s_(s), seed_(seed), pool_(std::move(pool)) {
  s_.validate();
  if (!pool_) pool_ = std::make_shared<ThreadPool>(1);
  ensemble_ = RewardEnsemble(s_.members, input_dim, mix_seed(seed, 0x48534243));
  if (s_.gamma_auto && s_.auto_members > 0) {
    HsbcSettings p = s_;
    p.gamma_auto = false;
    p.members = s_.auto_members;
    p.gamma = s_.auto_gamma;
    probe_ = ProbeHolder(std::make_unique<HsbcLearner>(input_dim, p, mix_seed(seed, 0x50524F42), pool_));
  }
}

double wilson_upper(int k, int n, double z) {
  if (n <= 0) return 1.0;
  const double p = static_cast<double>(k) / n, z2 = z * z;
  const double centre = p + z2 / (2.0 * n);
  const double half = z * std::sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * static_cast<double>(n)));
  return std::min(1.0, (centre + half) / (1.0 + z2 / n));
}

namespace {
// log k! for k = 0..n
std::vector<double> log_factorials(int n) {
  std::vector<double> lf(static_cast<size_t>(std::max(n, 0) + 1), 0.0);
  for (int k = 1; k <= n; ++k) lf[k] = lf[k - 1] + std::log(static_cast<double>(k));
  return lf;
}
// log P(Binomial(n, p) = k) from log k! (lfact), lp = log p and lq = log(1 - p)
double log_binomial_pmf(const std::vector<double>& lfact, int n, int k, double lp, double lq) {
  return lfact[n] - lfact[k] - lfact[n - k] + k * lp + (n - k) * lq;
}
}  // namespace

CensoredFit censored_binomial_fit(const std::vector<int>& count, const std::vector<int>& n, const std::vector<int>& cap,
                                  double z, double prior_labels, double prior_rate) {
  if (count.size() != n.size() || cap.size() != n.size())
    throw std::invalid_argument("censored_binomial_fit: count, n and cap differ in size");
  if (!(prior_labels >= 0 && std::isfinite(prior_labels)) || (prior_labels > 0 && !(prior_rate > 0 && prior_rate < 1)))
    throw std::invalid_argument("censored_binomial_fit: the prior needs labels >= 0 and a rate in (0, 1)");
  const bool prior = prior_labels > 0;
  if (count.empty() && !prior) return {};
  constexpr int kGrid = 4000;  // shares i / kGrid, i in [0, kGrid)
  int max_n = 0;
  for (size_t b = 0; b < n.size(); ++b) {
    if (n[b] < 1 || count[b] < 0 || count[b] > n[b] || cap[b] < 0)
      throw std::invalid_argument("censored_binomial_fit: batch " + std::to_string(b) + " has count " +
                                  std::to_string(count[b]) + " of " + std::to_string(n[b]) + ", cap " + std::to_string(cap[b]));
    max_n = std::max(max_n, n[b]);
  }
  const std::vector<double> lfact = log_factorials(max_n);
  const double kNegInf = -std::numeric_limits<double>::infinity();
  bool informative = false;  // a batch whose cap is 0 says nothing (every count is "at least 0")
  for (size_t b = 0; b < n.size(); ++b) informative = informative || cap[b] > 0;
  if (!informative && !prior) return {};
  auto loglik = [&](double p) {
    const double lp = std::log(p), lq = std::log1p(-p);
    double l = prior ? prior_labels * (prior_rate * lp + (1 - prior_rate) * lq) : 0.0;
    if (l == kNegInf) return l;
    for (size_t b = 0; b < n.size(); ++b) {
      if (cap[b] <= 0) continue;
      const int m = n[b];
      auto lpmf = [&](int k) {
        if (p == 0) return k == 0 ? 0.0 : kNegInf;
        return log_binomial_pmf(lfact, m, k, lp, lq);
      };
      if (count[b] < cap[b]) {
        l += lpmf(count[b]);
      } else {  // at least max(cap, count): log sum_{k >= that} pmf(k)
        double s = 0;
        for (int k = std::min(std::max(cap[b], count[b]), m); k <= m; ++k) s += std::exp(lpmf(k));
        l += s > 0 ? std::log(s) : kNegInf;
      }
      if (l == kNegInf) return l;
    }
    return l;
  };
  std::vector<double> l(kGrid);
  int best = 0;
  for (int i = 0; i < kGrid; ++i) {
    l[i] = loglik(static_cast<double>(i) / kGrid);
    if (l[i] > l[best]) best = i;
  }
  int up = best;  // the likelihood is unimodal in the share (binomial terms and upper tails are log-concave)
  while (up + 1 < kGrid && 2.0 * (l[best] - l[up + 1]) <= z * z) ++up;
  CensoredFit f;
  f.rate = static_cast<double>(best) / kGrid;
  f.upper = std::min(1.0, static_cast<double>(up + 1) / kGrid);  // the first grid share outside the bound
  return f;
}

namespace {
// The q quantile of the shares (the ceil(q n)-th smallest, at least the smallest); 0 with none or q = 0.
double upper_quantile(std::vector<double> shares, double q) {
  if (shares.empty() || q <= 0) return 0;
  std::sort(shares.begin(), shares.end());
  const size_t k = static_cast<size_t>(std::ceil(q * shares.size() - 1e-9));
  return shares[std::min(shares.size(), std::max<size_t>(k, 1)) - 1];
}
}  // namespace

int binomial_quantile(int n, double p, double q) {
  if (q <= 0 || p <= 0) return 0;
  if (p >= 1) return n;
  const std::vector<double> lfact = log_factorials(n);
  const double lp = std::log(p), lq = std::log1p(-p);
  double cdf = 0;
  for (int k = 0; k < n; ++k) {
    cdf += std::exp(log_binomial_pmf(lfact, n, k, lp, lq));
    if (cdf >= q - 1e-12) return k;
  }
  return n;
}

int auto_allowed_misfits(double upper, int n) {
  const int a = static_cast<int>(std::floor(std::max(0.0, upper) * n + 1e-9)) + 1;
  return std::min(a, n);
}

int HsbcLearner::allowed_misfits(int n) const {
  if (!s_.gamma_auto) return n - cut_threshold(s_.gamma, n);
  // the batches' spread: the stored batches' auto_quantile, or that of a batch of n whose labels each err at the rate
  const int spread = s_.auto_spread == "binomial" ? binomial_quantile(n, estimate_.rate, s_.auto_quantile)
                                                  : static_cast<int>(std::ceil(estimate_.batch_quantile * n - 1e-9));
  // At most auto_max_gamma of the batch (half by default): a looser cut leaves nothing to learn, and an ensemble that
  // never trains (its members meet every cut as they are) would keep contradicting about half the labels, and so
  // keep its estimate up.
  const int cap = std::max(1, static_cast<int>(std::floor(s_.auto_max_gamma * n + 1e-9)));
  return std::min(std::max(auto_allowed_misfits(estimate_.upper, n), spread), cap);
}

int HsbcLearner::train_misfits(int n) const {
  const int a = allowed_misfits(n);
  if (!s_.gamma_auto || s_.auto_train == "bound") return a;
  return std::min(a, auto_allowed_misfits(estimate_.rate, n));
}

int HsbcLearner::patience_now() const {
  if (!s_.gamma_auto || s_.auto_full_training <= 0 || packed_.empty()) return s_.patience;
  const int n = packed_.back().pairs();
  const bool few_false = allowed_misfits(n) <= static_cast<int>(std::floor(s_.auto_full_training * n + 1e-9));
  return few_false ? 0 : s_.patience;
}

void HsbcLearner::recut() {
  for (auto& b : packed_) {
    b.cut = b.pairs() - allowed_misfits(b.pairs());
    b.train_cut = b.pairs() - train_misfits(b.pairs());
  }
}

std::string HsbcLearner::save_state() const {
  if (!s_.gamma_auto) return {};
  std::ostringstream os;
  char q[40];
  std::snprintf(q, sizeof q, "%a", estimate_.batch_quantile);
  if (s_.auto_estimate == "censored") {
    char r[40], u[40];
    std::snprintf(r, sizeof r, "%a", estimate_.rate);
    std::snprintf(u, sizeof u, "%a", estimate_.upper);
    os << "gamma_auto_censored " << estimate_.labels << ' ' << estimate_.contradicted << ' ' << q << ' ' << r << ' '
       << u << '\n';
  } else {
    os << "gamma_auto " << estimate_.labels << ' ' << estimate_.contradicted << ' ' << q << '\n';
  }
  if (probe_) probe_->ensemble().save(os);
  return os.str();
}

void HsbcLearner::load_state(const std::string& bytes) {
  if (!s_.gamma_auto) return PreferenceLearner::load_state(bytes);
  std::istringstream is(bytes);
  std::string tag, qtext;
  NoiseEstimate e;
  const bool censored = s_.auto_estimate == "censored";
  const std::string want = censored ? "gamma_auto_censored" : "gamma_auto";
  auto hex = [](const std::string& text, double& v) {
    char* end = nullptr;
    v = std::strtod(text.c_str(), &end);
    return !text.empty() && *end == '\0' && v >= 0 && v <= 1;
  };
  is >> tag;
  if (tag != want && (tag == "gamma_auto" || tag == "gamma_auto_censored"))
    throw std::runtime_error("hsbc: the gamma auto state is of hsbc.auto_estimate " +
                             std::string(tag == "gamma_auto" ? "mean" : "censored") + "; this session's is " + s_.auto_estimate);
  CensoredFit fit;
  std::string rtext, utext;
  if (tag != want || !(is >> e.labels >> e.contradicted >> qtext) || e.labels < 0 || e.contradicted < 0 || e.contradicted > e.labels ||
      !hex(qtext, e.batch_quantile) ||
      (censored && !(is >> rtext >> utext && hex(rtext, fit.rate) && hex(utext, fit.upper) && fit.rate <= fit.upper)))
    throw std::runtime_error("hsbc: the gamma auto state is malformed (no '" + want + " LABELS CONTRADICTED QUANTILE" +
                             (censored ? " RATE UPPER" : "") + "' line)");
  trained_batches_ = static_cast<int>(packed_.size());  // a checkpoint is taken after a round's training
  if (!probe_) {
    if (is.get() != '\n' || is.peek() != std::char_traits<char>::eof())
      throw std::runtime_error("hsbc: the gamma auto state has a probe; this session has none (hsbc.auto_members 0)");
    set_estimate(e.labels, e.contradicted, e.batch_quantile, censored ? &fit : nullptr);
    return;
  }
  is.get();
  RewardEnsemble p = RewardEnsemble::load(is);
  const RewardEnsemble& now = probe_->ensemble();
  if (p.members() != now.members() || p.input_dim() != now.input_dim() || p.hidden() != now.hidden())
    throw std::runtime_error("hsbc: the gamma auto probe in the state has " + std::to_string(p.members()) +
                             " members of input " + std::to_string(p.input_dim()) + "; this session's has " +
                             std::to_string(now.members()) + " of input " + std::to_string(now.input_dim()));
  probe_->mutable_ensemble() = std::move(p);
  set_estimate(e.labels, e.contradicted, e.batch_quantile, censored ? &fit : nullptr);
}

void HsbcLearner::set_estimate(int labels, int contradicted, double batch_quantile, const CensoredFit* fit) {
  estimate_.batch_quantile = batch_quantile;
  estimate_.labels = labels;
  estimate_.contradicted = contradicted;
  estimate_.rate = fit ? fit->rate : labels > 0 ? static_cast<double>(contradicted) / labels : 1.0;
  estimate_.upper = fit ? fit->upper : wilson_upper(contradicted, labels, s_.auto_z);
  recut();
}

void HsbcLearner::add_batch(const std::vector<LabeledQuery>& batch) {
  if (probe_) probe_->add_batch(batch);
  PackedBatch pb;
  int L = -1;
  std::vector<const LabeledQuery*> cut;
  for (const auto& l : batch) {
    if (l.answer == Answer::kSkip) throw std::invalid_argument("batch: SKIP answers never enter a batch");
    check_segments(l, ensemble_.input_dim());
    if (l.answer == Answer::kEqual) continue;
    if (L < 0) L = l.query.first.length();
    if (l.query.first.length() != L)
      throw std::invalid_argument("batch: every segment of a batch must have the same length");
    cut.push_back(&l);
  }
  const int batch_index = cut.empty() ? -1 : batches_;
  for (const auto& l : batch) {
    labels_.push_back(l);
    labels_.back().batch = l.answer == Answer::kEqual ? -1 : batch_index;
  }
  if (cut.empty()) return;  // only ties: stored, but they never cut
  const int n = static_cast<int>(cut.size());
  pb.length = L;
  pb.x.resize(ensemble_.input_dim(), static_cast<Eigen::Index>(2 * n) * L);
  for (int j = 0; j < n; ++j) {
    pb.x.middleCols(static_cast<Eigen::Index>(2 * j) * L, L) = cut[j]->query.first.features;
    pb.x.middleCols(static_cast<Eigen::Index>(2 * j + 1) * L, L) = cut[j]->query.second.features;
    pb.sign.push_back(cut[j]->answer == Answer::kFirst ? 1.f : -1.f);
  }
  pb.cut = n - allowed_misfits(n);
  pb.train_cut = n - train_misfits(n);
  // Distinct states: a column's bytes identify it (equal features give equal rewards, so merging is exact).
  const int d = ensemble_.input_dim();
  const Eigen::Index U = states_.cols();
  std::vector<Eigen::Index> fresh;
  pb.state.resize(pb.x.cols());
  for (Eigen::Index c = 0; c < pb.x.cols(); ++c) {
    std::string key(reinterpret_cast<const char*>(pb.x.col(c).data()), sizeof(float) * d);
    auto it = state_id_.try_emplace(std::move(key), static_cast<int>(U + fresh.size()));
    if (it.second) fresh.push_back(c);
    pb.state[c] = it.first->second;
  }
  states_.conservativeResize(d, U + static_cast<Eigen::Index>(fresh.size()));
  for (size_t i = 0; i < fresh.size(); ++i) states_.col(U + static_cast<Eigen::Index>(i)) = pb.x.col(fresh[i]);
  packed_.push_back(std::move(pb));
  ++batches_;
}

std::vector<float> HsbcLearner::mean_differences() const {
  std::vector<float> out;
  if (packed_.empty()) return out;
  MlpWorkspace ws;
  std::vector<float> r(static_cast<size_t>(states_.cols()));
  ensemble_.forward_mean(states_, ws, r.data());
  std::vector<float> diff;
  for (const auto& b : packed_) {
    indexed_differences(b.pairs(), b.length, b.state.data(), r.data(), diff);
    out.insert(out.end(), diff.begin(), diff.end());
  }
  return out;
}

double HsbcLearner::label_agreement() const {
  if (packed_.empty()) return 1.0;
  const std::vector<float> diff = mean_differences();
  int agree = 0;
  size_t i = 0;
  for (const auto& b : packed_)
    for (int j = 0; j < b.pairs(); ++j, ++i) agree += ((diff[i] > 0) == (b.sign[j] > 0)) ? 1 : 0;  // a tie: "second"
  return static_cast<double>(agree) / static_cast<double>(diff.size());
}

std::vector<float> HsbcLearner::label_margins() const {
  std::vector<float> out = mean_differences();
  size_t i = 0;
  for (const auto& b : packed_)
    for (int j = 0; j < b.pairs(); ++j, ++i) out[i] *= b.sign[j];
  return out;
}

void HsbcLearner::all_differences(int m, MlpWorkspace& ws, std::vector<std::vector<float>>& diffs) const {
  ensemble_.forward(m, states_, ws);
  const int K = static_cast<int>(packed_.size());
  for (int k = 0; k < K; ++k) {
    const PackedBatch& b = packed_[k];
    indexed_differences(b.pairs(), b.length, b.state.data(), ws.out.data(), diffs[k]);
  }
}

void HsbcLearner::add_batch_gradient(int k, double g, const std::vector<float>& diff, float* dout) const {
  const PackedBatch& b = packed_[k];
  for (int j = 0; j < b.pairs(); ++j) {
    const double sj = sigmoid(s_.beta * b.sign[j] * diff[j]);
    add_pair_gradient(b.length, b.state.data() + static_cast<std::ptrdiff_t>(2 * j) * b.length,
                      g * s_.beta * b.sign[j] * sj * (1.0 - sj), dout);
  }
}

double HsbcLearner::soft_vote(int k, const std::vector<float>& diff) const {
  double S = 0;
  for (int j = 0; j < packed_[k].pairs(); ++j) S += sigmoid(s_.beta * packed_[k].sign[j] * diff[j]);
  return S;
}

double HsbcLearner::dloss_dsoft(double S, int cut) const { return -s_.kappa * (1.0 - sigmoid(s_.kappa * (S - s_.mu * cut))); }

double HsbcLearner::surrogate(double S, int cut) const { return -log_sigmoid(s_.kappa * (S - s_.mu * cut)); }

UpdateStats HsbcLearner::train(int round) {
  UpdateStats st;
  const auto t0 = Clock::now();
  trained_batches_ = static_cast<int>(packed_.size());
  if (packed_.empty()) {
    st.survivors = ensemble_.members();
    return st;
  }
  const int M = ensemble_.members();
  std::vector<double> losses(M, 0.0);
  std::vector<int> steps(M, 0);
  const bool reference = s_.trainer == "reference";
  pool_->parallel_for(M, [&](int m, int) {
    losses[m] = reference ? train_reference(m, steps[m]) : train_active_set(m, steps[m]);
  });
  for (int m = 0; m < M; ++m) {
    st.loss += losses[m];
    st.steps_run += steps[m];
  }
  st.train_seconds = seconds_since(t0);
  return st;
}

std::vector<char> HsbcLearner::survivors() const {
  const int M = ensemble_.members();
  std::vector<char> alive(M, 1);
  if (packed_.empty()) return alive;
  pool_->parallel_for(M, [&](int m, int) {
    MlpWorkspace ws;
    std::vector<float> diff;
    ensemble_.forward(m, states_, ws);
    for (const auto& b : packed_) {
      indexed_differences(b.pairs(), b.length, b.state.data(), ws.out.data(), diff);
      if (votes_for(b, diff, 0.0) < b.cut) {
        alive[m] = 0;
        break;
      }
    }
  });
  return alive;
}

int HsbcLearner::final_survivors() const {
  const auto alive = survivors();
  return static_cast<int>(std::count(alive.begin(), alive.end(), 1));
}

UpdateStats HsbcLearner::update(int round) {
  double probe_seconds = 0;
  if (s_.gamma_auto) {  // a new estimate from every label so far, then every stored batch re-cut by it
    const auto t0 = Clock::now();
    if (probe_) probe_->update(round);  // the probe learns every label so far
    const HsbcLearner& judge = probe_ ? *probe_.get() : *this;
    const std::vector<float> margin = judge.label_margins();
    // each stored batch's count of contradicted labels (margins are in batch order; a tie contradicts)
    std::vector<int> against_in;
    size_t at = 0;
    for (const auto& b : judge.packed_) {
      int c = 0;
      for (int j = 0; j < b.pairs(); ++j) c += margin[at++] <= 0 ? 1 : 0;
      against_in.push_back(c);
    }
    std::vector<double> shares;
    if (s_.auto_estimate == "censored") {
      // each batch the judge was trained on: its count, censored at the labels its members were trained to
      // contradict at most (its cut as that training left it); a newer batch is judged from the next round
      std::vector<int> count, pairs, cap;
      int labels = 0, against = 0;
      for (int k = 0; k < judge.trained_batches_; ++k) {
        const PackedBatch& b = judge.packed_[k];
        count.push_back(against_in[k]);
        pairs.push_back(b.pairs());
        cap.push_back(b.pairs() - b.train_cut);
        shares.push_back(static_cast<double>(against_in[k]) / b.pairs());
        labels += b.pairs();
        against += against_in[k];
      }
      const CensoredFit fit = censored_binomial_fit(count, pairs, cap, s_.auto_z, s_.auto_prior_labels, s_.auto_prior_rate);
      set_estimate(labels, against, upper_quantile(shares, s_.auto_quantile), &fit);
    } else {
      // the labels of the pairs the probe (or, without one, this ensemble as the last round left it) orders most
      // clearly (ties broken by label order)
      const int n = static_cast<int>(margin.size());
      std::vector<int> order(n);
      for (int i = 0; i < n; ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return std::fabs(margin[a]) > std::fabs(margin[b]); });
      const int counted = n == 0 ? 0 : std::max(1, static_cast<int>(std::ceil(s_.auto_share * n - 1e-9)));
      int against = 0;
      for (int i = 0; i < counted; ++i) against += margin[order[i]] <= 0 ? 1 : 0;
      for (size_t k = 0; k < against_in.size(); ++k)
        shares.push_back(static_cast<double>(against_in[k]) / judge.packed_[k].pairs());
      set_estimate(counted, against, upper_quantile(shares, s_.auto_quantile));
    }
    probe_seconds = seconds_since(t0);
  }
  UpdateStats st = train(round);
  st.train_seconds += probe_seconds;
  st.gamma = s_.gamma;
  if (s_.gamma_auto) {  // the gamma whose cut matches: allowed misfits per labels of the latest batch
    const int n = packed_.empty() ? 0 : packed_.back().pairs();
    st.gamma = n > 0 ? static_cast<double>(allowed_misfits(n)) / n : std::numeric_limits<double>::quiet_NaN();
    st.noise_estimate = estimate_.rate;
    st.noise_upper = estimate_.upper;
  }
  const auto alive = survivors();
  st.survivors = static_cast<int>(std::count(alive.begin(), alive.end(), 1));
  Rng rng(mix_seed(seed_, 0x44454E53, static_cast<uint64_t>(round)));
  st.densified = densify(ensemble_, alive, s_.densify_noise, rng);
  return st;
}

}  // namespace hsbc

HSBC_REGISTER_LEARNER(hsbc, "Hypothesis Space Batch Cutting: each batch cuts the ensemble by a conservative vote "
                            "V >= floor((1 - gamma) N)", hsbc::HsbcSettings)
