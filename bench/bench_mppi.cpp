// MPPI benchmark: simulation rate inside MPPI at 1 and 2 threads against the raw mj_step rate of the same model,
// and the reward evaluation's FLOP rate against a plain Eigen matrix product of the same size; with the fused reward
// kernels (where built) and with Eigen's products alone; and MPPI on the ground-truth reward, the registered C++
// function against the same reward declared as an expression (config/rewards/builtin_declared.yaml), 2 threads.
//   hsbc_bench_mppi [task=cartpole] [steps=20] [repeats=5] [out=bench/results/mppi_<task>.md]
#include <Eigen/Core>
#include <algorithm>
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
  std::map<std::string, std::string> a{{"task", "cartpole"}, {"steps", "20"}, {"repeats", "5"}, {"out", ""}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_mppi [task=NAME] [steps=N] [repeats=R] [out=FILE]")) return 2;
  try {
    const auto spec = hsbc::load_task_file(hsbc::resolve_task(a["task"], hsbc::default_config_dir()));
    auto task = std::make_shared<const hsbc::Task>(spec);
    const int steps = std::stoi(a["steps"]);
    const std::string out = a["out"].empty() ? "bench/results/mppi_" + spec.name + ".md" : a["out"];

    const int repeats = std::stoi(a["repeats"]);
    if (repeats < 1) throw std::invalid_argument("repeats: must be >= 1");

    // 1. raw mj_step rate, one thread, from the task's start state with random controls
    auto d = task->make_data();
    hsbc::Rng rng(1);
    task->reset(d.get(), rng);
    const mjModel* m = task->model();
    for (int i = 0; i < 1000; ++i) mj_step(m, d.get());
    long long raw_n = 0;
    auto raw_rate = [&](double seconds) {  // blocks of 1000 steps; a fresh start state every 500 steps
      long long n = 0;
      double s = 0;
      const auto t0 = Clock::now();
      while (s < seconds) {
        for (int i = 0; i < 1000; ++i, ++n, ++raw_n) {
          if (raw_n % 500 == 0) task->reset(d.get(), rng);
          if (raw_n % 10 == 0)
            for (int k = 0; k < m->nu; ++k) d->ctrl[k] = rng.uniform(-1, 1);
          mj_step(m, d.get());
        }
        s = std::chrono::duration<double>(Clock::now() - t0).count();
      }
      return n / s;
    };

    // 2. MPPI on a 16-member ensemble at 1 and 2 threads (training settings)
    hsbc::RewardEnsemble ens(16, task->feature_dim(), 7);
    struct Sample { double sim_rate_per_thread, wall_rate, iters_per_s, flops_rate; };
    struct Row { bool fused; int threads; std::vector<Sample> runs; };
    std::vector<Row> rows;
    // the fused reward kernels (dense_kernels.hpp, where built) and, for comparison, Eigen's products alone
    std::vector<bool> kernel_settings{ens.uses_kernels()};
    if (ens.uses_kernels()) kernel_settings.push_back(false);
    for (bool fused : kernel_settings)
      for (int threads : {1, 2}) rows.push_back({fused, threads, {}});
    auto mppi = [&](Row& row) {
      ens.set_use_kernels(row.fused);
      hsbc::MppiPlanner planner(task, row.threads);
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
      row.runs.push_back({c.sim_steps / c.sim_seconds, c.sim_steps / c.wall_seconds, steps / wall, flops / c.reward_seconds});
    };
    // 3. plain Eigen float GEMM of the size the planner evaluates per chunk (64x64 by 64 x chunk*H), one thread
    const int h = ens.hidden();
    const int cols = spec.train_mppi.samples_per_chunk * spec.train_mppi.horizon;
    Eigen::MatrixXf W = Eigen::MatrixXf::Random(h, h), X = Eigen::MatrixXf::Random(h, cols), Y(h, cols);
    const int reps = std::max(50, static_cast<int>(2e9 / (2.0 * h * h * cols)));
    auto gemm_rate = [&]() {
      for (int i = 0; i < 5; ++i) Y.noalias() = W * X;
      const auto t2 = Clock::now();
      for (int i = 0; i < reps; ++i) {
        Y.noalias() = W * X;
        X(0, 0) += Y(0, 0) * 1e-9f;
      }
      return 2.0 * h * h * cols * reps / std::chrono::duration<double>(Clock::now() - t2).count();
    };
    // 4. MPPI on the ground truth (the oracle's planning): the C++ reward against the same reward declared in YAML
    std::shared_ptr<const hsbc::Task> declared;
    if (!spec.true_reward.empty()) {
      hsbc::TaskSpec ds = spec;
      ds.true_reward.clear();
      try {
        ds.true_reward_expression =
            hsbc::load_declared_reward(hsbc::default_config_dir() + "/rewards/builtin_declared.yaml", spec.true_reward);
        declared = std::make_shared<const hsbc::Task>(ds);
      } catch (const std::invalid_argument&) {  // no declared version of this reward: the rows are left out
      }
    }
    std::vector<double> builtin_rate, declared_rate, reward_ns[2];
    // the reward alone: nanoseconds per evaluation on 1000 stored states of the task's random-action rollout
    std::vector<hsbc::DataPtr> states;
    {
      hsbc::Rng srng(5);
      auto sd = task->make_data();
      task->reset(sd.get(), srng);
      std::vector<double> uu(task->nu());
      for (int i = 0; i < 1000; ++i) {
        for (auto& x : uu) x = srng.uniform(-1, 1);
        task->step(sd.get(), uu.data(), nullptr, nullptr);
        states.push_back(task->make_data());
        task->copy_state(sd.get(), states.back().get());
        mj_forward(task->model(), states.back().get());
      }
    }
    auto per_call_ns = [&](const hsbc::Task& t) {
      const std::vector<double> uu(t.nu(), 0.3);
      double sink = 0;
      const auto t0 = Clock::now();
      for (int rep = 0; rep < 200; ++rep)
        for (const auto& s : states) sink += t.true_reward(s.get(), uu.data());
      const double ns = 1e9 * std::chrono::duration<double>(Clock::now() - t0).count() / (200.0 * states.size());
      return sink == -1 ? 0.0 : ns;  // keeps the sum alive
    };
    std::vector<hsbc::Trajectory> oracle_runs[2];
    auto oracle = [&](std::shared_ptr<const hsbc::Task> t, std::vector<hsbc::Trajectory>& runs) {
      hsbc::MppiPlanner planner(t, 2);
      hsbc::RolloutRequest req;
      req.mppi = spec.train_mppi;
      req.length = 2;
      req.seed = 3;
      planner.rollout(req);  // warm-up
      req.length = steps;
      const auto t1 = Clock::now();
      runs.push_back(planner.rollout(req));
      return steps / std::chrono::duration<double>(Clock::now() - t1).count();
    };
    // A VM's speed can drift by tens of percent within seconds, so every quantity is measured `repeats` times,
    // interleaved (raw rate, each MPPI row, GEMM; again), and each ratio is taken within one repeat, where its two
    // measurements ran next to each other; the table gives the medians and, for the ratios, their range.
    std::vector<double> raw, gemm;
    for (int r = 0; r < repeats; ++r) {
      raw.push_back(raw_rate(r == 0 ? 1.5 : 0.75));
      for (auto& row : rows) mppi(row);
      gemm.push_back(gemm_rate());
      if (declared) {  // ABBA within the repeat, so that a drift in between hits both alike
        const double b1 = oracle(task, oracle_runs[0]), d1 = oracle(declared, oracle_runs[1]);
        const double d2 = oracle(declared, oracle_runs[1]), b2 = oracle(task, oracle_runs[0]);
        builtin_rate.push_back(2 / (1 / b1 + 1 / b2));
        declared_rate.push_back(2 / (1 / d1 + 1 / d2));
        reward_ns[0].push_back(per_call_ns(*task));
        reward_ns[1].push_back(per_call_ns(*declared));
      }
    }
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      const size_t n = v.size();
      return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
    };
    auto range = [](const std::vector<double>& v, double scale, const char* fmt) {
      if (v.size() < 2) return std::string();
      char b[64];
      std::snprintf(b, sizeof b, fmt, scale * *std::min_element(v.begin(), v.end()),
                    scale * *std::max_element(v.begin(), v.end()));
      return std::string(b);
    };

    std::ostringstream md;
    md << "# MPPI benchmark: " << spec.name << "\n\n"
       << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
       << "K=" << spec.train_mppi.samples << " H=" << spec.train_mppi.horizon << " frame_skip=" << spec.frame_skip
       << ", ensemble M=16 (d=" << task->feature_dim() << "), " << steps << " control steps; command: `hsbc_bench_mppi task="
       << spec.name << " steps=" << steps << " repeats=" << repeats << "`\n\n"
       << "raw mj_step rate (1 thread): " << static_cast<long long>(median(raw)) << " steps/s"
       << range(raw, 1.0, " (%.0f to %.0f over the repeats)") << "\n\n"
       << repeats << " repeat" << (repeats > 1 ? "s" : "")
       << ", interleaved; medians, and in brackets the range of each ratio over the repeats (a ratio compares two "
          "measurements of the same repeat)\n\n"
       << "| reward products | threads | control steps/s | sim steps/s per thread inside MPPI | % of raw | sim steps/s wall "
          "(all threads) | speed-up | reward GFLOP/s per thread | % of plain GEMM |\n|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& row : rows) {
      const Row& one = row.fused == rows[0].fused ? rows[0] : rows[2];  // the 1-thread row of the same products
      std::vector<double> iters, sim, wall, flops, of_raw, speedup, of_gemm;
      for (int r = 0; r < repeats; ++r) {
        const Sample& x = row.runs[r];
        iters.push_back(x.iters_per_s);
        sim.push_back(x.sim_rate_per_thread);
        wall.push_back(x.wall_rate);
        flops.push_back(x.flops_rate);
        of_raw.push_back(x.sim_rate_per_thread / raw[r]);
        speedup.push_back(x.iters_per_s / one.runs[r].iters_per_s);
        of_gemm.push_back(x.flops_rate / gemm[r]);
      }
      char buf[480];
      std::snprintf(buf, sizeof buf, "| %s | %d | %.2f | %.0f | %.0f %%%s | %.0f | %.2fx%s | %.1f | %.0f %%%s |\n",
                    row.fused ? "fused kernels" : "Eigen", row.threads, median(iters), median(sim), 100 * median(of_raw),
                    range(of_raw, 100, " (%.0f-%.0f)").c_str(), median(wall), median(speedup),
                    row.threads == 1 ? "" : range(speedup, 1, " (%.2f-%.2f)").c_str(), median(flops) / 1e9,
                    100 * median(of_gemm), range(of_gemm, 100, " (%.0f-%.0f)").c_str());
      md << buf;
    }
    char buf[240];
    std::snprintf(buf, sizeof buf, "\nplain Eigen float GEMM %dx%d by %dx%d (1 thread): %.1f GFLOP/s%s\n", h, h, h, cols,
                  median(gemm) / 1e9, range(gemm, 1e-9, " (%.1f to %.1f)").c_str());
    md << buf;
    if (declared) {
      std::vector<double> ratio;
      for (int r = 0; r < repeats; ++r) ratio.push_back(declared_rate[r] / builtin_rate[r]);
      bool same = true;
      for (int r = 0; r < repeats; ++r)
        same = same && oracle_runs[0][r].actions == oracle_runs[1][r].actions &&
               oracle_runs[0][r].true_reward == oracle_runs[1][r].true_reward;
      md << "\nMPPI on the ground-truth reward (the oracle's planning, training settings, 2 threads), the registered C++ "
            "function `"
         << spec.true_reward << "` against the same reward declared in YAML (config/rewards/builtin_declared.yaml):\n\n"
         << "(each repeat: C++, declared, declared, C++; rates are the harmonic means of the two runs)\n\n"
         << "| reward | control steps/s |\n|---|---|\n";
      std::snprintf(buf, sizeof buf, "| C++ (registered) | %.2f |\n| declared (muParser) | %.2f |\n", median(builtin_rate),
                    median(declared_rate));
      md << buf;
      std::snprintf(buf, sizeof buf, "\ndeclared / C++: %.1f %%%s; the same trajectories: %s\n", 100 * median(ratio),
                    range(ratio, 100, " (%.1f-%.1f over the repeats)").c_str(), same ? "yes, bit for bit" : "NO");
      md << buf;
      std::snprintf(buf, sizeof buf, "\nthe reward alone, per evaluation (1 thread, 1000 states): C++ %.0f ns, declared %.0f ns\n",
                    median(reward_ns[0]), median(reward_ns[1]));
      md << buf;
    }
    std::cout << md.str();
    std::ofstream(out) << md.str();
    std::cout << "wrote " << out << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_bench_mppi: error: " << e.what() << "\n";
    return 1;
  }
}
