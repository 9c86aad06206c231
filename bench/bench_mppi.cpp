// MPPI benchmark: simulation rate inside MPPI at 1 and 2 threads against the raw mj_step rate of the same model,
// and the reward evaluation's FLOP rate against a plain Eigen matrix product of the same size; with the fused reward
// kernels (where built) and with Eigen's products alone.
//   hsbc_bench_mppi [task=cartpole] [steps=20] [out=bench/results/mppi_<task>.md]
#include <Eigen/Core>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>

#include "bench_common.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/mppi.hpp"

using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  std::map<std::string, std::string> a{{"task", "cartpole"}, {"steps", "20"}, {"out", ""}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_mppi [task=NAME] [steps=N] [out=FILE]")) return 2;
  try {
    const auto spec = hsbc::load_task_file(hsbc::resolve_task(a["task"], hsbc::default_config_dir()));
    auto task = std::make_shared<const hsbc::Task>(spec);
    const int steps = std::stoi(a["steps"]);
    const std::string out = a["out"].empty() ? "bench/results/mppi_" + spec.name + ".md" : a["out"];

    // 1. raw mj_step rate, one thread, from the task's start state with random controls
    auto d = task->make_data();
    hsbc::Rng rng(1);
    task->reset(d.get(), rng);
    const mjModel* m = task->model();
    for (int i = 0; i < 1000; ++i) mj_step(m, d.get());
    long long raw_n = 0;
    double raw_s = 0;
    const auto t0 = Clock::now();
    while (raw_s < 1.5) {  // blocks of 1000 steps for 1.5 s; a fresh start state every 500 steps
      for (int i = 0; i < 1000; ++i, ++raw_n) {
        if (raw_n % 500 == 0) task->reset(d.get(), rng);
        if (raw_n % 10 == 0)
          for (int k = 0; k < m->nu; ++k) d->ctrl[k] = rng.uniform(-1, 1);
        mj_step(m, d.get());
      }
      raw_s = std::chrono::duration<double>(Clock::now() - t0).count();
    }
    const double raw_rate = raw_n / raw_s;

    // 2. MPPI on a 16-member ensemble at 1 and 2 threads (training settings)
    hsbc::RewardEnsemble ens(16, task->feature_dim(), 7);
    struct Row { bool fused; int threads; double sim_rate_per_thread, wall_rate, iters_per_s, flops_rate; };
    std::vector<Row> rows;
    // the fused reward kernels (dense_kernels.hpp, where built) and, for comparison, Eigen's products alone
    std::vector<bool> kernel_settings{ens.uses_kernels()};
    if (ens.uses_kernels()) kernel_settings.push_back(false);
    for (bool fused : kernel_settings)
    for (int threads : {1, 2}) {
      ens.set_use_kernels(fused);
      hsbc::MppiPlanner planner(task, threads);
      hsbc::RolloutRequest req;
      req.ensemble = &ens;
      req.mppi = spec.train_mppi;
      req.length = 2;
      req.seed = 3;
      planner.rollout(req);  // warm-up
      planner.reset_counters();
      req.length = steps;
      const auto t1 = Clock::now();
      planner.rollout(req);
      const double wall = std::chrono::duration<double>(Clock::now() - t1).count();
      const auto& c = planner.counters();
      const double flops = 2.0 * ens.macs_per_state() * ens.members() * c.reward_states;
      rows.push_back({fused, threads, c.sim_steps / c.sim_seconds, c.sim_steps / c.wall_seconds, steps / wall,
                      flops / c.reward_seconds});
    }
    // 3. plain Eigen float GEMM of the size the planner evaluates per chunk (64x64 by 64 x chunk*H), one thread
    const int h = ens.hidden();
    const int cols = spec.train_mppi.samples_per_chunk * spec.train_mppi.horizon;
    Eigen::MatrixXf W = Eigen::MatrixXf::Random(h, h), X = Eigen::MatrixXf::Random(h, cols), Y(h, cols);
    const int reps = std::max(50, static_cast<int>(2e9 / (2.0 * h * h * cols)));
    for (int i = 0; i < 5; ++i) Y.noalias() = W * X;
    auto t2 = Clock::now();
    for (int i = 0; i < reps; ++i) {
      Y.noalias() = W * X;
      X(0, 0) += Y(0, 0) * 1e-9f;
    }
    const double gemm = 2.0 * h * h * cols * reps / std::chrono::duration<double>(Clock::now() - t2).count();

    std::ostringstream md;
    md << "# MPPI benchmark: " << spec.name << "\n\n"
       << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
       << "K=" << spec.train_mppi.samples << " H=" << spec.train_mppi.horizon << " frame_skip=" << spec.frame_skip
       << ", ensemble M=16 (d=" << task->feature_dim() << "), " << steps << " control steps; command: `hsbc_bench_mppi task="
       << spec.name << " steps=" << steps << "`\n\n"
       << "raw mj_step rate (1 thread): " << static_cast<long long>(raw_rate) << " steps/s\n\n"
       << "| reward products | threads | control steps/s | sim steps/s per thread inside MPPI | % of raw | sim steps/s wall "
          "(all threads) | speed-up | reward GFLOP/s per thread | % of plain GEMM |\n|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& r : rows) {
      const Row& one = r.fused == rows[0].fused ? rows[0] : rows[2];  // the 1-thread row of the same products
      char buf[320];
      std::snprintf(buf, sizeof buf, "| %s | %d | %.2f | %.0f | %.0f %% | %.0f | %.2fx | %.1f | %.0f %% |\n",
                    r.fused ? "fused kernels" : "Eigen", r.threads, r.iters_per_s, r.sim_rate_per_thread,
                    100 * r.sim_rate_per_thread / raw_rate, r.wall_rate, r.iters_per_s / one.iters_per_s,
                    r.flops_rate / 1e9, 100 * r.flops_rate / gemm);
      md << buf;
    }
    char buf[200];
    std::snprintf(buf, sizeof buf, "\nplain Eigen float GEMM %dx%d by %dx%d (1 thread): %.1f GFLOP/s\n", h, h, h, cols,
                  gemm / 1e9);
    md << buf;
    std::cout << md.str();
    std::ofstream(out) << md.str();
    std::cout << "wrote " << out << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_bench_mppi: error: " << e.what() << "\n";
    return 1;
  }
}
