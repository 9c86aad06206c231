#include "hsbc_alignment/core/learner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace hsbc {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument(field + ": " + what);
}
inline double sigmoid(double z) { return z >= 0 ? 1.0 / (1.0 + std::exp(-z)) : std::exp(z) / (1.0 + std::exp(z)); }
inline double log_sigmoid(double z) { return z >= 0 ? -std::log1p(std::exp(-z)) : z - std::log1p(std::exp(z)); }

// Segment means of a forward pass laid out [seg0 | seg1] per pair.
void pair_differences(const Eigen::Matrix<float, 1, Eigen::Dynamic>& out, int pairs, int L, std::vector<float>& diff) {
  diff.resize(pairs);
  const float inv = 1.f / static_cast<float>(L);
  for (int j = 0; j < pairs; ++j) {
    diff[j] = (out.segment(static_cast<Eigen::Index>(2 * j) * L, L).sum() -
               out.segment(static_cast<Eigen::Index>(2 * j + 1) * L, L).sum()) * inv;
  }
}

// Return differences R(seg0) - R(seg1) of every pair of a batch from per-state rewards r, where idx maps the
// batch's columns (laid out [seg0 | seg1] per pair) to entries of r.
void indexed_differences(int pairs, int L, const int* idx, const float* r, std::vector<float>& diff) {
  diff.resize(pairs);
  for (int j = 0; j < pairs; ++j) {
    const int* a = idx + static_cast<std::ptrdiff_t>(2 * j) * L;
    const int* b = a + L;
    double s = 0;
    for (int t = 0; t < L; ++t) s += static_cast<double>(r[a[t]]) - r[b[t]];
    diff[j] = static_cast<float>(s / L);
  }
}

// The hard vote V_k from a batch's return differences: labels with s*(R0-R1) > margin (a tie never agrees).
int votes_for(const PackedBatch& b, const std::vector<float>& diff, double margin) {
  int v = 0;
  for (int j = 0; j < b.pairs(); ++j) v += (b.sign[j] * diff[j] > margin) ? 1 : 0;
  return v;
}

// Adds w / L to dout at the states of a pair's first segment and -w / L at its second's.
inline void add_pair_gradient(int L, const int* idx, double w, float* dout) {
  const float per = static_cast<float>(w / L);
  for (int t = 0; t < L; ++t) dout[idx[t]] += per;
  for (int t = 0; t < L; ++t) dout[idx[L + t]] -= per;
}

void check_segments(const LabeledQuery& l, int input_dim) {
  const auto& a = l.query.first.features;
  const auto& b = l.query.second.features;
  if (a.rows() != input_dim || b.rows() != input_dim)
    throw std::invalid_argument("query " + std::to_string(l.query.id) + ": segment feature dimension does not match the ensemble's " +
                                std::to_string(input_dim));
  if (a.cols() != b.cols() || a.cols() < 1)
    throw std::invalid_argument("query " + std::to_string(l.query.id) + ": segments must be non-empty and of equal length");
}
}  // namespace

void HsbcSettings::validate() const {
  if (members < 2) bad("members", "must be >= 2");
  if (!(gamma >= 0.0 && gamma < 1.0)) bad("gamma", "must be in [0, 1)");
  if (!(beta > 0)) bad("hsbc.beta", "must be > 0");
  if (!(kappa > 0)) bad("hsbc.kappa", "must be > 0");
  if (!(mu > 0 && mu <= 1)) bad("hsbc.mu", "must be in (0, 1]");
  if (!(lr > 0)) bad("hsbc.lr", "must be > 0");
  if (!(weight_decay >= 0)) bad("hsbc.weight_decay", "must be >= 0");
  if (max_steps < 1) bad("hsbc.max_steps", "must be >= 1");
  if (check_every < 1) bad("hsbc.check_every", "must be >= 1");
  if (!(stop_margin >= 0)) bad("hsbc.stop_margin", "must be >= 0");
  if (patience < 0) bad("hsbc.patience", "must be >= 0 (0 = never give up before max_steps)");
  if (!(min_progress >= 0 && min_progress < 1)) bad("hsbc.min_progress", "must be in [0, 1)");
  if (!(live_logit > 0)) bad("hsbc.live_logit", "must be > 0");
  if (max_active_batches < 0) bad("hsbc.max_active_batches", "must be >= 0 (0 = every violated batch)");
  if (!(densify_noise >= 0)) bad("hsbc.densify_noise", "must be >= 0");
}

void BtSettings::validate() const {
  if (members < 2) bad("members", "must be >= 2");
  if (!(temperature > 0)) bad("bt.temperature", "must be > 0");
  if (!(lr > 0)) bad("bt.lr", "must be > 0");
  if (!(weight_decay >= 0)) bad("bt.weight_decay", "must be >= 0");
  if (steps < 1) bad("bt.steps", "must be >= 1");
  if (minibatch < 1) bad("bt.minibatch", "must be >= 1");
}

double PreferenceLearner::label_agreement() const {
  const RewardEnsemble& e = ensemble();
  MlpWorkspace ws;
  std::vector<float> r;
  int agree = 0, total = 0;
  for (const auto& l : labels_) {
    if (l.answer != Answer::kFirst && l.answer != Answer::kSecond) continue;
    const int L = l.query.first.length();
    r.resize(L);
    e.forward_mean(l.query.first.features, ws, r.data());
    double r0 = 0;
    for (float v : r) r0 += v;
    e.forward_mean(l.query.second.features, ws, r.data());
    double r1 = 0;
    for (float v : r) r1 += v;
    const bool first = r0 > r1;
    agree += (first == (l.answer == Answer::kFirst)) ? 1 : 0;
    ++total;
  }
  return total ? static_cast<double>(agree) / total : 1.0;
}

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

double HsbcLearner::label_agreement() const {
  if (packed_.empty()) return 1.0;
  MlpWorkspace ws;
  std::vector<float> r(static_cast<size_t>(states_.cols()));
  ensemble_.forward_mean(states_, ws, r.data());
  int agree = 0, total = 0;
  std::vector<float> diff;
  for (const auto& b : packed_) {
    indexed_differences(b.pairs(), b.length, b.state.data(), r.data(), diff);
    for (int j = 0; j < b.pairs(); ++j) agree += ((diff[j] > 0) == (b.sign[j] > 0)) ? 1 : 0;  // a tie: "second"
    total += b.pairs();
  }
  return static_cast<double>(agree) / total;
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

// ---------------------------------------------------------------- HSBC

HsbcLearner::HsbcLearner(int input_dim, const HsbcSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool)
    : s_(s), seed_(seed), pool_(std::move(pool)) {
  s_.validate();
  if (!pool_) pool_ = std::make_shared<ThreadPool>(1);
  ensemble_ = RewardEnsemble(s_.members, input_dim, mix_seed(seed, 0x48534243));
}

void HsbcLearner::add_batch(const std::vector<LabeledQuery>& batch) {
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
  pb.cut = cut_threshold(s_.gamma, n);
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

// dL/dS_k of the surrogate term -log sigmoid(kappa (S_k - mu c_k)).
double HsbcLearner::dloss_dsoft(double S, int cut) const { return -s_.kappa * (1.0 - sigmoid(s_.kappa * (S - s_.mu * cut))); }

double HsbcLearner::train_member(int m, int& steps) {
  const int K = static_cast<int>(packed_.size());
  const int P = ensemble_.num_params();
  const Eigen::Index U = states_.cols();
  Adam adam(P, s_.lr, s_.weight_decay);
  AlignedFloats grad(P);
  MlpWorkspace ws;                                  // passes over every distinct state (checks)
  Eigen::Matrix<float, 1, Eigen::Dynamic> dout;     // dL/dr per distinct state
  MlpWorkspace wsl;                                 // passes over the live labels' states (steps): kept apart so
  Eigen::Matrix<float, 1, Eigen::Dynamic> doutl;    // that checks and steps never reallocate each other's buffers
  std::vector<std::vector<float>> diffs(K);
  float* theta = ensemble_.params(m);
  steps = 0;
  // One forward pass over every distinct state, then every batch's return differences (ws keeps the pass).
  auto all_differences = [&]() {
    ensemble_.forward(m, states_, ws);
    for (int k = 0; k < K; ++k) {
      const PackedBatch& b = packed_[k];
      indexed_differences(b.pairs(), b.length, b.state.data(), ws.out.data(), diffs[k]);
    }
  };
  // Adds batch k's surrogate gradient (dL/dS_k = g) to dout, indexed like states_.
  auto add_batch_gradient = [&](int k, double g) {
    const PackedBatch& b = packed_[k];
    for (int j = 0; j < b.pairs(); ++j) {
      const double sj = sigmoid(s_.beta * b.sign[j] * diffs[k][j]);
      add_pair_gradient(b.length, b.state.data() + static_cast<std::ptrdiff_t>(2 * j) * b.length,
                        g * s_.beta * b.sign[j] * sj * (1.0 - sj), dout.data());
    }
  };
  auto soft_vote = [&](int k) {
    double S = 0;
    for (int j = 0; j < packed_[k].pairs(); ++j) S += sigmoid(s_.beta * packed_[k].sign[j] * diffs[k][j]);
    return S;
  };

  // The reference: max_steps Adam steps of the surrogate over every stored batch.
  if (!s_.early_stop) {
    double loss = 0;
    for (int step = 0; step < s_.max_steps; ++step) {
      all_differences();
      dout.setZero(1, U);
      loss = 0;
      for (int k = 0; k < K; ++k) {
        const double S = soft_vote(k);
        loss += -log_sigmoid(s_.kappa * (S - s_.mu * packed_[k].cut));
        add_batch_gradient(k, dloss_dsoft(S, packed_[k].cut));
      }
      std::fill(grad.begin(), grad.end(), 0.f);
      ensemble_.backward(m, states_, dout, ws, grad.data());
      adam.step(theta, grad.data());
      ++steps;
    }
    return loss;
  }

  // Active-set training. A full check evaluates every stored batch (one pass over the distinct states); the member
  // stops once it meets every cut with margin. Until the next check it is trained on the batches whose cut it
  // misses (at most max_active_batches, the most violated first; 0: all), and within those only on the "live"
  // labels, whose soft vote sigmoid(beta s dR) still has a gradient (|beta s dR| < live_logit); the other labels'
  // soft votes are held at their values from the check. With train_met_batches, the gradient of the met batches'
  // terms, taken at the check, is added to every step. A check also runs every check_every steps and as soon as
  // every trained batch meets its cut. A member with nothing live is saturated: more steps would not move it.
  struct LivePair {
    int batch, pair;
  };
  std::vector<LivePair> live;
  std::vector<int> live_idx;                // per live label, its 2L columns of xlive
  std::vector<int> local(U, -1);            // a state's column in xlive
  std::vector<Eigen::Index> live_states;    // xlive's columns in states_
  std::vector<double> frozen_soft(K, 0.0);  // soft votes of the batch's labels that are not live
  std::vector<int> frozen_met(K, 0);        // ... and how many of them meet the margin
  std::vector<int> short_by(K, 0);
  std::vector<char> active(K, 0);
  std::vector<float> deficits;
  AlignedFloats met_grad(P);  // gradient of the met batches' terms at the last check, added to every step
  bool met_pending = false;   // dout holds the met batches' dL/dR from the last check, not yet back-propagated
  MatrixXf xlive;
  double loss = 0;

  // Returns the shortfall: for each batch that misses its cut (with margin) by n votes, the summed distance to the
  // margin of its n least-violating disagreeing labels (0: every cut met with margin). Rebuilds the live set.
  auto check = [&]() {
    double shortfall = 0;
    loss = 0;
    all_differences();
    bool any_met = false;
    if (s_.train_met_batches) dout.setZero(1, U);
    for (int k = 0; k < K; ++k) {
      const PackedBatch& b = packed_[k];
      double S = 0;
      deficits.clear();
      for (int j = 0; j < b.pairs(); ++j) {
        S += sigmoid(s_.beta * b.sign[j] * diffs[k][j]);
        const float d = static_cast<float>(s_.stop_margin) - b.sign[j] * diffs[k][j];
        if (d >= 0) deficits.push_back(d);
      }
      loss += -log_sigmoid(s_.kappa * (S - s_.mu * b.cut));
      const int v = b.pairs() - static_cast<int>(deficits.size());
      short_by[k] = std::max(0, b.cut - v);
      if (short_by[k] > 0) {
        std::partial_sort(deficits.begin(), deficits.begin() + short_by[k], deficits.end());
        for (int i = 0; i < short_by[k]; ++i) shortfall += deficits[i];
      }
      active[k] = short_by[k] > 0 ? 1 : 0;
      if (s_.train_met_batches && !active[k]) {
        add_batch_gradient(k, dloss_dsoft(S, b.cut));
        any_met = true;
      }
    }
    met_pending = any_met;  // back-propagated only if training goes on (see the loop)
    if (s_.max_active_batches > 0) {
      std::vector<int> idx;
      for (int k = 0; k < K; ++k)
        if (active[k]) idx.push_back(k);
      if (static_cast<int>(idx.size()) > s_.max_active_batches) {
        std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) {
          return short_by[a] != short_by[b] ? short_by[a] > short_by[b] : a > b;  // newest first among equals
        });
        for (size_t i = s_.max_active_batches; i < idx.size(); ++i) active[idx[i]] = 0;
      }
    }
    live.clear();
    live_idx.clear();
    for (Eigen::Index g : live_states) local[g] = -1;
    live_states.clear();
    for (int k = 0; k < K; ++k) {
      frozen_soft[k] = 0;
      frozen_met[k] = 0;
      if (!active[k]) continue;
      const PackedBatch& b = packed_[k];
      for (int j = 0; j < b.pairs(); ++j) {
        const double z = s_.beta * b.sign[j] * diffs[k][j];
        if (std::abs(z) < s_.live_logit) {
          live.push_back({k, j});
          const int* st = b.state.data() + static_cast<std::ptrdiff_t>(2 * j) * b.length;
          for (int t = 0; t < 2 * b.length; ++t) {
            if (local[st[t]] < 0) {
              local[st[t]] = static_cast<int>(live_states.size());
              live_states.push_back(st[t]);
            }
            live_idx.push_back(local[st[t]]);
          }
        } else {
          frozen_soft[k] += sigmoid(z);
          frozen_met[k] += (b.sign[j] * diffs[k][j] > s_.stop_margin) ? 1 : 0;
        }
      }
    }
    xlive.resize(ensemble_.input_dim(), static_cast<Eigen::Index>(live_states.size()));
    for (size_t c = 0; c < live_states.size(); ++c) xlive.col(static_cast<Eigen::Index>(c)) = states_.col(live_states[c]);
    return shortfall;
  };

  double best_shortfall = std::numeric_limits<double>::infinity();
  int stale = 0, since_check = 0;
  bool need_check = true;
  std::vector<double> S(K);
  std::vector<int> met(K);
  std::vector<float> ldiff, one;
  while (steps < s_.max_steps) {
    if (need_check || since_check >= s_.check_every) {
      const double shortfall = check();
      need_check = false;
      since_check = 0;
      if (shortfall <= 0 || live.empty()) return loss;  // every cut met, or saturated
      if (shortfall < (1.0 - s_.min_progress) * best_shortfall) {
        best_shortfall = shortfall;
        stale = 0;
      } else if (s_.patience > 0 && ++stale >= s_.patience) {
        return loss;  // no progress toward the cuts for `patience` checks: the filter will decide
      }
      std::fill(met_grad.begin(), met_grad.end(), 0.f);
      if (met_pending) ensemble_.backward(m, states_, dout, ws, met_grad.data());  // ws still holds the states' pass
    }
    // one forward pass over the distinct states of every live label
    ensemble_.forward(m, xlive, wsl);
    const int nl = static_cast<int>(live.size());
    ldiff.resize(nl);
    for (int k = 0; k < K; ++k) S[k] = frozen_soft[k], met[k] = frozen_met[k];
    size_t off = 0;
    for (int i = 0; i < nl; ++i) {
      const PackedBatch& b = packed_[live[i].batch];
      indexed_differences(1, b.length, live_idx.data() + off, wsl.out.data(), one);
      off += 2 * static_cast<size_t>(b.length);
      ldiff[i] = one[0];
      const float sd = b.sign[live[i].pair] * ldiff[i];
      S[live[i].batch] += sigmoid(s_.beta * sd);
      met[live[i].batch] += sd > s_.stop_margin ? 1 : 0;
    }
    bool active_met = true;
    for (int k = 0; k < K; ++k)
      if (active[k] && met[k] < packed_[k].cut) active_met = false;
    if (active_met && since_check > 0) {  // every trained batch now meets its cut: look at all of them again
      need_check = true;                   // (right after a check, float noise between the two passes can
      continue;                            // put a label on the margin: then just take the step)
    }
    doutl.setZero(1, xlive.cols());
    off = 0;
    for (int i = 0; i < nl; ++i) {
      const PackedBatch& b = packed_[live[i].batch];
      const int k = live[i].batch;
      const float sgn = b.sign[live[i].pair];
      const double sj = sigmoid(s_.beta * sgn * ldiff[i]);
      add_pair_gradient(b.length, live_idx.data() + off, dloss_dsoft(S[k], b.cut) * s_.beta * sgn * sj * (1.0 - sj),
                        doutl.data());
      off += 2 * static_cast<size_t>(b.length);
    }
    std::copy(met_grad.begin(), met_grad.end(), grad.begin());
    ensemble_.backward(m, xlive, doutl, wsl, grad.data());
    adam.step(theta, grad.data());
    ++steps;
    ++since_check;
  }
  check();
  return loss;
}

UpdateStats HsbcLearner::train(int round) {
  UpdateStats st;
  const auto t0 = Clock::now();
  if (packed_.empty()) {
    st.survivors = ensemble_.members();
    return st;
  }
  const int M = ensemble_.members();
  std::vector<double> losses(M, 0.0);
  std::vector<int> steps(M, 0);
  pool_->parallel_for(M, [&](int m, int) { losses[m] = train_member(m, steps[m]); });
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

UpdateStats HsbcLearner::update(int round) {
  UpdateStats st = train(round);
  const auto alive = survivors();
  st.survivors = static_cast<int>(std::count(alive.begin(), alive.end(), 1));
  Rng rng(mix_seed(seed_, 0x44454E53, static_cast<uint64_t>(round)));
  st.densified = densify(ensemble_, alive, s_.densify_noise, rng);
  return st;
}

// ---------------------------------------------------------------- Bradley-Terry

BtLearner::BtLearner(int input_dim, const BtSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool)
    : s_(s), seed_(seed), pool_(std::move(pool)) {
  s_.validate();
  if (!pool_) pool_ = std::make_shared<ThreadPool>(1);
  ensemble_ = RewardEnsemble(s_.members, input_dim, mix_seed(seed, 0x42544C4E));
}

void BtLearner::add_batch(const std::vector<LabeledQuery>& batch) {
  for (const auto& l : batch) {
    if (l.answer == Answer::kSkip) throw std::invalid_argument("batch: SKIP answers never enter a batch");
    check_segments(l, ensemble_.input_dim());
  }
  for (const auto& l : batch) {
    labels_.push_back(l);
    labels_.back().batch = batches_;
    usable_.push_back(static_cast<int>(labels_.size()) - 1);
  }
  ++batches_;
}

UpdateStats BtLearner::update(int round) {
  UpdateStats st;
  const auto t0 = Clock::now();
  const int M = ensemble_.members();
  st.survivors = M;
  if (usable_.empty()) return st;
  const int n = static_cast<int>(usable_.size());
  const int B = std::min(n, s_.minibatch);
  std::vector<double> losses(M, 0.0);
  pool_->parallel_for(M, [&](int m, int) {
    const int P = ensemble_.num_params();
    Adam adam(P, s_.lr, s_.weight_decay);
    AlignedFloats grad(P);
    std::vector<float> diff;
    MlpWorkspace ws;
    Rng rng(mix_seed(seed_, 0x42544D42, static_cast<uint64_t>(round), static_cast<uint64_t>(m)));
    std::vector<int> pick(n);
    for (int i = 0; i < n; ++i) pick[i] = usable_[i];
    const int L = labels_[usable_[0]].query.first.length();
    MatrixXf x(ensemble_.input_dim(), static_cast<Eigen::Index>(2 * B) * L);
    Eigen::Matrix<float, 1, Eigen::Dynamic> dout(1, x.cols());
    double loss = 0;
    for (int step = 0; step < s_.steps; ++step) {
      if (B < n) {  // a fresh random minibatch without replacement
        for (int i = 0; i < B; ++i) std::swap(pick[i], pick[i + static_cast<int>(rng.below(n - i))]);
      }
      for (int j = 0; j < B; ++j) {
        const auto& q = labels_[pick[j]].query;
        if (q.first.length() != L) throw std::invalid_argument("bt: every segment must have the same length");
        x.middleCols(static_cast<Eigen::Index>(2 * j) * L, L) = q.first.features;
        x.middleCols(static_cast<Eigen::Index>(2 * j + 1) * L, L) = q.second.features;
      }
      ensemble_.forward(m, x, ws);
      pair_differences(ws.out, B, L, diff);
      std::fill(grad.begin(), grad.end(), 0.f);
      loss = 0;
      for (int j = 0; j < B; ++j) {
        const Answer a = labels_[pick[j]].answer;
        const double y = a == Answer::kFirst ? 1.0 : a == Answer::kSecond ? 0.0 : 0.5;
        const double z = s_.temperature * diff[j];
        loss -= (y * log_sigmoid(z) + (1 - y) * log_sigmoid(-z)) / B;
        const float per = static_cast<float>(s_.temperature * (sigmoid(z) - y) / B / L);
        dout.segment(static_cast<Eigen::Index>(2 * j) * L, L).setConstant(per);
        dout.segment(static_cast<Eigen::Index>(2 * j + 1) * L, L).setConstant(-per);
      }
      ensemble_.backward(m, x, dout, ws, grad.data());
      adam.step(ensemble_.params(m), grad.data());
    }
    losses[m] = loss;
  });
  for (double l : losses) st.loss += l;
  st.steps_run = M * s_.steps;
  st.train_seconds = seconds_since(t0);
  return st;
}

}  // namespace hsbc
