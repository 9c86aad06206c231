#pragma once
// Reward learners over an ensemble: HSBC (batch cuts with a conservative vote) and the Bradley-Terry baseline.
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/thread_pool.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

struct HsbcSettings {
  int members = 16;             // M
  double gamma = 0.2;           // conservativeness: a member may disagree with N - floor((1-gamma) N) labels per batch
  double beta = 10.0;           // soft-vote sharpness
  double kappa = 3.0;
  double mu = 0.75;
  double lr = 5e-3;
  double weight_decay = 1e-3;
  int max_steps = 500;          // Adam steps per round (the reference always runs all of them)
  /// Active-set training: every check_every steps a member is re-evaluated on every stored batch; it stops once
  /// it meets every cut with margin. Until the next check its steps train the batches whose cut it does not meet
  /// with margin, plus (train_met_batches) the gradient of the met batches' terms taken at the check.
  /// false: the reference's max_steps full-history steps.
  bool early_stop = true;
  int check_every = 3;
  double stop_margin = 0.005;   // a label counts as met only when s*(R0-R1) >= stop_margin (segment-mean units)
  /// A member whose shortfall (the summed distance to the margin of the labels it still needs per violated cut)
  /// has not fallen below its best by more than min_progress, relatively, for `patience` checks is left to the
  /// filter (patience 0: never give up before max_steps).
  int patience = 40;
  double min_progress = 0.0;
  int max_active_batches = 0;   // at most this many violated batches per step, the most violated first (0: all)
  /// true (default): the met batches' surrogate terms stay in the objective, as in the reference; their gradient,
  /// computed at every check over the distinct states, is added to every step until the next check. It keeps the
  /// survivors through a session (trained on violated batches only, members break met cuts and the survivors die
  /// out within ~10 rounds): better with a vote of slack (gamma 0.3 at 20 % false labels: 0.91 of the oracle against
  /// 0.77), worse with none (gamma matched), and slower per round; see the README.
  /// false: only violated batches are trained (with max_active_batches 2, check_every 10, patience 6,
  /// min_progress 0.02: the trainer of earlier versions).
  bool train_met_batches = true;
  double live_logit = 6.0;      // labels with |beta s dR| >= live_logit have no gradient left: held until the next check
  double densify_noise = 1e-4;
  void validate() const;
};

struct BtSettings {
  int members = 16;
  double temperature = 10.0;    // P(first) = sigmoid(temperature * (R0 - R1))
  double lr = 5e-3;
  double weight_decay = 1e-3;
  int steps = 50;               // Adam steps per round
  int minibatch = 32;           // pairs per step (all pairs when fewer)
  void validate() const;
};

/// What one update did (per round).
struct UpdateStats {
  double loss = 0;              // summed over members, at the end of training
  int steps_run = 0;            // Adam steps, summed over members
  int survivors = 0;            // members meeting every cut (HSBC) / members (BT)
  bool densified = false;
  double train_seconds = 0;
};

class PreferenceLearner {
 public:
  virtual ~PreferenceLearner() = default;
  /// Adds one answered batch (FIRST/SECOND cut; EQUAL kept for learners that model ties; SKIP refused).
  virtual void add_batch(const std::vector<LabeledQuery>& batch) = 0;
  /// Trains on everything so far (and, for HSBC, filters and densifies).
  virtual UpdateStats update(int round) = 0;
  virtual const RewardEnsemble& ensemble() const = 0;
  virtual RewardEnsemble& mutable_ensemble() = 0;
  virtual std::string method() const = 0;
  /// Fraction of the non-tie labels so far whose preferred segment has the higher ensemble-mean return.
  /// (This generic version scores every stored segment; HSBC scores its table of distinct states once.)
  virtual double label_agreement() const;
  const std::vector<LabeledQuery>& labels() const { return labels_; }
  int batches() const { return batches_; }

 protected:
  std::vector<LabeledQuery> labels_;
  int batches_ = 0;
};

/// One stored batch, laid out for batched forward passes: columns [seg0 of pair 0 | seg1 of pair 0 | ...].
struct PackedBatch {
  MatrixXf x;                   // d x (2 n L)
  /// The same columns as indices into the learner's table of distinct states (HsbcLearner::states()).
  std::vector<int> state;
  std::vector<float> sign;      // s_j = +1 when the first segment is preferred, -1 otherwise
  int length = 0;               // L
  int cut = 0;                  // c_k = floor((1 - gamma) n)
  int pairs() const { return static_cast<int>(sign.size()); }
};

/// floor((1 - gamma) n), robust to the rounding of 1 - gamma.
int cut_threshold(double gamma, int n);
/// Hard votes V_k of member m on a batch: labels with s*(R0-R1) > margin. Strict, unlike the spec's H(0) = 1: a
/// member whose two segment returns are exactly equal does not agree. Otherwise a dead network (every ReLU off,
/// a constant output) agrees with every label, survives every cut, and densify fills the ensemble with it.
int hard_votes(const RewardEnsemble& e, int m, const PackedBatch& b, MlpWorkspace& ws, double margin = 0.0);
/// Segment-return differences R_m(seg0) - R_m(seg1) of member m for every pair of the batch.
void return_differences(const RewardEnsemble& e, int m, const PackedBatch& b, MlpWorkspace& ws, std::vector<float>& out);
/// The spec's densify step on a survivor mask; returns true when members were replaced.
bool densify(RewardEnsemble& e, const std::vector<char>& survives, double noise, Rng& rng);

class HsbcLearner : public PreferenceLearner {
 public:
  HsbcLearner(int input_dim, const HsbcSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool);
  void add_batch(const std::vector<LabeledQuery>& batch) override;
  UpdateStats update(int round) override;
  const RewardEnsemble& ensemble() const override { return ensemble_; }
  RewardEnsemble& mutable_ensemble() override { return ensemble_; }
  std::string method() const override { return "hsbc"; }
  /// Same value as the generic version, from one ensemble-mean pass over the distinct stored states.
  double label_agreement() const override;

  /// Surrogate training only (no filtering): exposed for tests comparing the early-stopping trainer to the full one.
  UpdateStats train(int round);
  /// Members meeting every stored cut.
  std::vector<char> survivors() const;
  const std::vector<PackedBatch>& packed() const { return packed_; }
  /// Every distinct stored state (d x U). Segments overlap (pairs are cut from a few trajectories, each paired
  /// with the 20 buffered ones), so a state appears in several batches; training and the filter evaluate each
  /// distinct state once per pass and sum segment returns from those rewards (exact: equal features, equal reward).
  const MatrixXf& states() const { return states_; }
  const HsbcSettings& settings() const { return s_; }
  HsbcSettings& mutable_settings() { return s_; }

 private:
  double train_member(int m, int& steps);
  double dloss_dsoft(double S, int cut) const;
  HsbcSettings s_;
  uint64_t seed_;
  std::shared_ptr<ThreadPool> pool_;
  RewardEnsemble ensemble_;
  std::vector<PackedBatch> packed_;
  MatrixXf states_;                                 // d x U distinct states
  std::unordered_map<std::string, int> state_id_;   // a state's bytes -> its column in states_
};

class BtLearner : public PreferenceLearner {
 public:
  BtLearner(int input_dim, const BtSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool);
  void add_batch(const std::vector<LabeledQuery>& batch) override;
  UpdateStats update(int round) override;
  const RewardEnsemble& ensemble() const override { return ensemble_; }
  RewardEnsemble& mutable_ensemble() override { return ensemble_; }
  std::string method() const override { return "bt"; }

 private:
  BtSettings s_;
  uint64_t seed_;
  std::shared_ptr<ThreadPool> pool_;
  RewardEnsemble ensemble_;
  std::vector<int> usable_;  // indices into labels_ of FIRST / SECOND / EQUAL answers
};

}  // namespace hsbc
