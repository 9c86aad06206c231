// Oracle planner check: planners on the task's ground-truth reward from its start state, compared in one run. For each
// planner: the return, the mj_steps its sample rollouts cost per control step, what the robot did (how far the root
// moved, the torso / head height) and the wall time; a markdown table.
//   hsbc_bench_oracle [task=walker] [steps=N] [planners=LIST] [samples=K] [horizon=H] [threads=2] [seed=1] [out=FILE]
// LIST: comma-separated planners, each `ref` (the task's eval_mppi) or `METHOD:K:H[:KNOTS[:SIGMA[:LAMBDA]]]` with
// METHOD mppi or spline (e.g. `ref,spline:32:30:3,mppi:32:30`); the first row is the reference of the fractions.
// samples= / horizon= change `ref` (the default list is `ref`).
// ensemble=FILE (a session's ensemble.txt): the planners plan on that learned reward instead, and the returns are
// the ground truth's, as a session's evaluation scores them; session_seed=S starts from session S's evaluation start
// state (the same rollout as its final evaluation for `ref`), e.g. to see whether a stronger planner gets more from
// a learned reward.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

#include "bench_common.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/evaluation.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/session.hpp"

namespace {
std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream is(s);
  while (std::getline(is, cur, sep))
    if (!cur.empty()) out.push_back(cur);
  return out;
}

hsbc::MppiSettings parse_planner(const std::string& item, const hsbc::MppiSettings& ref) {
  if (item == "ref") return ref;
  const auto f = split(item, ':');
  if (f.size() < 3) throw std::invalid_argument("planners: '" + item + "': expected METHOD:K:H[:KNOTS[:SIGMA[:LAMBDA]]]");
  hsbc::MppiSettings m = ref;
  m.method = f[0];
  m.samples = std::stoi(f[1]);
  m.horizon = std::stoi(f[2]);
  if (f.size() > 3) m.knots = std::stoi(f[3]);
  if (f.size() > 4) m.sigma = std::stod(f[4]);
  if (f.size() > 5) m.lambda = std::stod(f[5]);
  m.validate("planners '" + item + "'");
  return m;
}

std::string describe(const hsbc::MppiSettings& m) {
  std::ostringstream os;
  os << m.method << " K=" << m.samples << " H=" << m.horizon;
  if (m.method == "spline") os << " knots=" << m.knots;
  os << " sigma=" << m.sigma << " lambda=" << m.lambda;
  return os.str();
}
}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a{{"task", "walker"}, {"steps", ""}, {"samples", ""}, {"horizon", ""},
                                       {"planners", "ref"}, {"threads", "2"}, {"seed", "1"}, {"out", ""},
                                       {"ensemble", ""}, {"session_seed", ""}};
  if (!hsbc_bench::parse_args(argc, argv, a,
                              "hsbc_bench_oracle [task=NAME] [steps=N] [planners=ref,spline:K:H:KNOTS,...] [samples=K] "
                              "[horizon=H] [threads=N] [seed=S] [ensemble=FILE [session_seed=S]] [out=FILE]"))
    return 2;
  try {
    const auto spec = hsbc::load_task_file(hsbc::resolve_task(a["task"], hsbc::default_config_dir()));
    auto task = std::make_shared<const hsbc::Task>(spec);
    hsbc::MppiSettings ref = spec.eval_mppi;
    if (!a["samples"].empty()) ref.samples = std::stoi(a["samples"]);
    if (!a["horizon"].empty()) ref.horizon = std::stoi(a["horizon"]);
    std::vector<hsbc::MppiSettings> planners;
    for (const auto& item : split(a["planners"], ',')) planners.push_back(parse_planner(item, ref));
    if (planners.empty()) throw std::invalid_argument("planners: none given");
    const int length = a["steps"].empty() ? spec.eval_length : std::stoi(a["steps"]);
    std::unique_ptr<hsbc::RewardEnsemble> ens;
    if (!a["ensemble"].empty()) {
      std::ifstream is(a["ensemble"]);
      if (!is) throw std::runtime_error("ensemble: cannot open '" + a["ensemble"] + "'");
      ens = std::make_unique<hsbc::RewardEnsemble>(hsbc::RewardEnsemble::load(is));
      if (ens->input_dim() != task->feature_dim())
        throw std::invalid_argument("ensemble: '" + a["ensemble"] + "' takes " + std::to_string(ens->input_dim()) +
                                    " features, task " + spec.name + " has " + std::to_string(task->feature_dim()));
    }
    uint64_t seed = std::stoull(a["seed"]);
    if (!a["session_seed"].empty()) {  // the start state of that session's evaluation rollout
      hsbc::EvalSettings es;
      es.length = length;
      es.mppi = ref;
      seed = hsbc::evaluation_requests(nullptr, es, hsbc::Session::eval_seed(std::stoull(a["session_seed"])))[0].seed;
    }
    hsbc::MppiPlanner planner(task, std::stoi(a["threads"]));

    hsbc::RolloutRequest rnd;
    rnd.mode = hsbc::PolicyMode::kRandom;
    rnd.length = length;
    rnd.seed = seed;
    const double random_return = planner.rollout(rnd).true_return();

    // what the robot did: look the joints up by name when present
    const mjModel* m = task->model();
    auto qpos_of = [&](const char* joint, int coord) {
      const int j = mj_name2id(m, mjOBJ_JOINT, joint);
      return j < 0 ? -1 : m->jnt_qposadr[j] + coord;
    };
    auto what_it_did = [&](const hsbc::Trajectory& t) {
      std::ostringstream what;
      const int T = t.length();
      if (T == 0) return std::string("nothing (unstable at once)");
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
      return what.str();
    };

    std::ostringstream md;
    md << "# Oracle planners: " << spec.name << "\n\n"
       << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
       << "command: `hsbc_bench_oracle task=" << spec.name << " steps=" << length << " planners=" << a["planners"]
       << (a["samples"].empty() ? "" : " samples=" + a["samples"]) << (a["horizon"].empty() ? "" : " horizon=" + a["horizon"])
       << " threads=" << a["threads"] << " seed=" << a["seed"]
       << (ens ? " ensemble=" + a["ensemble"] : "") << (a["session_seed"].empty() ? "" : " session_seed=" + a["session_seed"])
       << "`\n\n"
       << "Every planner plans on " << (ens ? "the learned reward of " + a["ensemble"] + " (returns: ground truth)"
                                            : std::string("the ground-truth reward"))
       << " from the same start state (seed " << seed
       << "); mj_steps per control step are those of its sample rollouts; random-policy return " << random_return
       << ".\n\n"
       << "| planner | mj_steps per control step | of the first row's | steps | "
       << (ens ? "return (ground truth)" : "oracle return") << " | of the first row's | "
          "what it did | wall |\n|---|---|---|---|---|---|---|---|\n";
    double first_return = 0, first_steps = 0;
    for (size_t i = 0; i < planners.size(); ++i) {
      hsbc::RolloutRequest req;
      req.mppi = planners[i];
      req.length = length;
      req.seed = seed;
      req.ensemble = ens.get();
      planner.reset_counters();
      const auto t0 = std::chrono::steady_clock::now();
      const hsbc::Trajectory t = planner.rollout(req);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double per_step = static_cast<double>(planner.counters().sim_steps) / std::max(1, t.length());
      if (i == 0) first_return = t.true_return(), first_steps = per_step;
      char row[512];
      std::snprintf(row, sizeof row, "| %s | %.0f | 1/%.1f | %d%s | %.2f | %.3f | %s | %.1f s |\n", describe(planners[i]).c_str(),
                    per_step, first_steps / per_step, t.length(), t.unstable ? " (unstable)" : "", t.true_return(),
                    t.true_return() / first_return, what_it_did(t).c_str(), wall);
      md << row;
      std::cout << row << std::flush;
    }
    std::cout << "\n" << md.str();
    const std::string out = a["out"].empty() ? "bench/results/oracle_" + spec.name + ".md" : a["out"];
    std::ofstream(out) << md.str();
    std::cout << "wrote " << out << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_bench_oracle: error: " << e.what() << "\n";
    return 1;
  }
}
