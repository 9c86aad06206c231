// Training benchmark: HSBC training time per round at 10, 100 and 510 stored pairs, with early stopping and with
// the reference's 500 full-history steps from the same ensemble state.
//   history=session (default): the session of config= (default config/session.yaml: cartpole, gamma 0.3, flips:2)
//     runs round by round; the measured round's update is the one the session times (t_train in rounds.csv).
//   history=random: batches of 10 random-policy segment pairs labelled by flips:2, gamma 0.2 (the first version
//     of this benchmark; its pairs come from far fewer distinct states than a session's).
//   hsbc_bench_train [history=session|random] [config=FILE] [seed=1] [gamma=G] [task=cartpole] [threads=2]
//                    [full=1] [out=bench/results/train_<task>.md]
//   (patience=, check=, min_progress= override the trainer's settings; history=session also
//   takes variant=check:6,patience:20,... : a second trainer timed from the same ensemble on the same batch)
//   history=session save=DIR also writes, for every measured round, DIR/pairs_<P>/: the labels up to that round
//     (preferences.log, the dataset format), the ensemble before its update (ensemble_before.txt) and state.txt
//     (config, seed, gamma, round, task if given). history=saved from=DIR/pairs_<P> then times that one update
//     again in seconds, with any trainer arguments or variant=, without replaying the session (same members);
//     eigen=1 also times it with Eigen's products in place of the fused reward kernels (the same steps and members).
#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>

#include "bench_common.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/query.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/core/teacher.hpp"

namespace {

std::vector<int> parse_sizes(const std::string& list) {
  std::vector<int> sizes;
  for (std::stringstream ss(list); ss.good();) {
    std::string item;
    std::getline(ss, item, ',');
    sizes.push_back(std::stoi(item));
  }
  return sizes;
}

const char* const kTrainerKeys[] = {"patience", "check", "min_progress"};

// The trainer arguments given on the command line, as they are spelled there (" patience=20 check=6").
std::string trainer_overrides(std::map<std::string, std::string>& a) {
  std::string s;
  for (const char* k : kTrainerKeys)
    if (!a[k].empty()) s += std::string(" ") + k + "=" + a[k];
  return s;
}

// The same arguments as a variant list ("patience:20,check:6"), for apply_variant().
std::string trainer_list(std::map<std::string, std::string>& a) {
  std::string s;
  for (const char* k : kTrainerKeys)
    if (!a[k].empty()) s += std::string(s.empty() ? "" : ",") + k + ":" + a[k];
  return s;
}

// key:value,...: the active-set trainer's settings under the benchmark's short names (patience, check = check_every,
// min_progress, max_steps, margin = stop_margin, live_logit). The one place the benchmark's trainer arguments are
// applied: the command line's patience= ... (through trainer_list()) and variant= (applied to a copy of the learner
// before each measured update, timed on the same batch: a same-state comparison).
std::vector<std::pair<std::string, std::string>> variant_params(const std::string& list) {
  static const std::map<std::string, std::string> keys{{"patience", "patience"},   {"check", "check_every"},
                                                       {"min_progress", "min_progress"}, {"max_steps", "max_steps"},
                                                       {"margin", "stop_margin"},  {"live_logit", "live_logit"}};
  std::vector<std::pair<std::string, std::string>> out;
  for (std::stringstream ss(list); ss.good();) {
    std::string item;
    std::getline(ss, item, ',');
    if (item.empty()) continue;
    const auto c = item.find(':');
    if (c == std::string::npos) throw std::invalid_argument("variant: '" + item + "' is not key:value");
    const auto k = keys.find(item.substr(0, c));
    if (k == keys.end())
      throw std::invalid_argument("variant: unknown trainer key '" + item.substr(0, c) +
                                  "' (patience, check, min_progress, max_steps, margin, live_logit)");
    out.emplace_back(k->second, item.substr(c + 1));
  }
  return out;
}
void apply_variant(const std::string& list, hsbc::HsbcSettings& hs) {
  hsbc::LearnerParams p("hsbc");
  hs.bind(p);
  for (const auto& kv : variant_params(list)) p.set(kv.first, kv.second);
  hs.validate();
}
void apply_variant(const std::string& list, hsbc::SessionConfig& cfg) {
  for (const auto& kv : variant_params(list)) cfg.learner_params["hsbc"][kv.first] = kv.second;
  cfg.validate();
}

// One measured update (training, filter, densify), timed as the session times it.
struct TimedUpdate {
  double seconds;
  hsbc::UpdateStats stats;
};
TimedUpdate timed_update(hsbc::HsbcLearner& l, int round) {
  const auto t0 = std::chrono::steady_clock::now();
  const hsbc::UpdateStats u = l.update(round);
  return {std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), u};
}
std::string two_decimals(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", x);
  return b;
}

// Writes the state a measured update starts from: every label so far (grouped by the round that asked it), the
// ensemble before the update, and what is needed to build the same learner.
void save_state(const std::string& dir, const hsbc::SessionConfig& cfg, const std::string& config, const std::string& task,
                int round, const std::vector<hsbc::LabeledQuery>& labels, const hsbc::RewardEnsemble& before) {
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir + "/preferences.log");
    f << "hsbc_preferences 1\n";
    for (const auto& l : labels) {
      hsbc::PendingQuery q;
      q.query = l.query;
      q.group = l.query.round;
      f << hsbc::format_query_record(q) << '\n' << hsbc::format_answer_record(l.query.id, l.answer, l.answerer, 0.0) << '\n';
    }
    if (!f) throw std::runtime_error(dir + "/preferences.log: cannot write");
  }
  std::ofstream e(dir + "/ensemble_before.txt");
  before.save(e);
  std::ofstream st(dir + "/state.txt");
  char g[32];
  std::snprintf(g, sizeof g, "%.17g", cfg.gamma);
  st << "config " << config << "\nseed " << cfg.seed << "\ngamma " << g << "\nround " << round << "\n";
  if (!task.empty()) st << "task " << task << "\n";  // as given on the command line (else the config's)
  if (!e || !st) throw std::runtime_error(dir + ": cannot write the state files");
}

// history=saved: one update from a state written by save=, timed again.
int saved_history(std::map<std::string, std::string>& a) {
  const std::string dir = a["from"];
  if (dir.empty()) throw std::invalid_argument("from: history=saved needs from=DIR (a pairs_<P> folder written by save=)");
  std::map<std::string, std::string> st;
  {
    std::ifstream f(dir + "/state.txt");
    if (!f) throw std::runtime_error(dir + "/state.txt: cannot read (write it with history=session save=DIR)");
    for (std::string line; std::getline(f, line);) {  // "key value", the value to the end of the line
      const auto sp = line.find(' ');
      if (sp != std::string::npos) st[line.substr(0, sp)] = line.substr(sp + 1);
    }
  }
  for (const char* k : {"config", "seed", "gamma", "round"})
    if (st[k].empty()) throw std::runtime_error(dir + "/state.txt: no '" + k + "' line");
  std::vector<std::string> ov{"seed=" + st["seed"], "gamma=" + st["gamma"], "threads=" + a["threads"], "output_dir="};
  if (!st["task"].empty()) ov.push_back("task=" + st["task"]);
  hsbc::SessionConfig cfg = hsbc::load_session(st["config"], ov, hsbc::default_config_dir());
  const auto from_config = hsbc::learner_settings("hsbc", cfg.learner_params["hsbc"]);
  hsbc::HsbcSettings h = dynamic_cast<const hsbc::HsbcSettings&>(*from_config).in(cfg.learner_context());
  apply_variant(trainer_list(a), h);
  hsbc::HsbcSettings probe = h;
  apply_variant(a["variant"], probe);  // a bad variant= is refused before anything is timed
  const int round = std::stoi(st["round"]);
  const hsbc::DatasetContents data = hsbc::read_dataset(dir + "/preferences.log");
  std::map<int64_t, int64_t> group;
  for (const auto& q : data.queries) group[q.query.id] = q.group;
  std::map<int64_t, std::vector<hsbc::LabeledQuery>> batches;  // by the round that asked them
  for (const auto& l : data.answers) batches[group.at(l.query.id)].push_back(l);
  if (batches.empty() || batches.rbegin()->first != round)
    throw std::runtime_error(dir + "/preferences.log: its last batch is not round " + st["round"] + "'s");
  std::ifstream ef(dir + "/ensemble_before.txt");
  hsbc::RewardEnsemble before = hsbc::RewardEnsemble::load(ef);
  const auto task = std::make_shared<const hsbc::Task>(cfg.task);
  if (before.members() != h.members || before.input_dim() != task->feature_dim())
    throw std::runtime_error(dir + "/ensemble_before.txt: its members or input size do not match the config's");
  auto pool = std::make_shared<hsbc::ThreadPool>(cfg.threads);
  hsbc::HsbcLearner learner(task->feature_dim(), h, cfg.seed, pool);
  for (auto it = batches.begin(); std::next(it) != batches.end(); ++it) learner.add_batch(it->second);
  learner.mutable_ensemble() = before;
  learner.add_batch(batches.rbegin()->second);
  // Copies of the learner before its update, made only for the trainers asked for (a learner holds every label).
  std::optional<hsbc::HsbcLearner> alt, ref, eig;
  if (!a["variant"].empty()) alt.emplace(learner);
  if (a["full"] == "1") ref.emplace(learner);
  if (a["eigen"] == "1") {
    if (!learner.ensemble().uses_kernels())
      throw std::invalid_argument("eigen: this build has no fused reward kernels to compare with (Eigen only already)");
    eig.emplace(learner);
    eig->mutable_ensemble().set_use_kernels(false);
  }
  auto timed = [&](hsbc::HsbcLearner& l, const char* name) {
    const TimedUpdate u = timed_update(l, round);
    std::printf("| %s | %zu | %.3f | %d | %d |\n", name, l.labels().size(), u.seconds, u.stats.steps_run,
                u.stats.survivors);
  };
  std::printf("state %s (round %d, %d distinct states), %d threads%s\n\n| trainer | stored pairs | s/round | Adam steps "
              "(all members) | survivors |\n|---|---|---|---|---|\n",
              dir.c_str(), round, static_cast<int>(learner.states().cols()), cfg.threads, trainer_overrides(a).c_str());
  timed(learner, "early stopping");
  if (eig) timed(*eig, "early stopping, Eigen's products only");
  if (alt) {
    apply_variant(a["variant"], alt->mutable_settings());
    timed(*alt, ("variant " + a["variant"]).c_str());
  }
  if (ref) {
    ref->mutable_settings().trainer = "reference";
    timed(*ref, "reference, 500 full steps");
  }
  return 0;
}

// The measured rounds inside a real session: the history (trajectories from MPPI on the learned reward, the
// disagreement queries, the teacher's labels) is the one a user's session has.
int session_history(std::map<std::string, std::string>& a) {
  const std::string config = a["config"].empty() ? hsbc::default_config_dir() + "/session.yaml" : a["config"];
  std::vector<int> sizes = parse_sizes(a["pairs"]);
  std::sort(sizes.begin(), sizes.end());
  std::vector<std::string> ov{"seed=" + a["seed"], "threads=" + a["threads"], "output_dir=", "eval_every=0"};
  if (!a["task"].empty()) ov.push_back("task=" + a["task"]);
  if (!a["gamma"].empty()) ov.push_back("gamma=" + a["gamma"]);
  hsbc::SessionConfig probe = hsbc::load_session(config, ov, hsbc::default_config_dir());
  if (probe.method != "hsbc") throw std::invalid_argument("config: method must be hsbc for this benchmark");
  for (int p : sizes)
    if (p < probe.batch_size || p % probe.batch_size != 0)
      throw std::invalid_argument("pairs: " + std::to_string(p) + " is not a positive multiple of batch_size " +
                                  std::to_string(probe.batch_size));
  ov.push_back("rounds=" + std::to_string(std::max(probe.rounds, sizes.back() / probe.batch_size)));
  hsbc::SessionConfig cfg = hsbc::load_session(config, ov, hsbc::default_config_dir());
  apply_variant(trainer_list(a), cfg);
  hsbc::HsbcSettings probe_variant;
  apply_variant(a["variant"], probe_variant);  // a bad variant= is refused before the session runs
  const bool full = a["full"] == "1";
  const std::string out = a["out"].empty() ? "bench/results/train_" + cfg.task.name + ".md" : a["out"];
  hsbc::Session session(cfg);
  std::ostringstream md;
  md << "# Training benchmark: " << cfg.task.name << "\n\n"
     << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
     << "Inside a session: " << (a["config"].empty() ? std::string("config/session.yaml") : config) << " (method hsbc, teacher " << cfg.teacher << ", gamma " << cfg.gamma
     << ", M=" << cfg.members << ", N=" << cfg.batch_size << ", seed " << cfg.seed << "), " << cfg.threads
     << " threads. The session runs round by round; the measured round's update (training, filter, densify) is "
        "timed as the session times it (t_train in rounds.csv); the reference (500 full-history steps per member) "
        "starts from the ensemble the session had before that update. command: `hsbc_bench_train history=session"
     << (a["config"].empty() ? "" : " config=" + a["config"]) << " seed=" << a["seed"]
     << (a["gamma"].empty() ? "" : " gamma=" + a["gamma"]) << " task=" << cfg.task.name << " threads=" << cfg.threads
     << " full=" << (full ? 1 : 0) << trainer_overrides(a) << (a["variant"].empty() ? "" : " variant=" + a["variant"])
     << "`\n\n"
     << "| stored pairs | early-stopping trainer: s/round | Adam steps (all members) | reference 500 full steps: "
        "s/round | survivors (early / reference) | distinct states / stored states |\n|---|---|---|---|---|---|\n";
  std::cout << md.str() << std::flush;
  std::string variant_rows;
  for (int pairs : sizes) {
    const int round = pairs / cfg.batch_size - 1;  // the round whose batch brings the store to `pairs`
    while (session.rounds_done() < round) session.run_round();
    const auto* before = dynamic_cast<const hsbc::HsbcLearner*>(&session.learner());
    if (!before) throw std::logic_error("the session's learner is not HSBC");
    std::optional<hsbc::HsbcLearner> ref, alt;  // copies only for the trainers asked for
    if (full) ref.emplace(*before);
    if (!a["variant"].empty()) alt.emplace(*before);
    const size_t labels_before = before->labels().size();
    const hsbc::RewardEnsemble ensemble_before = before->ensemble();
    const hsbc::RoundRecord rec = session.run_round();
    const auto& now = dynamic_cast<const hsbc::HsbcLearner&>(session.learner());
    const auto& labels = now.labels();
    const std::vector<hsbc::LabeledQuery> batch(labels.begin() + static_cast<std::ptrdiff_t>(labels_before), labels.end());
    if (!a["save"].empty())
      save_state(a["save"] + "/pairs_" + std::to_string(rec.total_labels), cfg, config, a["task"], round, labels,
                 ensemble_before);
    std::string t_ref = "-", surv_ref = "-";
    if (ref) {
      ref->mutable_settings().trainer = "reference";
      ref->add_batch(batch);
      const TimedUpdate ur = timed_update(*ref, round);
      t_ref = two_decimals(ur.seconds);
      surv_ref = std::to_string(ur.stats.survivors);
    }
    if (alt) {
      apply_variant(a["variant"], alt->mutable_settings());
      alt->add_batch(batch);
      const TimedUpdate uv = timed_update(*alt, round);
      char vr[160];
      std::snprintf(vr, sizeof vr, "| %d | %.3f | %d | %d |\n", rec.total_labels, uv.seconds, uv.stats.steps_run,
                    uv.stats.survivors);
      variant_rows += vr;
      std::cout << "variant " << a["variant"] << ": " << vr << std::flush;
    }
    char row[256];
    std::snprintf(row, sizeof row, "| %d | %.3f | %d | %s | %d / %s | %d / %d |\n", rec.total_labels, rec.t_train,
                  rec.train_steps, t_ref.c_str(), rec.survivors, surv_ref.c_str(), static_cast<int>(now.states().cols()),
                  rec.total_labels * 2 * cfg.task.segment_length);
    md << row;
    std::cout << row << std::flush;
  }
  md << "\nBoth trainers evaluate each distinct stored state once per pass (segments of the same trajectories "
        "overlap); the last column gives how many there are. One session's history: a trainer change alters the "
        "history up to the measured round, so compare trainers on several seeds, or on whole sessions.\n";
  if (!variant_rows.empty())
    md << "\nFrom the same ensemble and batch, the trainer with `" << a["variant"]
       << "`:\n\n| stored pairs | s/round | Adam steps (all members) | survivors |\n|---|---|---|---|\n" << variant_rows;
  std::ofstream(out) << md.str();
  std::cout << "wrote " << out << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a{{"task", ""}, {"threads", "2"}, {"full", "1"}, {"out", ""},
                                       {"patience", ""}, {"check", ""}, {"min_progress", ""}, {"pairs", "10,100,510"},
                                       {"history", "session"}, {"config", ""}, {"seed", "1"}, {"gamma", ""}, {"variant", ""},
                                       {"save", ""}, {"from", ""}, {"eigen", "0"}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_train [history=session|random|saved] [config=FILE] [seed=S] [gamma=G] [task=NAME] [threads=N] [full=0|1] [patience=P] [check=C] [min_progress=F] [pairs=10,100,510] [variant=key:value,...] [save=DIR] [from=DIR] [eigen=0|1] [out=FILE]")) return 2;
  if (a["history"] != "session" && a["history"] != "random" && a["history"] != "saved") {
    std::cerr << "hsbc_bench_train: history must be session, random or saved, not '" << a["history"] << "'\n";
    return 2;
  }
  try {
    if (a["history"] == "session") return session_history(a);
    if (a["history"] == "saved") return saved_history(a);
    if (a["task"].empty()) a["task"] = "cartpole";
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
       << "Random-policy history: HSBC M=16, gamma=" << (a["gamma"].empty() ? "0.2" : a["gamma"])
       << ", batches of 10 random-policy segment pairs labelled by flips:2, " << threads
       << " threads; the ensemble is trained round by round up to the measured round, whose update (training, "
          "filter, densify) is timed; the reference starts from the same state. command: `hsbc_bench_train history=random"
       << (a["gamma"].empty() ? "" : " gamma=" + a["gamma"]) << " task="
       << spec.name << " threads=" << threads << " full=" << (full ? 1 : 0)
       << trainer_overrides(a) << "`\n\n"
       << "| stored pairs | early-stopping trainer: s/round | Adam steps (all members) | reference 500 full steps: "
          "s/round | survivors (early / reference) | distinct states / stored states |\n|---|---|---|---|---|---|\n";
    const std::vector<int> sizes = parse_sizes(a["pairs"]);
    for (int pairs : sizes) {
      hsbc::HsbcSettings hs;
      hs.beta = spec.beta;
      if (!a["gamma"].empty()) hs.gamma = std::stod(a["gamma"]);
      apply_variant(trainer_list(a), hs);
      hsbc::HsbcLearner fast(task->feature_dim(), hs, 11, pool);
      const int batches = pairs / 10;
      for (int b = 0; b < batches - 1; ++b) {
        fast.add_batch(std::vector<hsbc::LabeledQuery>(labels.begin() + b * 10, labels.begin() + b * 10 + 10));
        fast.update(b);
      }
      std::optional<hsbc::HsbcLearner> ref;  // same state before the measured round, only when asked for
      if (full) ref.emplace(fast);
      const std::vector<hsbc::LabeledQuery> last(labels.begin() + (batches - 1) * 10, labels.begin() + batches * 10);
      fast.add_batch(last);
      const TimedUpdate us = timed_update(fast, batches - 1);
      std::string t_ref = "-", surv_ref = "-";
      if (ref) {
        ref->mutable_settings().trainer = "reference";
        ref->add_batch(last);
        const TimedUpdate ur = timed_update(*ref, batches - 1);
        t_ref = two_decimals(ur.seconds);
        surv_ref = std::to_string(ur.stats.survivors);
      }
      char row[256];
      std::snprintf(row, sizeof row, "| %d | %.3f | %d | %s | %d / %s | %d / %d |\n", pairs, us.seconds,
                    us.stats.steps_run, t_ref.c_str(), us.stats.survivors, surv_ref.c_str(), static_cast<int>(fast.states().cols()),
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
