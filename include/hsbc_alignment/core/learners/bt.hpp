#pragma once
// The Bradley-Terry ensemble ("PEBBLE"'s reward model): each member trained on the logistic likelihood of the
// labels, ties as 0.5. Registered as method "bt"; with the paper's two robust losses in its place, as "mae" (mean
// absolute error of the predicted probability) and "tce" (Taylor cross-entropy of order `order`, Feng et al. 2020).
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/core/learner.hpp"

namespace hsbc {

/// The loss each pair's predicted probability P of its answer is trained on: -log P; 1 - P; sum_{i<=t} (1-P)^i / i.
enum class BtLoss { kCrossEntropy, kMae, kTaylorCe };

/// One Bradley-Terry fit: P(first) = sigmoid(temperature (R0 - R1)) with R a segment's mean reward, Adam from a
/// fresh optimiser. Its defaults are those of every learner that fits this way (bt, mae, tce, rime).
struct BtFit {
  BtLoss loss = BtLoss::kCrossEntropy;
  int tce_order = 2;            // tce only
  double temperature = kDefaultBtTemperature;  // the task's bt_temperature
  double lr = 5e-3;
  double weight_decay = 1e-3;
  int steps = 50;               // Adam steps per member and round
  int minibatch = 32;           // pairs per step, drawn without replacement (all pairs when fewer)
};

/// BT's settings; section `bt:` (`mae:`, `tce:`; members and temperature come from the session and the task).
struct BtSettings : LearnerSettings, BtFit {
  std::string name = "bt";      // the method and its settings section
  int members = kDefaultMembers;  // M (the session's)

  void bind(LearnerParams& p) override;
  void validate() const;
  void validate(const LearnerContext& c) const override;
  std::unique_ptr<PreferenceLearner> make(const LearnerContext& c) const override;
  BtSettings in(const LearnerContext& c) const;
};

/// A labelled pair and the probability its first segment is preferred that the fit aims at (1, 0; 0.5 for a tie).
struct BtSample {
  const LabeledQuery* label = nullptr;
  double target = 1.0;
};
/// The target of an answer: FIRST 1, SECOND 0, EQUAL 0.5.
double bt_target(Answer a);
/// Trains member m of e, from its current parameters, for f.steps Adam steps on random minibatches of `samples`
/// (every segment of one length); returns the last step's loss. The minibatches come from rng alone, so the fit is
/// the same on any thread.
double fit_bradley_terry(RewardEnsemble& e, int m, const std::vector<BtSample>& samples, const BtFit& f, Rng& rng);

class BtLearner : public PreferenceLearner {
 public:
  BtLearner(int input_dim, const BtSettings& s, uint64_t seed, std::shared_ptr<ThreadPool> pool);
  void add_batch(const std::vector<LabeledQuery>& batch) override;
  UpdateStats update(int round) override;
  const RewardEnsemble& ensemble() const override { return ensemble_; }
  RewardEnsemble& mutable_ensemble() override { return ensemble_; }
  std::string method() const override { return s_.name; }

 private:
  BtSettings s_;
  uint64_t seed_;
  std::shared_ptr<ThreadPool> pool_;
  RewardEnsemble ensemble_;
  std::vector<int> usable_;  // indices into labels_ of FIRST / SECOND / EQUAL answers
};

}  // namespace hsbc
