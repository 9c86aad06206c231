#pragma once
// Evaluation: MPPI (eval settings) on the ensemble mean from the task's start states; the score is the ground-truth
// return summed over the rollout. The oracle is the same planner on the ground-truth reward. A task without a ground
// truth is scored by what can be known without one: the return under the learned reward (the ensemble mean).
#include <vector>

#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/rollout_provider.hpp"

namespace hsbc {

struct EvalSettings {
  int rollouts = 1;            // evaluation rollouts averaged (start states seeded by seed + i)
  int length = 200;            // control steps
  int pearson_steps = 200;     // Pearson correlation over the first steps
  MppiSettings mppi;
  void validate() const;
};

struct EvalResult {
  std::vector<double> returns;   // ground-truth return of each rollout (NaN without a ground truth)
  std::vector<double> pearson;   // per rollout, between r_bar and the true reward along it (NaN when undefined)
  std::vector<double> learned_reward_returns;  // each rollout's return under the ensemble mean (NaN without one)
  std::vector<Trajectory> rollouts;            // the evaluation rollouts themselves
  double mean_return = 0, std_return = 0, mean_pearson = 0;
  double mean_learned_reward_return = 0;
  double seconds = 0;
};

/// Pearson correlation of two equally long series; NaN when either is constant.
double pearson(const std::vector<double>& a, const std::vector<double>& b);

/// ensemble == nullptr plans on the true reward (the oracle); Pearson is then against the ensemble `scored` if set.
/// Without a ground truth only the learned reward can be planned on and scored (returns and Pearson are NaN).
EvalResult evaluate(MppiPlanner& planner, const RewardEnsemble* ensemble, const EvalSettings& s, uint64_t seed,
                    const RewardEnsemble* scored = nullptr);
/// The same on any rollout provider (e.g. planner nodes): all evaluation rollouts are requested at once.
EvalResult evaluate(RolloutProvider& provider, const Task& task, const RewardEnsemble* ensemble, const EvalSettings& s,
                    uint64_t seed, const RewardEnsemble* scored = nullptr);

/// The pieces of evaluate(), for planning several evaluations in one request (learned and oracle together):
/// the rollouts to plan, then the result from the planned trajectories (seconds is left to the caller).
std::vector<RolloutRequest> evaluation_requests(const RewardEnsemble* ensemble, const EvalSettings& s, uint64_t seed);
EvalResult score_evaluation(const std::vector<Trajectory>& rollouts, const RewardEnsemble* correlated, const EvalSettings& s);

}  // namespace hsbc
