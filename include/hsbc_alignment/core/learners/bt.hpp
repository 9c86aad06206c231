#pragma once
// The Bradley-Terry ensemble ("PEBBLE"'s reward model): each member trained on the logistic likelihood of the
// labels, ties as 0.5. Registered as method "bt".
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/core/learner.hpp"

namespace hsbc {

/// BT's settings; section `bt:` (members and temperature come from the session and the task).
struct BtSettings : LearnerSettings {
  int members = 16;             // M (the session's)
  double temperature = 10.0;    // the task's bt_temperature: P(first) = sigmoid(temperature * (R0 - R1))
  double lr = 5e-3;
  double weight_decay = 1e-3;
  int steps = 50;               // Adam steps per round
  int minibatch = 32;           // pairs per step (all pairs when fewer)

  void bind(LearnerParams& p) override;
  void validate() const;
  void validate(const LearnerContext& c) const override;
  std::unique_ptr<PreferenceLearner> make(const LearnerContext& c) const override;
  BtSettings in(const LearnerContext& c) const;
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
