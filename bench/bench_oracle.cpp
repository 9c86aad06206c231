// Oracle planner check: MPPI on the task's ground-truth reward from its start state. Prints the return and what
// the robot did (how far the root moved, the torso / head height over the rollout) and writes a markdown table.
//   hsbc_bench_oracle [task=walker] [steps=N] [samples=K] [horizon=H] [threads=2] [seed=1] [out=FILE]
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>

#include "bench_common.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/mppi.hpp"

int main(int argc, char** argv) {
  std::map<std::string, std::string> a{{"task", "walker"}, {"steps", ""}, {"samples", ""}, {"horizon", ""},
                                       {"threads", "2"}, {"seed", "1"}, {"out", ""}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_oracle [task=NAME] [steps=N] [samples=K] [horizon=H] [threads=N] [seed=S] [out=FILE]")) return 2;
  try {
    const auto spec = hsbc::load_task_file(hsbc::resolve_task(a["task"], hsbc::default_config_dir()));
    auto task = std::make_shared<const hsbc::Task>(spec);
    hsbc::RolloutRequest req;
    req.mppi = spec.eval_mppi;
    if (!a["samples"].empty()) req.mppi.samples = std::stoi(a["samples"]);
    if (!a["horizon"].empty()) req.mppi.horizon = std::stoi(a["horizon"]);
    req.length = a["steps"].empty() ? spec.eval_length : std::stoi(a["steps"]);
    req.seed = std::stoull(a["seed"]);
    hsbc::MppiPlanner planner(task, std::stoi(a["threads"]));
    const auto t0 = std::chrono::steady_clock::now();
    const hsbc::Trajectory t = planner.rollout(req);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    hsbc::RolloutRequest rnd = req;
    rnd.mode = hsbc::PolicyMode::kRandom;
    const double random_return = planner.rollout(rnd).true_return();

    // what the robot did: the first joint's first coordinate is root x for the walker (rootz, rootx order differs:
    // look the joints up by name when present)
    const mjModel* m = task->model();
    auto qpos_of = [&](const char* joint, int coord) {
      const int j = mj_name2id(m, mjOBJ_JOINT, joint);
      return j < 0 ? -1 : m->jnt_qposadr[j] + coord;
    };
    std::ostringstream what;
    const int T = t.length();
    if (int ix = qpos_of("rootx", 0); ix >= 0) {
      const double dx = t.qpos(ix, T - 1) - t.qpos(ix, 0);
      what << "root moved " << dx << " m forward in " << T * t.dt << " s (" << dx / (T * t.dt) << " m/s)";
    }
    if (int iz = qpos_of("root", 2); iz >= 0) {
      double zmax = 0, zlast = t.qpos(iz, T - 1);
      for (int i = 0; i < T; ++i) zmax = std::max(zmax, t.qpos(iz, i));
      what << "torso height: start " << t.qpos(iz, 0) << " m, max " << zmax << " m, end " << zlast << " m";
    }
    if (int ih = qpos_of("hinge", 0); ih >= 0) what << "final pole angle " << t.qpos(ih, T - 1) << " rad";
    std::ostringstream md;
    md << "# Oracle planner: " << spec.name << "\n\n"
       << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
       << "command: `hsbc_bench_oracle task=" << spec.name << " steps=" << req.length << " samples=" << req.mppi.samples
       << " horizon=" << req.mppi.horizon << " threads=" << a["threads"] << " seed=" << a["seed"] << "`\n\n"
       << "| task | K / H / sigma | steps | oracle return | random-policy return | what it did | wall |\n"
       << "|---|---|---|---|---|---|---|\n"
       << "| " << spec.name << " | " << req.mppi.samples << " / " << req.mppi.horizon << " / " << req.mppi.sigma << " | "
       << T << (t.unstable ? " (unstable)" : "") << " | " << t.true_return() << " | " << random_return << " | "
       << what.str() << " | " << wall << " s |\n";
    std::cout << md.str();
    const std::string out = a["out"].empty() ? "bench/results/oracle_" + spec.name + ".md" : a["out"];
    std::ofstream(out) << md.str();
    std::cout << "wrote " << out << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_bench_oracle: error: " << e.what() << "\n";
    return 1;
  }
}
