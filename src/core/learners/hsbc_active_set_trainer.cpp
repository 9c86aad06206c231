// HSBC's active-set trainer (hsbc.trainer: active_set, the default): the reference's objective, trained only as long
// as needed. A full check evaluates every stored batch (one pass over the distinct states); the member stops once
// it meets every cut with margin (stop_margin). Until the next check it is trained on the batches whose cut it
// misses, and within those only on the "live" labels, whose soft vote sigmoid(beta s dR) still has a gradient
// (|beta s dR| < live_logit); the other labels' soft votes are held at their values from the check. The gradient
// of the met batches' terms, taken at the check, is added to every step, so met cuts stay in the objective as in
// the reference. A check also runs every check_every steps and as soon as every trained batch meets its cut. A
// member with nothing live is saturated (more steps would not move it); one whose shortfall has not improved for
// `patience` checks is left to the filter (patience_now(): none under gamma auto while few labels are false).
#include <algorithm>
#include <cmath>
#include <limits>

#include "hsbc_alignment/core/learner_math.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"

namespace hsbc {

using namespace learner_math;

double HsbcLearner::train_active_set(int m, int& steps) {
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
  const int patience = patience_now();

  // Returns the shortfall: for each batch that misses its cut (with margin) by n votes, the summed distance to the
  // margin of its n least-violating disagreeing labels (0: every cut met with margin). Rebuilds the live set.
  auto check = [&]() {
    double shortfall = 0;
    loss = 0;
    all_differences(m, ws, diffs);
    bool any_met = false;
    dout.setZero(1, U);
    for (int k = 0; k < K; ++k) {
      const PackedBatch& b = packed_[k];
      double S = 0;
      deficits.clear();
      for (int j = 0; j < b.pairs(); ++j) {
        S += sigmoid(s_.beta * b.sign[j] * diffs[k][j]);
        const float d = static_cast<float>(s_.stop_margin) - b.sign[j] * diffs[k][j];
        if (d >= 0) deficits.push_back(d);
      }
      loss += surrogate(S, b.train_cut);
      const int v = b.pairs() - static_cast<int>(deficits.size());
      short_by[k] = std::max(0, b.train_cut - v);
      if (short_by[k] > 0) {
        std::partial_sort(deficits.begin(), deficits.begin() + short_by[k], deficits.end());
        for (int i = 0; i < short_by[k]; ++i) shortfall += deficits[i];
      }
      active[k] = short_by[k] > 0 ? 1 : 0;
      if (!active[k]) {
        add_batch_gradient(k, dloss_dsoft(S, b.train_cut), diffs[k], dout.data());
        any_met = true;
      }
    }
    met_pending = any_met;  // back-propagated only if training goes on (see the loop)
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
      } else if (patience > 0 && ++stale >= patience) {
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
      if (active[k] && met[k] < packed_[k].train_cut) active_met = false;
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
      add_pair_gradient(b.length, live_idx.data() + off, dloss_dsoft(S[k], b.train_cut) * s_.beta * sgn * sj * (1.0 - sj),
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

}  // namespace hsbc
