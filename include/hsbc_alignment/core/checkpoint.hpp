#pragma once
// Exact checkpoints of a Session, and what resuming and replaying take from a preference dataset.
//
// After every round a session with an output_dir writes <output_dir>/checkpoint.bin (Session::end_round): the
// whole state between two rounds, so that Session::resume continues the same session bit for bit without
// re-running a round. The file is written to checkpoint.bin.tmp, fsync'ed and renamed over checkpoint.bin (the
// one it replaces is kept as checkpoint.prev.bin, a hard link), so checkpoint.bin is always a complete checkpoint.
//
// Format (version kCheckpointVersion), native little-endian, every float and double bit for bit:
//   header  "HSBCCKPT", u32 version, u32 0, u64 body length, u64 FNV-1a 64 of the header's first 24 bytes and
//           the body (a changed byte anywhere is always detected)
//   body    the build line (checkpoint_build()), the settings (checkpoint_settings(): key = value), then the state:
//           round, rollout counter, next query id, elapsed seconds, the session's and the teacher's random
//           streams (and the returns of the segments the teacher saw), the ensemble's parameters, every label (both segments in full) in the order the learner took
//           them, the query generator's trajectory buffer (newest first), every round's record, the oracle
//           evaluation if done, the learner's own state (PreferenceLearner::save_state; empty for BT and for HSBC
//           with a number for gamma).
// The learner's training state (HSBC's packed batches and table of distinct states) is rebuilt from the labels; the
// random streams of HSBC and BT are derived from (seed, round), so they keep nothing else between rounds.
// Version 2: learners as plug-ins (their settings under their own names, e.g. hsbc.trainer; the learner's state).
// Version 3: gamma auto (every round's gamma in force and noise estimate; HSBC's probes as the learner's state).
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/session.hpp"

namespace hsbc {

constexpr uint32_t kCheckpointVersion = 3;

/// A checkpoint refused, with the reason: not a checkpoint, another format version, another build, other
/// settings (naming each), truncated, corrupted (checksum), malformed.
struct CheckpointError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

using Settings = std::vector<std::pair<std::string, std::string>>;

/// Everything a session is between two rounds.
struct SessionCheckpoint {
  std::string build;
  Settings settings;
  int round = 0;
  long long rollout_counter = 0;
  int64_t next_query_id = 0;
  double elapsed = 0;
  Rng::State rng{}, teacher_rng{};
  double teacher_seen_sum = 0;                             // Teacher::seen_return_sum / seen_segments
  int64_t teacher_seen = 0;
  int members = 0, input_dim = 0, hidden = 0, num_params = 0;
  std::vector<float> params;                               // members x num_params
  int batches = 0;
  std::vector<LabeledQuery> labels;                        // as the learner holds them
  std::vector<std::shared_ptr<const Trajectory>> buffer;   // newest first
  std::vector<RoundRecord> records;
  bool have_oracle = false;
  EvalResult oracle;
  std::string learner_state;                               // PreferenceLearner::save_state()
};

/// What decides the bits of a session besides its settings: compiler, SIMD instruction sets, Eigen and MuJoCo
/// versions, byte order. A checkpoint of another build is refused.
std::string checkpoint_build();
/// The settings a checkpoint must share with the session resuming it: every SessionConfig field but threads
/// (results never depend on it) and output_dir; the task's as its fingerprint (compiled model, frame skip, start
/// states, features, true reward) plus its episode, planner and learner settings (the camera is left out).
Settings checkpoint_settings(const SessionConfig& c, const Task& task);
/// The settings of the evaluation alone (task.eval_mppi.*, task.eval_length, eval_rollouts, eval_oracle): the
/// evaluation never feeds back into learning, so they may differ on resume (a finished session resumed with other
/// ones is evaluated again with them).
bool is_evaluation_setting(const std::string& key);
/// The session settings a resume may change: the evaluation's, and those a checkpoint does not hold because they
/// never change what is learnt (threads, output_dir, eval_clip). Keys as in checkpoint_settings and session.yaml.
bool resume_may_change(const std::string& key);
/// Throws CheckpointError naming every setting that differs (and the build, if it differs), evaluation settings
/// aside, and `rounds` too when rounds_may_differ (a resume that sets the session's length anew); returns the
/// evaluation settings that differ ("key: was -> now; ..."), empty when none does.
std::string check_compatible(const SessionCheckpoint& c, const Settings& now, const std::string& build_now,
                             bool rounds_may_differ = false);

std::string encode_checkpoint(const SessionCheckpoint& c);
/// Throws CheckpointError for anything but a complete, intact checkpoint of this format version.
SessionCheckpoint decode_checkpoint(const char* bytes, size_t size);
/// Writes bytes to path so that a crash leaves the old file or the new one, never a part: path.tmp, fsync, rename,
/// fsync of the directory. std::runtime_error naming the file on failure.
void write_file_atomically(const std::string& path, const std::string& bytes);
/// write_file_atomically, the previous file kept as <path minus .bin>.prev.bin.
void write_checkpoint_file(const std::string& path, const std::string& bytes);
/// decode_checkpoint of the file; the CheckpointError names the path. The file is never changed.
SessionCheckpoint read_checkpoint_file(const std::string& path);

/// The answers of a preference dataset, for resuming a session that asks through it (the learner node): the open
/// round (or every round, without a checkpoint) is planned again, asks the same queries with the same ids, and
/// takes their recorded answers instead of asking again.
class RecordedAnswers {
 public:
  RecordedAnswers() = default;
  explicit RecordedAnswers(const DatasetContents& c);
  /// The dataset at path; empty when there is no such file.
  static RecordedAnswers read(const std::string& path);
  /// Gives s the recorded answers to qs (its next_queries()); returns the queries still to ask: those never
  /// recorded, or recorded and then expired. One recorded but neither answered nor expired is still pending at
  /// the server: its answer will come, it is not asked again. Throws std::runtime_error for a query that is not
  /// the recorded one (other settings or build).
  std::vector<Query> give(Session& s, std::vector<Query> qs);
  size_t queries() const { return rec_.size(); }
  size_t answered() const { return answered_; }

 private:
  struct Recorded {
    bool answered = false;
    Answer answer = Answer::kFirst;
    std::string answerer;
    Query query;
  };
  std::map<int64_t, Recorded> rec_;
  size_t answered_ = 0;
};

/// Replay: a dataset's answers grouped by the round their queries were asked in (rounds in order, each batch in
/// query-id order), for Session::replay_round.
std::vector<std::pair<int, std::vector<LabeledQuery>>> recorded_rounds(const DatasetContents& c);

}  // namespace hsbc
