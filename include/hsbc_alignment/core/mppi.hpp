#pragma once
// MPPI on a pool of worker threads created once, one mjData per worker. Each control step snapshots the nominal
// plan and the current state, hands fixed chunks of samples to the workers (rollout, then one batched ensemble
// evaluation of the chunk's K_c x H states), and reduces in the calling thread. Sample noise is drawn from
// streams keyed by (seed, step, chunk), so trajectories are bit-identical whatever the thread count.
#include <atomic>
#include <functional>
#include <memory>
#include <vector>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/core/thread_pool.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

enum class PolicyMode { kMppi, kRandom };

struct RolloutRequest {
  PolicyMode mode = PolicyMode::kMppi;
  /// Reward planned on: the ensemble mean when set, else the task's ground-truth reward.
  const RewardEnsemble* ensemble = nullptr;
  MppiSettings mppi;
  int length = 100;                 // control steps executed
  uint64_t seed = 0;                // start state, sampling noise and exploration noise
  double exploration_noise = 0.0;   // std of Gaussian noise added to each executed action (then clipped)
  int random_hold = 10;             // random policy: each uniform action is held this many steps
  /// Called after each executed step with the number of steps done and the state reached (for feedback and
  /// visualisation); return false to cancel (the trajectory then holds the steps done so far).
  std::function<bool(int, const mjData&)> progress;
};

/// Counters accumulated over the planner's lifetime (for benchmarks and per-round statistics).
struct PlannerCounters {
  double sim_seconds = 0;       // summed over workers: time inside sample rollouts
  double reward_seconds = 0;    // summed over workers: time in the batched ensemble evaluation
  double wall_seconds = 0;      // wall time of planning iterations (rollouts + evaluation + reduction)
  long long sim_steps = 0;      // mj_step calls inside sample rollouts
  long long reward_states = 0;  // states evaluated by the ensemble
  long long dropped_samples = 0;
};

class MppiPlanner {
 public:
  MppiPlanner(std::shared_ptr<const Task> task, int threads);
  MppiPlanner(std::shared_ptr<const Task> task, std::shared_ptr<ThreadPool> pool);

  /// Plans and executes one rollout from a start state drawn with req.seed.
  Trajectory rollout(const RolloutRequest& req);
  /// Same, from a given start state (copied from start; must belong to this task's model).
  Trajectory rollout_from(const RolloutRequest& req, const mjData* start);

  const PlannerCounters& counters() const { return counters_; }
  void reset_counters() { counters_ = PlannerCounters{}; }
  const Task& task() const { return *task_; }
  ThreadPool& pool() { return *pool_; }
  std::shared_ptr<ThreadPool> shared_pool() { return pool_; }

 private:
  struct Worker {
    DataPtr data;
    MlpWorkspace ws;
    MatrixXf feats;
    AlignedFloats rewards;
    std::vector<double> actions;  // spline: a sample's interpolated H x nu actions
    double sim_s = 0, reward_s = 0;
    long long steps = 0, states = 0;
  };
  void plan_step(const RolloutRequest& req, const mjData* state, int step, std::vector<double>& nominal);
  Trajectory run(const RolloutRequest& req, mjData* env);

  std::shared_ptr<const Task> task_;
  std::shared_ptr<ThreadPool> pool_;
  std::vector<Worker> workers_;
  std::vector<double> samples_;   // K x H x nu
  std::vector<double> returns_;   // K
  PlannerCounters counters_;
};

}  // namespace hsbc
