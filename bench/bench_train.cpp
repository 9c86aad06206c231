// Training benchmark: HSBC training time per round at 10, 100 and 510 stored pairs (batches of 10 from
// random-policy cartpole segments, labelled by flips:2), with early stopping and with the reference's 500
// full-history steps.
//   hsbc_bench_train [task=cartpole] [threads=2] [full=1] [out=bench/results/train_<task>.md]
//   (patience=, max_active=, met=, check=, min_progress= override the trainer's settings)
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>

#include "bench_common.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/learner.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/query.hpp"
#include "hsbc_alignment/core/teacher.hpp"

int main(int argc, char** argv) {
  std::map<std::string, std::string> a{{"task", "cartpole"}, {"threads", "2"}, {"full", "1"}, {"out", ""},
                                       {"patience", ""}, {"max_active", ""}, {"met", ""}, {"check", ""}, {"min_progress", ""}, {"pairs", "10,100,510"}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_train [task=NAME] [threads=N] [full=0|1] [patience=P] [max_active=A] [met=0|1] [check=C] [min_progress=F] [pairs=10,100,510] [out=FILE]")) return 2;
  try {
    const auto spec = hsbc::load_task_file(hsbc::resolve_task(a["task"], hsbc::default_config_dir()));
    auto task = std::make_shared<const hsbc::Task>(spec);
    const int threads = std::stoi(a["threads"]);
    const bool full = a["full"] == "1";
    const std::string out = a["out"].empty() ? "bench/results/train_" + spec.name + ".md" : a["out"];
    auto pool = std::make_shared<hsbc::ThreadPool>(threads);
    hsbc::MppiPlanner planner(task, pool);
    // A pool of random-policy segment pairs, labelled by an oracle with exactly 2 flips per batch of 10.
    hsbc::QuerySettings qs;
    qs.segment_length = spec.segment_length;
    hsbc::QueryGenerator gen(qs);
    hsbc::RewardEnsemble probe(16, task->feature_dim(), 1);
    hsbc::Rng rng(5);
    std::vector<hsbc::Query> pool_q;
    for (int r = 0; pool_q.size() < 520; ++r) {
      hsbc::RolloutRequest req;
      req.mode = hsbc::PolicyMode::kRandom;
      req.length = spec.train_length;
      req.seed = 100 + r;
      auto t = std::make_shared<hsbc::Trajectory>(planner.rollout(req));
      for (auto& q : gen.add_trajectory(t, probe, rng)) pool_q.push_back(std::move(q));
    }
    hsbc::Teacher teacher("flips:2", 9);
    std::vector<hsbc::LabeledQuery> labels;
    for (size_t b = 0; b + 10 <= pool_q.size(); b += 10) {
      std::vector<hsbc::Query> batch(pool_q.begin() + b, pool_q.begin() + b + 10);
      const auto ans = teacher.answer(batch);
      for (int i = 0; i < 10; ++i) {
        hsbc::LabeledQuery l;
        l.query = batch[i];
        l.query.id = static_cast<int64_t>(b + i);
        l.answer = ans[i];
        labels.push_back(l);
      }
    }
    std::ostringstream md;
    md << "# Training benchmark: " << spec.name << "\n\n"
       << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
       << "HSBC M=16, gamma=0.2, batches of 10 labelled by flips:2, " << threads
       << " threads; the ensemble is trained round by round up to the measured round, whose update (training, "
          "filter, densify) is timed; the reference starts from the same state. command: `hsbc_bench_train task="
       << spec.name << " threads=" << threads << " full=" << (full ? 1 : 0)
       << (a["patience"].empty() ? "" : " patience=" + a["patience"])
       << (a["max_active"].empty() ? "" : " max_active=" + a["max_active"])
       << (a["met"].empty() ? "" : " met=" + a["met"]) << (a["check"].empty() ? "" : " check=" + a["check"])
       << (a["min_progress"].empty() ? "" : " min_progress=" + a["min_progress"])
       << "`\n\n"
       << "| stored pairs | early-stopping trainer: s/round | Adam steps (all members) | reference 500 full steps: "
          "s/round | survivors (early / reference) | distinct states / stored states |\n|---|---|---|---|---|---|\n";
    std::vector<int> sizes;
    for (std::stringstream ss(a["pairs"]); ss.good();) {
      std::string item;
      std::getline(ss, item, ',');
      sizes.push_back(std::stoi(item));
    }
    for (int pairs : sizes) {
      hsbc::HsbcSettings hs;
      hs.beta = spec.beta;
      if (!a["patience"].empty()) hs.patience = std::stoi(a["patience"]);
      if (!a["max_active"].empty()) hs.max_active_batches = std::stoi(a["max_active"]);
      if (!a["met"].empty()) hs.train_met_batches = a["met"] == "1";
      if (!a["check"].empty()) hs.check_every = std::stoi(a["check"]);
      if (!a["min_progress"].empty()) hs.min_progress = std::stod(a["min_progress"]);
      hsbc::HsbcLearner fast(task->feature_dim(), hs, 11, pool);
      const int batches = pairs / 10;
      for (int b = 0; b < batches - 1; ++b) {
        fast.add_batch(std::vector<hsbc::LabeledQuery>(labels.begin() + b * 10, labels.begin() + b * 10 + 10));
        fast.update(b);
      }
      hsbc::HsbcLearner ref = fast;  // same state before the measured round
      const std::vector<hsbc::LabeledQuery> last(labels.begin() + (batches - 1) * 10, labels.begin() + batches * 10);
      fast.add_batch(last);
      const auto t0 = std::chrono::steady_clock::now();
      const auto us = fast.update(batches - 1);
      const double t_fast = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::string t_ref = "-", surv_ref = "-";
      if (full) {
        ref.mutable_settings().early_stop = false;
        ref.add_batch(last);
        const auto t1 = std::chrono::steady_clock::now();
        const auto ur = ref.update(batches - 1);
        char b[32];
        std::snprintf(b, sizeof b, "%.2f", std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count());
        t_ref = b;
        surv_ref = std::to_string(ur.survivors);
      }
      char row[256];
      std::snprintf(row, sizeof row, "| %d | %.3f | %d | %s | %d / %s | %d / %d |\n", pairs, t_fast, us.steps_run,
                    t_ref.c_str(), us.survivors, surv_ref.c_str(), static_cast<int>(fast.states().cols()),
                    pairs * 2 * spec.segment_length);
      md << row;
      std::cout << row << std::flush;
    }
    md << "\nBoth trainers evaluate each distinct stored state once per pass (segments of the same trajectories "
          "overlap); the last column gives how many there are.\n";
    std::cout << md.str();
    std::ofstream(out) << md.str();
    std::cout << "wrote " << out << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_bench_train: error: " << e.what() << "\n";
    return 1;
  }
}
