// hsbc_session: a complete learning session without ROS.
//   hsbc_session [--config FILE] [key=value ...] [resume=true [resume_rounds=N]] [stop_after=K]
//   hsbc_session --learners      every learner (method) with its settings keys, defaults and what they do
//   hsbc_session --print-settings [--config FILE] [key=value ...]
//                                what decides the results of that session (its build and every setting, as summary.json
//                                records them), as JSON, without running it
// Keys as in config/session.yaml (task, method, teacher, gamma, seed, rounds, threads, output_dir, ...).
// resume=true continues the session in output_dir from its checkpoint (or starts it when there is none); without
// it, an output_dir that already holds a session is refused. resume_rounds=N gives the resumed session N rounds in
// all (more than done: it goes on; as many: it ends there, evaluated). stop_after=K stops after round K without the
// final evaluation, as if killed there (for tests and benchmarks of resume).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/render/offscreen_renderer.hpp"

namespace {
void usage() {
  std::cerr << "usage: hsbc_session [--config FILE] [key=value ...] [resume=true [resume_rounds=N]] [stop_after=K]\n"
               "       hsbc_session --learners    (the methods, each with its settings: METHOD.KEY=VALUE)\n"
               "       hsbc_session --print-settings [--config FILE] [key=value ...]   (the settings, as JSON; runs nothing)\n"
               "  e.g. hsbc_session --config config/session.yaml task=cartpole method=hsbc teacher=flips:2 gamma=0.2 \\\n"
               "       seed=1 rounds=51 threads=2 output_dir=sessions/run1\n"
               "  gamma=auto: HSBC cuts by its own estimate of the share of false labels (src/core/learners/gamma_auto.md)\n"
               "  teachers (B-Pref's, on segment returns): oracle | stoc:BETA | myopic:GAMMA, then +mistake:EPS +flips:E\n"
               "  +equal:EPS +skip:EPS (relative to the mean return seen); stoc_mean, equal_abs, skip_abs: on mean rewards\n";
}
// KEY=N with N a round count >= least; false (the error printed) otherwise
bool round_count(const std::string& arg, long least, long* out) {
  const size_t eq = arg.find('=');
  const char* text = arg.c_str() + eq + 1;
  char* end = nullptr;
  *out = std::strtol(text, &end, 10);
  if (*end == '\0' && end != text && *out >= least && *out <= 1000000) return true;
  std::cerr << "hsbc_session: " << arg.substr(0, eq) << " must be a round count >= " << least << ", not '" << text
            << "'\n";
  return false;
}
std::string fmt_time(double s) {
  char b[32];
  if (s >= 60)
    std::snprintf(b, sizeof b, "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  else
    std::snprintf(b, sizeof b, "%.1fs", s);
  return b;
}
}  // namespace

int main(int argc, char** argv) {
  const auto t_start = std::chrono::steady_clock::now();
  std::string config;
  bool resume = false, print_settings = false;
  long stop_after = -1, resume_rounds = 0;
  std::vector<std::string> overrides;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      usage();
      return 0;
    } else if (a == "--learners") {
      std::cout << hsbc::describe_learners();
      return 0;
    } else if (a == "--print-settings") {
      print_settings = true;
    } else if (a == "--config") {
      if (i + 1 >= argc) {
        std::cerr << "hsbc_session: --config needs a file\n";
        return 2;
      }
      config = argv[++i];
    } else if (a == "resume=true" || a == "resume=false" || a == "--resume") {
      resume = a != "resume=false";
    } else if (a.rfind("stop_after=", 0) == 0) {
      if (!round_count(a, 0, &stop_after)) return 2;
    } else if (a.rfind("resume_rounds=", 0) == 0) {
      if (!round_count(a, 1, &resume_rounds)) return 2;
    } else if (a.find('=') != std::string::npos) {
      overrides.push_back(a);
    } else {
      std::cerr << "hsbc_session: unexpected argument '" << a << "'\n";
      usage();
      return 2;
    }
  }
  try {
    const hsbc::SessionConfig cfg = hsbc::load_session(config, overrides, hsbc::default_config_dir());
    if (print_settings) {
      const hsbc::Task task(cfg.task);
      std::cout << "{" << hsbc::settings_json(cfg, task) << "}\n";
      return 0;
    }
    if (cfg.teacher == "none")
      throw std::invalid_argument("teacher: 'none' leaves the answers to people, and hsbc_session asks its own teacher; "
                                  "run the ROS session instead (roslaunch hsbc_alignment learn.launch teacher:=none) "
                                  "and answer through /preference_server/answer, label_queries.py or rviz");
    if (resume_rounds > 0 && !resume)
      throw std::invalid_argument("resume_rounds: sets a resumed session's length; give resume=true too (a new "
                                  "session takes rounds=N)");
    std::unique_ptr<hsbc::Session> owned;
    if (resume) {
      std::string note;
      owned = hsbc::Session::resume(cfg, &note, static_cast<int>(resume_rounds));
      std::printf("hsbc_session: %s in %.3fs\n", note.c_str(),
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
    } else {
      if (!cfg.output_dir.empty() && hsbc::Session::holds_session(cfg.output_dir))
        throw std::invalid_argument("output_dir '" + cfg.output_dir +
                                    "' already holds a session; resume it (resume=true) or choose another directory");
      owned = std::make_unique<hsbc::Session>(cfg);
    }
    hsbc::Session& session = *owned;
    const int rounds = session.config().rounds;  // resume_rounds' when it set them
    char gamma[32];
    std::snprintf(gamma, sizeof gamma, "%.3g", cfg.gamma);
    std::printf("hsbc_session: task=%s method=%s teacher=%s gamma=%s seed=%llu rounds=%d threads=%d M=%d N=%d%s%s\n",
                cfg.task.name.c_str(), cfg.method.c_str(), cfg.teacher.c_str(), cfg.gamma_auto ? "auto" : gamma,
                static_cast<unsigned long long>(cfg.seed), rounds, cfg.threads, cfg.members, cfg.batch_size,
                cfg.task.source_file.empty() ? "" : " task file ", cfg.task.source_file.c_str());
    std::fflush(stdout);
    auto on_round = [&](const hsbc::RoundRecord& r) {
      char est[96] = "";
      if (std::isfinite(r.noise_estimate))
        std::snprintf(est, sizeof est, " gamma %.2f (false-label share %.3f, bound %.3f)", r.gamma, r.noise_estimate,
                      r.noise_upper);
      std::printf("round %3d/%d %s queries %2d (total %4d, skipped %d, false %s) survivors %2d/%d%s disagree %.2f "
                  "agree %.3f | rollouts %d (%.1fs) query %.2fs train %.2fs (%d steps)%s | eta %s\n",
                  r.round + 1, rounds, r.random_policy ? "rand" : "mppi", r.answered, r.total_labels, r.skipped,
                  r.false_labels >= 0 ? std::to_string(r.false_labels).c_str() : "-", r.survivors, cfg.members, est, r.mean_disagreement, r.label_agreement, r.rollouts,
                  r.t_rollout, r.t_query, r.t_train, r.train_steps,
                  std::isfinite(r.eval_return) ? (" eval " + std::to_string(r.eval_return)).c_str() : "",
                  fmt_time(r.eta_seconds).c_str());
      std::fflush(stdout);
    };
    const int last = stop_after >= 0 ? static_cast<int>(std::min<long>(stop_after, rounds)) : rounds;
    while (session.rounds_done() < last) on_round(session.run_round());
    if (session.rounds_done() < rounds) {
      std::printf("stopped after round %d (stop_after); continue with resume=true\n", session.rounds_done());
      return 0;
    }
    const auto summary = session.finish();
    if (summary.ground_truth)
      std::printf("final: learned return %.1f, oracle %.1f, fraction %.3f, pearson %.3f, survivors %d, labels %d, wall %s\n",
                  summary.learned_return, summary.oracle_return, summary.fraction_of_oracle, summary.pearson,
                  summary.final_survivors, summary.labels, fmt_time(summary.wall_seconds).c_str());
    else
      std::printf("final: return under the learned reward %.2f (no ground truth: no oracle, no pearson), label agreement "
                  "%.3f, survivors %d, labels %d, wall %s\n",
                  summary.learned_reward_return, summary.label_agreement, summary.final_survivors, summary.labels,
                  fmt_time(summary.wall_seconds).c_str());
    if (!cfg.output_dir.empty()) {
      std::string files = "rounds.csv,labels.csv,summary.json,ensemble.txt";
      const auto& rollouts = session.last_evaluation().rollouts;
      if (cfg.eval_clip && !rollouts.empty()) {
        std::string why;
        if (hsbc::write_evaluation_clip(session.shared_task(), rollouts.front(), cfg.output_dir + "/evaluation.gif", &why))
          files += ",evaluation.gif";
        else
          std::fprintf(stderr, "hsbc_session: no evaluation clip: %s\n", why.c_str());
      }
      std::string why;
      if (hsbc::write_learning_curve(cfg.output_dir, &why))
        files += ",learning_curve.png";
      else
        std::fprintf(stderr, "hsbc_session: no learning_curve.png: %s\n", why.c_str());
      std::printf("wrote %s/{%s}\n", cfg.output_dir.c_str(), files.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_session: error: " << e.what() << "\n";
    return 1;
  }
}
