#pragma once
// A complete learning session, ROS-free: rollouts -> disagreement queries -> teacher -> batch cut / BT update ->
// evaluation. One seed makes the whole session reproducible, whatever the thread count.
#include <chrono>
#include <functional>
#include <map>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/core/evaluation.hpp"
#include "hsbc_alignment/core/learner.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/query.hpp"
#include "hsbc_alignment/core/rollout_provider.hpp"
#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/core/teacher.hpp"

namespace hsbc {

struct SessionConfig {
  TaskSpec task;
  std::string method = "hsbc";        // a registered learner (learner.hpp; `hsbc_session --learners` lists them)
  /// The session's own synthetic teacher (teacher.hpp), which needs the task's ground-truth reward; "none": every
  /// answer comes from outside (people, a teacher node, a replayed dataset) through give_answer / replay_round.
  std::string teacher = "flips:2";
  double gamma = kDefaultGamma;       // HSBC's cut: V >= floor((1 - gamma) N)
  /// gamma: auto. HSBC cuts by a held-out estimate of the share of false labels instead (gamma_auto.md); gamma is
  /// then unused.
  bool gamma_auto = false;
  uint64_t seed = 1;
  int rounds = 51;
  int threads = 2;
  std::string output_dir;             // empty: no files written
  int members = kDefaultMembers;      // M
  int batch_size = 10;                // N
  int buffer_size = 20;
  int max_rollouts_per_round = 12;    // then the most-disagreed pairs fill the batch (counted as fallback)
  int parallel_rollouts = 1;          // rollouts requested at once (a wave); every trajectory of a wave is used,
                                      // and rollouts stop after the wave that brings N candidates. With P planners
                                      // a wave of P plans in about the time of one rollout. 1: the reference.
  int buffer_resample = 40;           // extra pairs drawn among buffered trajectories after each rollout while
                                      // short of candidates (0: the reference's new-vs-buffer pairs only)
  bool new_pairs_first = false;       // ask the passing new-vs-buffer pairs first and fill the batch with the
                                      // passing buffer-vs-buffer ones (false: all passing pairs shuffled together)
  int eval_every = 0;                 // evaluate every k rounds (0: only after the last round)
  int eval_rollouts = 1;
  bool eval_oracle = true;            // also plan on the ground truth (when the task has one) for fraction_of_oracle
  bool eval_clip = true;              // the session tools render the final evaluation rollout into
                                      // <output_dir>/evaluation.gif (the core only keeps the rollout)
  double noise_start = 0.2, noise_decay = 0.002, noise_floor = 0.02;
  /// Learners' own settings as text, by section (a learner's name) and key, e.g. learner_params["hsbc"]["max_steps"]
  /// = "50" (YAML: `hsbc: {max_steps: 50}`; override: hsbc.max_steps=50). Keys not given keep the learner's
  /// defaults (or the task's, task.learner_defaults); only the method's section is used, every one given is
  /// validated.
  std::map<std::string, std::map<std::string, std::string>> learner_params;
  /// A learner's settings as given: the task's learner_defaults for it, overridden key by key by learner_params.
  std::map<std::string, std::string> params_for(const std::string& section) const;
  /// params_for(method): what the session's learner is made with (and what checkpoints compare).
  std::map<std::string, std::string> method_params() const { return params_for(method); }
  /// What the learner gets from the session (input_dim 0 and no pool: the session fills them in).
  LearnerContext learner_context() const;
  void validate() const;              // throws std::invalid_argument naming the field
};

struct RoundRecord {
  int round = 0;
  bool random_policy = false;
  int rollouts = 0, unstable_rollouts = 0, dropped_samples = 0;
  int candidates = 0, fallback = 0;   // pairs above eta / pairs taken below it to fill the batch
  int asked = 0, answered = 0, skipped = 0, equal = 0;
  int false_labels = 0;               // answers against the ground truth (-1: the task has none)
  int total_labels = 0;
  int survivors = 0;
  bool densified = false;
  int train_steps = 0;
  double loss = 0, mean_disagreement = 0, label_agreement = 0;
  double t_rollout = 0, t_query = 0, t_train = 0, t_eval = 0, t_round = 0, eta_seconds = 0;
  double eval_return = std::numeric_limits<double>::quiet_NaN();   // ground truth; NaN when not evaluated or none
  double eval_pearson = std::numeric_limits<double>::quiet_NaN();
  double eval_learned_reward = std::numeric_limits<double>::quiet_NaN();  // the same rollout's return, learned reward
  double gamma = std::numeric_limits<double>::quiet_NaN();           // HSBC: the gamma in force this round
  double noise_estimate = std::numeric_limits<double>::quiet_NaN();  // gamma auto: estimated share of false labels
  double noise_upper = std::numeric_limits<double>::quiet_NaN();     // gamma auto: its upper bound
};

struct SessionSummary {
  int rounds = 0, labels = 0;
  bool ground_truth = true;           // false: the task has no ground-truth reward; its figures below are NaN
  double learned_return = 0, learned_std = 0, pearson = 0;  // ground-truth return of the learned reward's policy
  double learned_reward_return = 0;   // the same evaluation rollout's return under the learned reward
  double label_agreement = 0;         // the final ensemble's agreement with every non-tie label
  std::vector<std::string> answerers; // who gave the labels, in order of their first answer
  double oracle_return = std::numeric_limits<double>::quiet_NaN();
  double fraction_of_oracle = std::numeric_limits<double>::quiet_NaN();
  double wall_seconds = 0;
  int final_survivors = 0;
  double final_gamma = std::numeric_limits<double>::quiet_NaN();  // HSBC: the gamma in force after the last round
};

struct SessionCheckpoint;  // checkpoint.hpp

/// What decides a session's results, as JSON object members: "build": checkpoint_build(), "settings": {"KEY":
/// "VALUE", ...} from checkpoint_settings(), and "evaluation_settings": ["KEY", ...], those of its keys that only
/// the final evaluation reads (is_evaluation_setting: a resume may change them). summary.json carries them, and
/// `hsbc_session --print-settings` prints them for a command line without running it, so that a table can tell a
/// finished session of other settings.
std::string settings_json(const SessionConfig& c, const Task& task);

class Session {
 public:
  explicit Session(const SessionConfig& cfg);
  /// Runs the next round with the session's own teacher; returns its record (also appended to rounds.csv when
  /// output_dir is set). The same as begin_round, then next_queries / give_answer until batch_complete, end_round.
  RoundRecord run_round();

  /// A round in stages, for answerers outside the process (a person, a teacher node): begin_round plans the
  /// rollouts and ranks the candidate pairs; next_queries hands out (with ids) as many as the batch still needs
  /// beyond those answered or outstanding; give_answer takes the answer to an outstanding query (SKIP: another is
  /// asked instead) and returns false, with the reason, for an id that is not outstanding; end_round cuts the
  /// batch (in query-id order, whatever order the answers came in), trains, filters and evaluates.
  void begin_round();
  std::vector<Query> next_queries();
  bool give_answer(int64_t id, Answer a, const std::string& answerer, std::string* why = nullptr);
  bool batch_complete() const;   // N answered, or no candidate left and nothing outstanding
  bool in_round() const { return in_round_; }
  /// Labels of the open round's batch so far (answered, SKIP not counted) and the SKIP answers it got (0, 0 between
  /// rounds).
  int batch_answered() const { return in_round_ ? static_cast<int>(cur_.batch.size()) : 0; }
  int batch_skipped() const { return in_round_ ? cur_.rec.skipped : 0; }
  std::vector<int64_t> outstanding_ids() const;
  const Query* outstanding_query(int64_t id) const;
  RoundRecord end_round();
  /// Learns from an already answered batch instead of planning and asking (replaying a recorded dataset, e.g. of
  /// human labels): the batch is cut, trained on, filtered and evaluated like a round's. SKIP answers are dropped.
  RoundRecord replay_round(const std::vector<LabeledQuery>& batch);
  /// Runs all remaining rounds and the final evaluation; on_round is called after each round.
  SessionSummary run(const std::function<void(const RoundRecord&)>& on_round = {});
  /// The final evaluation (learned and, if configured, oracle return) and the summary files; run() ends with it.
  SessionSummary finish();
  EvalResult evaluate_learned();
  EvalResult evaluate_oracle();  // cached after the first call
  /// The last evaluation (after finish(): the final one), with its rollouts, e.g. to render them.
  const EvalResult& last_evaluation() const { return last_eval_; }
  const PreferenceLearner& learner() const { return *learner_; }
  PreferenceLearner& learner() { return *learner_; }
  const Task& task() const { return *task_; }
  std::shared_ptr<const Task> shared_task() const { return task_; }
  MppiPlanner& planner() { return *planner_; }
  /// Where rollouts are planned (training and evaluation); nullptr: the session's own planner. The provider must
  /// plan on this session's task (results are the same whichever provider plans, see rollout_provider.hpp).
  void set_rollout_provider(std::shared_ptr<RolloutProvider> provider);
  const SessionConfig& config() const { return cfg_; }
  int rounds_done() const { return round_; }
  /// The seed of the session's own teacher: an outside teacher seeded so answers the same as run_round's.
  static uint64_t teacher_seed(const SessionConfig& c) { return teacher_seed(c.seed); }
  static uint64_t teacher_seed(uint64_t session_seed);
  /// The seed of a session's evaluations (learned and oracle: the same start states), for evaluation_requests().
  static uint64_t eval_seed(uint64_t session_seed) { return mix_seed(session_seed, 0x4556); }
  /// Creates a directory and its parents (std::runtime_error naming it when that fails).
  static void make_output_dir(const std::string& path);
  static std::string csv_header();
  static std::string csv_row(const RoundRecord& r);

  /// Continues the session in cfg.output_dir from its checkpoint (checkpoint.hpp), written after every round: no
  /// round is run again, and the session goes on as if never interrupted, bit for bit (rounds.csv and labels.csv
  /// are rewritten from the checkpoint, so they end as an uninterrupted session's). Without a checkpoint it starts
  /// at round 0. A checkpoint of another format version, build or settings (all but threads, output_dir and the
  /// evaluation's), or a truncated or corrupted one is refused with a CheckpointError naming the reason, before any
  /// file is changed. rounds > 0 sets the session's length anew, whatever cfg.rounds and the checkpoint's say (no
  /// round depends on how many follow it): more than done go on as a session started with them would have (its
  /// rounds.csv but an eval_every evaluation on the old or the new last round), as many as done end it where it is
  /// (finish() evaluates it), fewer are refused. A session that had ended and goes on, or is evaluated again with other
  /// evaluation settings, moves the files of that end (summary.json, ensemble.txt, evaluation.gif,
  /// learning_curve.png) to ended_roundR/. note (if given) says what
  /// was done, for the log.
  static std::unique_ptr<Session> resume(const SessionConfig& cfg, std::string* note = nullptr, int rounds = 0);
  /// Whether dir holds a session (a checkpoint, or a rounds.csv): a fresh one there is refused.
  static bool holds_session(const std::string& dir);
  static std::string checkpoint_path(const std::string& dir) { return dir + "/checkpoint.bin"; }
  /// Whether dir holds a checkpoint (a session that has completed a round).
  static bool has_checkpoint(const std::string& dir);
  /// The state between two rounds, as a checkpoint holds it (throws std::logic_error while a round is open).
  SessionCheckpoint checkpoint() const;

 private:
  void write_outputs(const SessionSummary& s);
  void restore(const SessionCheckpoint& c);
  static std::string labels_csv_header();
  static std::string labels_csv_row(const LabeledQuery& l);
  EvalSettings eval_settings() const;
  /// summary.json's "evaluation": the planner, length and oracle setting the final evaluation runs with
  std::string evaluation_json() const;
  uint64_t eval_seed() const { return eval_seed(cfg_.seed); }
  SessionConfig cfg_;
  std::shared_ptr<const Task> task_;
  std::shared_ptr<ThreadPool> pool_;
  std::unique_ptr<MppiPlanner> planner_;
  std::shared_ptr<RolloutProvider> provider_;
  std::unique_ptr<PreferenceLearner> learner_;
  std::unique_ptr<QueryGenerator> qgen_;
  std::unique_ptr<Teacher> teacher_;
  struct OpenRound {
    RoundRecord rec;
    std::vector<Query> candidates;
    size_t next = 0;
    std::map<int64_t, Query> outstanding;
    std::vector<LabeledQuery> batch;
    double dsum = 0, t_query = 0;
    std::chrono::steady_clock::time_point t_start;
  };
  Rng rng_;
  bool in_round_ = false;
  OpenRound cur_;
  int round_ = 0;
  long long rollout_counter_ = 0;
  int64_t next_query_id_ = 0;
  double elapsed_ = 0;
  bool have_oracle_ = false;
  EvalResult oracle_;
  EvalResult last_eval_;
  std::ofstream csv_, labels_csv_;
  std::vector<RoundRecord> records_;  // every round's, for checkpoints
};

}  // namespace hsbc
