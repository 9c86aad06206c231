#pragma once
// HSBC (Hypothesis Space Batch Cutting): every answered batch cuts the ensemble with a conservative vote; members
// are trained on a surrogate of the cuts, filtered, and the survivors densified. Registered as method "hsbc".
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "hsbc_alignment/core/learner.hpp"

namespace hsbc {

/// HSBC's settings; section `hsbc:` (members, gamma and beta come from the session and the task).
struct HsbcSettings : LearnerSettings {
  int members = kDefaultMembers;  // M (the session's)
  double gamma = kDefaultGamma;   // the session's: a member may disagree with N - floor((1-gamma) N) labels per batch
  /// The session's `gamma: auto`: every stored batch is cut, each round anew, by an estimate of the share of false
  /// labels (gamma_auto.md); gamma is then unused.
  bool gamma_auto = false;
  // gamma auto only:
  int auto_members = 0;         // 0: the learner's own ensemble judges the labels; > 0: a probe of this many members
  double auto_gamma = 0.5;      // the probe's gamma (an HSBC ensemble with a fixed cut, trained on every batch)
  double auto_z = 1.645;        // standard normal quantile of the estimate's one-sided upper bound (95 %)
  /// How the share of false labels is estimated from the judged labels (gamma_auto.md): "mean", the share of
  /// contradicted labels; "censored", a binomial fit to each trained batch's count of contradicted labels in which
  /// a count at the batch's allowance only says "at least that many" (members trained to meet a cut may fit the
  /// false labels beyond it, so such a count hides how many there are).
  std::string auto_estimate = "mean";
  /// censored only: a prior on the share, worth auto_prior_labels labels of which auto_prior_rate are false (a Beta
  /// prior in the fit and its bound), so that the first rounds, whose few trained labels the members may fit
  /// whether false or not, are cut as if that share were false; 0 labels: no prior.
  int auto_prior_labels = 0;
  double auto_prior_rate = 0.25;
  double auto_share = 1.0;      // the part of the labels counted: those whose pairs the reward orders most clearly
  double auto_quantile = 0.9;   // the allowance covers this quantile of the batches' shares of contradicted labels
                                // (1: the worst stored batch)
  /// Whose quantile: "batches", the stored batches' shares as judged; "binomial", that of a batch whose labels
  /// each err on their own at the estimated rate (a judged count can be held down by members fitting false labels).
  std::string auto_spread = "batches";
  /// What the members train toward: "bound", the cut the filter applies; "estimate", the tighter cut of the point
  /// estimate (floor(rate n) + 1 labels allowed), while the filter still applies the bound's.
  std::string auto_train = "bound";
  double auto_max_gamma = 0.5;  // the largest gamma auto sets: a member may always contradict at most this share of
                                // a batch (at least one label)
  /// While gamma auto allows at most this share of the latest batch to be contradicted (few false labels
  /// estimated), the active-set trainer trains members up to max_steps, patience off; above it, patience applies
  /// (longer training then fits the false labels the allowance leaves). 0.2 (default): at most 2 labels of 10;
  /// 0: patience always applies.
  double auto_full_training = 0.2;
  double beta = kDefaultBeta;   // the task's soft-vote sharpness
  double kappa = 3.0;
  double mu = 0.75;
  double lr = 5e-3;
  double weight_decay = 1e-3;
  int max_steps = 500;
  /// "active_set" (default): hsbc_active_set_trainer.cpp, the reference's objective trained until every cut is met
  /// with margin. "reference": hsbc_reference_trainer.cpp, the reference's max_steps full-history Adam steps.
  std::string trainer = "active_set";
  // active_set only:
  int check_every = 3;          // a member is re-evaluated on every stored batch every check_every steps
  double stop_margin = 0.005;   // a label counts as met only when s*(R0-R1) >= stop_margin (segment-mean units)
  /// A member whose shortfall (the summed distance to the margin of the labels it still needs per violated cut)
  /// has not fallen below its best by more than min_progress, relatively, for `patience` checks is left to the
  /// filter (patience 0: never give up before max_steps).
  int patience = 40;
  double min_progress = 0.0;
  double live_logit = 6.0;      // labels with |beta s dR| >= live_logit have no gradient left: held until the next check
  // both:
  double densify_noise = 1e-4;

  void bind(LearnerParams& p) override;
  /// Checks the fields as they are (members, gamma and beta included).
  void validate() const;
  void validate(const LearnerContext& c) const override;
  std::unique_ptr<PreferenceLearner> make(const LearnerContext& c) const override;
  /// A copy with the context's members, gamma and beta.
  HsbcSettings in(const LearnerContext& c) const;
};

/// One stored batch, laid out for batched forward passes: columns [seg0 of pair 0 | seg1 of pair 0 | ...].
struct PackedBatch {
  MatrixXf x;                   // d x (2 n L)
  /// The same columns as indices into the learner's table of distinct states (HsbcLearner::states()).
  std::vector<int> state;
  std::vector<float> sign;      // s_j = +1 when the first segment is preferred, -1 otherwise
  int length = 0;               // L
  int cut = 0;                  // c_k = floor((1 - gamma) n); gamma auto: n - allowed_misfits(n), every round
  int train_cut = 0;            // the votes the trainers aim at: cut, or more (gamma auto, auto_train estimate)
  int pairs() const { return static_cast<int>(sign.size()); }
};

/// gamma auto's estimate of the share of false labels (gamma_auto.md).
struct NoiseEstimate {
  int labels = 0;               // labels counted: the auto_share of the probe's labels it orders most clearly
  int contradicted = 0;         // of them, those the probe's ensemble-mean reward orders the other way
  double rate = 1.0;            // the estimated share: contradicted / labels ("mean"), or the censored fit's (1 with no label)
  double upper = 1.0;           // its one-sided upper bound (Wilson's, or the censored fit's likelihood-ratio bound)
  double batch_quantile = 1.0;  // the auto_quantile of the stored batches' shares of contradicted labels
};
/// The one-sided Wilson score upper bound of a binomial rate k / n at the standard normal quantile z (1 for n = 0).
double wilson_upper(int k, int n, double z);
/// The censored binomial fit (`hsbc.auto_estimate: censored`): batch b shows count[b] contradicted labels of n[b];
/// a count >= cap[b] (the labels its members were allowed to contradict) counts as "at least max(cap[b], count[b])"
/// (a batch with cap 0 says nothing). A prior worth prior_labels labels of which prior_rate are false adds
/// prior_rate prior_labels log(p) + (1 - prior_rate) prior_labels log(1 - p) to the log-likelihood (0 labels: none;
/// a Beta(prior_rate L + 1, (1 - prior_rate) L + 1) prior). Returns the share that maximises it (the maximum-likelihood
/// share, or with a prior the posterior mode; on a grid of 1/4000) and the first grid share beyond the one-sided
/// likelihood-ratio bound at z (2 (l(rate) - l(upper)) > z^2), at most 1; {1, 1} with neither a batch that says
/// something nor a prior.
struct CensoredFit {
  double rate = 1.0, upper = 1.0;
};
CensoredFit censored_binomial_fit(const std::vector<int>& count, const std::vector<int>& n, const std::vector<int>& cap,
                                  double z, double prior_labels = 0, double prior_rate = 0.25);
/// The smallest k with P(Binomial(n, p) <= k) >= q (0 for q <= 0 or p <= 0).
int binomial_quantile(int n, double p, double q);
/// The labels of a batch of n a member may contradict under gamma auto by the mean: floor(upper n) + 1 (the
/// estimated count of false labels, rounded down, and one vote of slack), at most n. (The learner's allowance is
/// the larger of this and the batches' spread, HsbcLearner::allowed_misfits.)
int auto_allowed_misfits(double upper, int n);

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

class HsbcLearner;
/// gamma auto's probe, owned by its learner and copied with it (a copy of a learner is a copy of its probe too).
class ProbeHolder {
 public:
  ProbeHolder() = default;
  explicit ProbeHolder(std::unique_ptr<HsbcLearner> p);
  ProbeHolder(const ProbeHolder& o);
  ProbeHolder& operator=(const ProbeHolder& o);
  ProbeHolder(ProbeHolder&&) noexcept;
  ProbeHolder& operator=(ProbeHolder&&) noexcept;
  ~ProbeHolder();
  HsbcLearner* get() const { return p_.get(); }
  HsbcLearner* operator->() const { return p_.get(); }
  explicit operator bool() const { return static_cast<bool>(p_); }

 private:
  std::unique_ptr<HsbcLearner> p_;
};

class HsbcLearner : public PreferenceLearner {
 public:
  HsbcLearner(int input_dim, const HsbcSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool);
  void add_batch(const std::vector<LabeledQuery>& batch) override;
  UpdateStats update(int round) override;
  const RewardEnsemble& ensemble() const override { return ensemble_; }
  RewardEnsemble& mutable_ensemble() override { return ensemble_; }
  std::string method() const override { return "hsbc"; }
  /// gamma auto: the probe's parameters and the last estimate; otherwise nothing.
  std::string save_state() const override;
  void load_state(const std::string& bytes) override;
  /// Same value as the generic version, from one ensemble-mean pass over the distinct stored states.
  double label_agreement() const override;
  /// For every stored cutting label, in order: the ensemble-mean return difference R(preferred) - R(other) (< 0:
  /// the mean reward contradicts the label).
  std::vector<float> label_margins() const;
  int final_survivors() const override;

  /// Surrogate training only (no filtering): exposed for tests comparing the two trainers.
  UpdateStats train(int round);
  /// Members meeting every stored cut.
  std::vector<char> survivors() const;
  const std::vector<PackedBatch>& packed() const { return packed_; }
  /// Every distinct stored state (d x U). Segments overlap (pairs are cut from a few trajectories, each paired
  /// with the 20 buffered ones), so a state appears in several batches; training and the filter evaluate each
  /// distinct state once per pass and sum segment returns from those rewards (exact: equal features, equal reward).
  const MatrixXf& states() const { return states_; }
  /// gamma auto: the estimate the stored cuts come from (labels 0 before the first update).
  const NoiseEstimate& noise_estimate() const { return estimate_; }
  /// gamma auto: the probe (nullptr otherwise).
  const HsbcLearner* probe() const { return probe_.get(); }
  /// The labels of a batch of n a member may contradict: n - floor((1 - gamma) n), or under gamma auto the larger
  /// of the last estimate's floor(upper n) + 1 and ceil(batch_quantile n), at most n / 2 (at least 1).
  int allowed_misfits(int n) const;
  /// The labels of a batch of n a member is trained to contradict at most: allowed_misfits(n), or under gamma auto
  /// with auto_train estimate the smaller floor(rate n) + 1.
  int train_misfits(int n) const;
  /// The active-set trainer's patience in the coming training: 0 under gamma auto while allowed_misfits of the
  /// latest batch is at most auto_full_training of it, hsbc.patience otherwise.
  int patience_now() const;
  const HsbcSettings& settings() const { return s_; }
  HsbcSettings& mutable_settings() { return s_; }

 private:
  // The two trainers, one file each: they return the member's final surrogate loss and count its Adam steps.
  double train_reference(int m, int& steps);    // hsbc_reference_trainer.cpp
  double train_active_set(int m, int& steps);   // hsbc_active_set_trainer.cpp
  /// R(first) - R(second) under the ensemble-mean reward for every stored cutting label, in batch order: one
  /// ensemble-mean pass over the distinct stored states (label_agreement and label_margins read it).
  std::vector<float> mean_differences() const;
  // Pieces both trainers use.
  /// One forward pass of member m over every distinct state (kept in ws), then every batch's return differences.
  void all_differences(int m, MlpWorkspace& ws, std::vector<std::vector<float>>& diffs) const;
  /// Adds batch k's surrogate gradient (dL/dS_k = g) to dout, indexed like states_.
  void add_batch_gradient(int k, double g, const std::vector<float>& diff, float* dout) const;
  /// The soft vote S_k = sum_j sigmoid(beta s_j dR_j) of batch k.
  double soft_vote(int k, const std::vector<float>& diff) const;
  /// dL/dS_k of the surrogate term -log sigmoid(kappa (S_k - mu c_k)), and the term itself.
  double dloss_dsoft(double S, int cut) const;
  double surrogate(double S, int cut) const;
  /// Sets every stored batch's cut from allowed_misfits (gamma auto, after a new estimate).
  void recut();
  /// gamma auto: the estimate from the probe's counts, then recut(). The censored estimate passes its fit (rate and
  /// upper); the mean one computes them from the counts.
  void set_estimate(int labels, int contradicted, double batch_quantile, const CensoredFit* fit = nullptr);
  int trained_batches_ = 0;                         // stored batches the last training saw (gamma auto judges those)
  HsbcSettings s_;
  uint64_t seed_;
  ProbeHolder probe_;                               // gamma auto with auto_members > 0
  NoiseEstimate estimate_;
  std::shared_ptr<ThreadPool> pool_;
  RewardEnsemble ensemble_;
  std::vector<PackedBatch> packed_;
  MatrixXf states_;                                 // d x U distinct states
  std::unordered_map<std::string, int> state_id_;   // a state's bytes -> its column in states_
};

}  // namespace hsbc
