#include "hsbc_alignment/core/checkpoint.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

#include "hsbc_alignment/core/fnv.hpp"
#include "hsbc_alignment/core/rollout_provider.hpp"

namespace hsbc {

namespace {
constexpr char kMagic[8] = {'H', 'S', 'B', 'C', 'C', 'K', 'P', 'T'};
constexpr size_t kHeader = 32;  // magic, version, 0, body length, checksum

[[noreturn]] void refuse(const std::string& why) { throw CheckpointError(why); }

uint64_t checksum(const char* file, size_t size) {  // header bytes [0, 24) and the body
  Fnv f;
  f.bytes(file, 24);
  f.bytes(file + kHeader, size - kHeader);
  return f.h;
}

template <class T>
T get(const char* b, size_t at) {
  T v;
  std::memcpy(&v, b + at, sizeof v);
  return v;
}

// One visit() per structure, used by both the writer and the reader, so that the two can never disagree.
struct Writer {
  static constexpr bool kReading = false;
  std::string out;
  template <class T>
  std::enable_if_t<std::is_arithmetic<T>::value> operator()(const T& v) {
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void operator()(const Answer& a) { (*this)(static_cast<int32_t>(a)); }
  void operator()(const std::string& s) {
    (*this)(static_cast<uint64_t>(s.size()));
    out.append(s);
  }
  template <class T>
  void operator()(const std::vector<T>& v) {
    (*this)(static_cast<uint64_t>(v.size()));
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  template <class T>
  void operator()(const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& m) {
    (*this)(static_cast<int64_t>(m.rows()));
    (*this)(static_cast<int64_t>(m.cols()));
    out.append(reinterpret_cast<const char*>(m.data()), static_cast<size_t>(m.size()) * sizeof(T));
  }
  size_t count(size_t n) {
    (*this)(static_cast<uint64_t>(n));
    return n;
  }
};

struct Reader {
  static constexpr bool kReading = true;
  const char* b;
  size_t size, at;
  void need(size_t n) {
    if (n > size - at) refuse("malformed: the body ends inside a value at byte " + std::to_string(at));
  }
  template <class T>
  std::enable_if_t<std::is_arithmetic<T>::value> operator()(T& v) {
    need(sizeof v);
    v = get<T>(b, at);
    at += sizeof v;
  }
  void operator()(bool& v) {
    uint8_t c = 0;
    (*this)(c);
    if (c > 1) refuse("malformed: a flag is " + std::to_string(c));
    v = c == 1;
  }
  void operator()(Answer& a) {
    int32_t v = 0;
    (*this)(v);
    if (v < 0 || v > 3) refuse("malformed: answer code " + std::to_string(v));
    a = static_cast<Answer>(v);
  }
  size_t count(size_t /*unused*/, size_t elem = 1) {
    uint64_t n = 0;
    (*this)(n);
    if (n > (size - at) / elem) refuse("malformed: a count of " + std::to_string(n) + " at byte " + std::to_string(at));
    return static_cast<size_t>(n);
  }
  // n bytes (already checked to be there) into dst; an empty vector's or matrix's data() may be null, which memcpy
  // must not be given even for 0 bytes
  void take(void* dst, size_t n) {
    if (n > 0) std::memcpy(dst, b + at, n);
    at += n;
  }
  void operator()(std::string& s) {
    const size_t n = count(0);
    s.assign(b + at, n);
    at += n;
  }
  template <class T>
  void operator()(std::vector<T>& v) {
    const size_t n = count(0, sizeof(T));
    v.resize(n);
    take(v.data(), n * sizeof(T));
  }
  template <class T>
  void operator()(Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& m) {
    int64_t r = 0, c = 0;
    (*this)(r);
    (*this)(c);
    if (r < 0 || c < 0 || (r > 0 && static_cast<uint64_t>(c) > (size - at) / sizeof(T) / static_cast<uint64_t>(r)))
      refuse("malformed: a " + std::to_string(r) + " x " + std::to_string(c) + " matrix at byte " + std::to_string(at));
    m.resize(r, c);
    take(m.data(), static_cast<size_t>(m.size()) * sizeof(T));
  }
};

// the writer visits const objects through the same functions
template <class T>
T& mut(const T& v) {
  return const_cast<T&>(v);
}
template <class IO, class Vec, class Fn>
void seq(IO& io, Vec& v, Fn&& fn) {
  const size_t n = io.count(v.size());
  if (IO::kReading) v.resize(n);
  for (auto& e : v) fn(e);
}

template <class IO>
void visit(IO& io, Rng::State& s) {
  for (auto& w : s.s) io(w);
  io(s.has_spare);
  io(s.spare);
}
template <class IO>
void visit(IO& io, Segment& s) {
  io(s.features), io(s.true_reward), io(s.qpos), io(s.qvel), io(s.traj_seed), io(s.start);
}
template <class IO>
void visit(IO& io, LabeledQuery& l) {
  Query& q = l.query;
  io(q.id), io(q.round), io(q.disagreement), visit(io, q.first), visit(io, q.second), io(q.buffer_pair);
  io(l.answer), io(l.answerer), io(l.batch);
}
template <class IO>
void visit(IO& io, Trajectory& t) {
  io(t.task), io(t.seed), io(t.dt), io(t.features), io(t.true_reward), io(t.qpos), io(t.qvel), io(t.actions);
  io(t.dropped_samples), io(t.unstable);
}
template <class IO>
void visit(IO& io, RoundRecord& r) {
  io(r.round), io(r.random_policy), io(r.rollouts), io(r.unstable_rollouts), io(r.dropped_samples), io(r.candidates);
  io(r.fallback), io(r.asked), io(r.answered), io(r.skipped), io(r.equal), io(r.false_labels), io(r.total_labels);
  io(r.survivors), io(r.densified), io(r.train_steps), io(r.loss), io(r.mean_disagreement), io(r.label_agreement);
  io(r.t_rollout), io(r.t_query), io(r.t_train), io(r.t_eval), io(r.t_round), io(r.eta_seconds), io(r.eval_return);
  io(r.eval_pearson), io(r.eval_learned_reward), io(r.gamma), io(r.noise_estimate), io(r.noise_upper);
}
template <class IO>
void visit(IO& io, EvalResult& e) {
  io(e.returns), io(e.pearson), io(e.mean_return), io(e.std_return), io(e.mean_pearson), io(e.seconds);
  io(e.learned_reward_returns), io(e.mean_learned_reward_return);  // (the rollouts themselves are not kept)
}
template <class IO>
void visit(IO& io, SessionCheckpoint& c) {
  io(c.build);
  seq(io, c.settings, [&](std::pair<std::string, std::string>& kv) { io(kv.first), io(kv.second); });
  io(c.round), io(c.rollout_counter), io(c.next_query_id), io(c.elapsed);
  visit(io, c.rng), visit(io, c.teacher_rng), io(c.teacher_seen_sum), io(c.teacher_seen);
  io(c.members), io(c.input_dim), io(c.hidden), io(c.num_params), io(c.params), io(c.batches);
  seq(io, c.labels, [&](LabeledQuery& l) { visit(io, l); });
  seq(io, c.buffer, [&](std::shared_ptr<const Trajectory>& t) {
    if (IO::kReading) {
      auto fresh = std::make_shared<Trajectory>();
      visit(io, *fresh);
      t = std::move(fresh);
    } else {
      visit(io, mut(*t));
    }
  });
  seq(io, c.records, [&](RoundRecord& r) { visit(io, r); });
  io(c.have_oracle);
  visit(io, c.oracle);
  io(c.learner_state);
}

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

void fsync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}
}  // namespace

std::string checkpoint_build() {
  std::ostringstream os;
  const uint32_t one = 1;
  unsigned char first = 0;
  std::memcpy(&first, &one, 1);
  os << "compiler " << __VERSION__ << "; simd " << Eigen::SimdInstructionSetsInUse()
#ifdef __FMA__
     << "; fma"
#endif
     << "; eigen " << EIGEN_WORLD_VERSION << '.' << EIGEN_MAJOR_VERSION << '.' << EIGEN_MINOR_VERSION << "; mujoco "
     << mj_version() << "; " << (first ? "little" : "big") << "-endian";
  return os.str();
}

Settings checkpoint_settings(const SessionConfig& c, const Task& task) {
  Settings s;
  auto add = [&](const std::string& k, const std::string& v) { s.emplace_back(k, v); };
  auto mppi = [&](const std::string& k, const MppiSettings& m) {
    add(k + ".samples", std::to_string(m.samples)), add(k + ".horizon", std::to_string(m.horizon));
    add(k + ".sigma", g17(m.sigma)), add(k + ".lambda", g17(m.lambda));
    add(k + ".samples_per_chunk", std::to_string(m.samples_per_chunk));
    add(k + ".method", m.method), add(k + ".knots", std::to_string(m.knots));
  };
  const TaskSpec& t = c.task;
  add("task", t.name), add("task.fingerprint", task_fingerprint(task));
  add("task.train_length", std::to_string(t.train_length)), add("task.eval_length", std::to_string(t.eval_length));
  add("task.segment_length", std::to_string(t.segment_length));
  mppi("task.train_mppi", t.train_mppi), mppi("task.eval_mppi", t.eval_mppi);
  add("task.beta", g17(t.beta)), add("task.bt_temperature", g17(t.bt_temperature)), add("task.eta", g17(t.eta));
  add("task.random_rounds", std::to_string(t.random_rounds));
  add("task.segment_pairs_per_traj", std::to_string(t.segment_pairs_per_traj));
  add("method", c.method), add("teacher", c.teacher), add("gamma", c.gamma_auto ? "auto" : g17(c.gamma)), add("seed", std::to_string(c.seed));
  add("rounds", std::to_string(c.rounds)), add("members", std::to_string(c.members));
  add("batch_size", std::to_string(c.batch_size)), add("buffer_size", std::to_string(c.buffer_size));
  add("max_rollouts_per_round", std::to_string(c.max_rollouts_per_round));
  add("parallel_rollouts", std::to_string(c.parallel_rollouts));
  add("buffer_resample", std::to_string(c.buffer_resample)), add("new_pairs_first", std::to_string(c.new_pairs_first));
  add("eval_every", std::to_string(c.eval_every)), add("eval_rollouts", std::to_string(c.eval_rollouts));
  add("eval_oracle", std::to_string(c.eval_oracle));
  add("noise_start", g17(c.noise_start)), add("noise_decay", g17(c.noise_decay)), add("noise_floor", g17(c.noise_floor));
  // the method's own settings, every key (members, gamma and the task's fields are above)
  for (const auto& kv : learner_param_values(c.method, c.method_params())) add(kv.first, kv.second);
  return s;
}

bool is_evaluation_setting(const std::string& key) {
  return key.rfind("task.eval_mppi.", 0) == 0 || key == "task.eval_length" || key == "eval_rollouts" ||
         key == "eval_oracle";
}

bool resume_may_change(const std::string& key) {
  return key == "threads" || key == "output_dir" || key == "eval_clip" || is_evaluation_setting(key);
}

std::string check_compatible(const SessionCheckpoint& c, const Settings& now, const std::string& build_now,
                             bool rounds_may_differ) {
  std::string diff, eval_diff;
  bool other_keys = false;  // a setting one side has and the other lacks: another version of the code wrote it
  auto find = [](const Settings& s, const std::string& k) -> const std::string* {
    for (const auto& kv : s)
      if (kv.first == k) return &kv.second;
    return nullptr;
  };
  for (const auto& kv : now) {
    const std::string* was = find(c.settings, kv.first);
    if (!was)
      diff += "; " + kv.first + ": not in the checkpoint, " + kv.second + " now", other_keys = true;
    else if (kv.first == "rounds" && rounds_may_differ)
      continue;  // the session's length is set anew (Session::resume's rounds)
    else if (*was != kv.second && is_evaluation_setting(kv.first))
      eval_diff += "; " + kv.first + ": " + *was + " -> " + kv.second;
    else if (*was != kv.second)
      diff += "; " + kv.first + ": " + *was + " in the checkpoint, " + kv.second + " now" +
              (kv.first == "rounds" ? ": resume_rounds=N sets a session's length anew" : "");
  }
  for (const auto& kv : c.settings)
    if (!find(now, kv.first))
      diff += "; " + kv.first + ": " + kv.second + " in the checkpoint, unknown now", other_keys = true;
  if (!diff.empty())
    refuse("a checkpoint of other settings (" + diff.substr(2) + ")" +
           (other_keys ? ": settings that only one of them knows, so another version of hsbc_alignment wrote it; "
                         "resume it with the build that started the session"
                       : ""));
  if (c.build != build_now) refuse("a checkpoint of another build (" + c.build + "; this build: " + build_now + ")");
  return eval_diff.empty() ? eval_diff : eval_diff.substr(2);
}

std::string encode_checkpoint(const SessionCheckpoint& c) {
  Writer w;
  w.out.assign(kHeader, '\0');
  visit(w, mut(c));
  std::string& f = w.out;
  std::memcpy(&f[0], kMagic, 8);
  const uint32_t version = kCheckpointVersion, zero = 0;
  const uint64_t body = f.size() - kHeader;
  std::memcpy(&f[8], &version, 4);
  std::memcpy(&f[12], &zero, 4);
  std::memcpy(&f[16], &body, 8);
  const uint64_t sum = checksum(f.data(), f.size());
  std::memcpy(&f[24], &sum, 8);
  return f;
}

SessionCheckpoint decode_checkpoint(const char* f, size_t size) {
  if (size < sizeof kMagic || std::memcmp(f, kMagic, sizeof kMagic) != 0)
    refuse(size < sizeof kMagic ? "truncated: " + std::to_string(size) + " bytes, shorter than the header"
                                : "not a checkpoint (no HSBCCKPT magic)");
  if (size < kHeader) refuse("truncated: " + std::to_string(size) + " bytes, shorter than the header");
  const uint32_t version = get<uint32_t>(f, 8);
  if (version != kCheckpointVersion)
    refuse("format version " + std::to_string(version) + "; this build reads version " + std::to_string(kCheckpointVersion));
  const uint64_t body = get<uint64_t>(f, 16);
  if (body != size - kHeader)
    refuse((body > size - kHeader ? "truncated: " : "trailing bytes: ") + std::to_string(size) +
           " bytes, the header says " + std::to_string(body + kHeader));
  if (get<uint64_t>(f, 24) != checksum(f, size) || get<uint32_t>(f, 12) != 0) refuse("corrupted: the checksum does not match");
  SessionCheckpoint c;
  Reader r{f, size, kHeader};
  visit(r, c);
  if (r.at != size) refuse("malformed: " + std::to_string(size - r.at) + " bytes after the state");
  if (c.params.size() != static_cast<size_t>(c.members) * static_cast<size_t>(std::max(0, c.num_params)))
    refuse("malformed: " + std::to_string(c.params.size()) + " parameters for " + std::to_string(c.members) + " members");
  return c;
}

namespace {
// write_file_atomically; keep_previous (unless empty) names a hard link to the file replaced
void replace_file(const std::string& path, const std::string& bytes, const std::string& keep_previous) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot create '" + tmp + "': " + std::strerror(errno));
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      throw std::runtime_error("cannot write '" + tmp + "': " + why);
    }
    done += static_cast<size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  const int sync_errno = errno;
  if (::close(fd) != 0 || !synced)
    throw std::runtime_error("cannot sync '" + tmp + "': " + std::strerror(synced ? errno : sync_errno));
  if (!keep_previous.empty()) {  // the one replaced: a hard link, so that path is never missing
    ::unlink(keep_previous.c_str());
    (void)::link(path.c_str(), keep_previous.c_str());  // none yet, or a file system without hard links: none kept
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error("cannot rename '" + tmp + "' to '" + path + "': " + std::strerror(errno));
  const size_t slash = path.find_last_of('/');
  fsync_path(slash == std::string::npos ? "." : path.substr(0, slash + 1), O_RDONLY | O_DIRECTORY);
}
}  // namespace

void write_file_atomically(const std::string& path, const std::string& bytes) { replace_file(path, bytes, ""); }

void write_checkpoint_file(const std::string& path, const std::string& bytes) {
  const std::string stem = path.size() > 4 && path.compare(path.size() - 4, 4, ".bin") == 0 ? path.substr(0, path.size() - 4) : path;
  try {
    replace_file(path, bytes, stem + ".prev.bin");
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(std::string("checkpoint: ") + e.what());
  }
}

SessionCheckpoint read_checkpoint_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckpointError("checkpoint '" + path + "': cannot open it");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  try {
    return decode_checkpoint(bytes.data(), bytes.size());
  } catch (const CheckpointError& e) {
    throw CheckpointError("checkpoint '" + path + "' refused: " + e.what());
  }
}

// ---------------------------------------------------------------- the session's side

SessionCheckpoint Session::checkpoint() const {
  if (in_round_) throw std::logic_error("checkpoint: round " + std::to_string(round_) + " is open");
  SessionCheckpoint c;
  c.build = checkpoint_build();
  c.settings = checkpoint_settings(cfg_, *task_);
  c.round = round_;
  c.rollout_counter = rollout_counter_;
  c.next_query_id = next_query_id_;
  c.elapsed = elapsed_;
  c.rng = rng_.state();
  if (teacher_) {  // teacher none: answers from outside, no stream
    c.teacher_rng = teacher_->rng().state();
    c.teacher_seen_sum = teacher_->seen_return_sum();
    c.teacher_seen = teacher_->seen_segments();
  }
  const RewardEnsemble& e = learner_->ensemble();
  c.members = e.members(), c.input_dim = e.input_dim(), c.hidden = e.hidden(), c.num_params = e.num_params();
  for (int m = 0; m < e.members(); ++m) c.params.insert(c.params.end(), e.params(m), e.params(m) + e.num_params());
  c.batches = learner_->batches();
  c.labels = learner_->labels();
  c.learner_state = learner_->save_state();
  c.buffer.assign(qgen_->buffer().begin(), qgen_->buffer().end());
  c.records = records_;
  c.have_oracle = have_oracle_;
  c.oracle = oracle_;
  return c;
}

void Session::restore(const SessionCheckpoint& c) {
  RewardEnsemble& e = learner_->mutable_ensemble();
  if (c.members != e.members() || c.input_dim != e.input_dim() || c.hidden != e.hidden() || c.num_params != e.num_params())
    refuse("malformed: an ensemble of " + std::to_string(c.members) + " x " + std::to_string(c.num_params) +
           " parameters, the session's has " + std::to_string(e.members()) + " x " + std::to_string(e.num_params()));
  if (!learner_->labels().empty() || round_ != 0) throw std::logic_error("restore: the session has started");
  // the learner's batches again, in order: a batch's FIRST / SECOND labels share their index (EQUAL: -1, they go
  // with any neighbour: they are kept, never cut)
  std::vector<LabeledQuery> batch;
  int index = -1;
  for (const auto& l : c.labels) {
    if (l.batch >= 0 && index >= 0 && l.batch != index) {
      learner_->add_batch(batch);
      batch.clear();
      index = -1;
    }
    if (l.batch >= 0) index = l.batch;
    batch.push_back(l);
  }
  if (!batch.empty()) learner_->add_batch(batch);
  const auto& got = learner_->labels();
  bool same = learner_->batches() == c.batches && got.size() == c.labels.size();
  for (size_t i = 0; same && i < got.size(); ++i) same = got[i].batch == c.labels[i].batch;
  if (!same) refuse("malformed: the labels do not make the checkpoint's " + std::to_string(c.batches) + " batches");
  for (int m = 0; m < e.members(); ++m)
    std::copy(c.params.begin() + static_cast<std::ptrdiff_t>(m) * c.num_params,
              c.params.begin() + static_cast<std::ptrdiff_t>(m + 1) * c.num_params, e.params(m));
  try {
    learner_->load_state(c.learner_state);
  } catch (const std::runtime_error& e) {
    refuse(std::string("malformed: ") + e.what());
  }
  qgen_->restore_buffer({c.buffer.begin(), c.buffer.end()});
  rng_.set_state(c.rng);
  if (teacher_) {
    teacher_->rng().set_state(c.teacher_rng);
    teacher_->set_seen(c.teacher_seen_sum, c.teacher_seen);
  }
  round_ = c.round;
  rollout_counter_ = c.rollout_counter;
  next_query_id_ = c.next_query_id;
  elapsed_ = c.elapsed;
  records_ = c.records;
  have_oracle_ = c.have_oracle;
  oracle_ = c.oracle;
}

bool Session::has_checkpoint(const std::string& dir) {
  struct stat st;
  return ::stat(checkpoint_path(dir).c_str(), &st) == 0;
}

bool Session::holds_session(const std::string& dir) {
  if (has_checkpoint(dir)) return true;
  std::ifstream csv(dir + "/rounds.csv");  // written when a session starts
  return csv && csv.peek() != std::ifstream::traits_type::eof();
}

std::unique_ptr<Session> Session::resume(const SessionConfig& cfg, std::string* note, int rounds) {
  if (cfg.output_dir.empty()) throw std::invalid_argument("resume: needs an output_dir (the session's directory)");
  if (rounds < 0) throw std::invalid_argument("resume_rounds: must be >= 0 (0: the session's own rounds)");
  const std::string path = checkpoint_path(cfg.output_dir);
  if (!has_checkpoint(cfg.output_dir)) {
    if (note) *note = "no checkpoint in '" + cfg.output_dir + "': starting from the first round";
    SessionConfig fresh = cfg;
    if (rounds > 0) fresh.rounds = rounds;
    return std::make_unique<Session>(fresh);
  }
  SessionConfig quiet = cfg;  // no file is touched until the checkpoint is accepted
  quiet.output_dir.clear();
  auto s = std::make_unique<Session>(quiet);
  const SessionCheckpoint c = read_checkpoint_file(path);
  std::string eval_changed;
  try {
    eval_changed = check_compatible(c, checkpoint_settings(s->cfg_, *s->task_), checkpoint_build(), rounds > 0);
    if (rounds > 0 && rounds < c.round)
      refuse("resume_rounds: " + std::to_string(rounds) + ", but the session has done " + std::to_string(c.round) +
             " rounds: give " + std::to_string(c.round) + " to end it where it is, or more to go on");
    s->restore(c);
    if (!eval_changed.empty()) {  // the oracle's evaluation of the old settings is no longer this session's
      s->have_oracle_ = false;
      s->oracle_ = EvalResult();
    }
  } catch (const CheckpointError& e) {
    throw CheckpointError("checkpoint '" + path + "' refused: " + e.what());
  }
  // rounds.csv and labels.csv as they were when the checkpoint was written, then appended to
  s->cfg_.output_dir = cfg.output_dir;
  auto rewrite = [&](const std::string& name, const std::string& text, std::ofstream& out) {
    const std::string file = cfg.output_dir + "/" + name, tmp = file + ".tmp";
    {
      std::ofstream os(tmp);
      os << text;
      if (!os) throw std::runtime_error("resume: cannot write '" + tmp + "'");
    }
    if (std::rename(tmp.c_str(), file.c_str()) != 0) throw std::runtime_error("resume: cannot replace '" + file + "'");
    out.open(file, std::ios::app);
    if (!out) throw std::runtime_error("resume: cannot append to '" + file + "'");
  };
  std::string rows = csv_header() + "\n", labels = labels_csv_header() + "\n";
  for (const auto& r : c.records) rows += csv_row(r) + "\n";
  for (const auto& l : c.labels) labels += labels_csv_row(l) + "\n";
  rewrite("rounds.csv", rows, s->csv_);
  rewrite("labels.csv", labels, s->labels_csv_);
  std::string length;  // the session's length, when it changed
  if (rounds > 0) {
    s->cfg_.rounds = rounds;  // the checkpoints from here on hold it
    for (const auto& kv : c.settings)
      if (kv.first == "rounds" && kv.second != std::to_string(rounds))
        length = "; rounds: " + kv.second + " -> " + std::to_string(rounds) +
                 (rounds == c.round ? " (it ends here: the final evaluation follows)"
                                    : " (it goes on to round " + std::to_string(rounds) + ")");
  }
  // A session that ended (finish() wrote its summary) and goes on, or will end at another round than that summary's
  // (a checkpoint before it put back), or is evaluated again with other settings: the files of that end move to
  // ended_roundR/, so that nothing of it is overwritten and no summary.json stands beside a session still running.
  // The same end with the same evaluation (a resume of a finished session) writes the same files again.
  auto exists = [](const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0;
  };
  int ended = -1;                  // the round of the end summary.json describes
  bool evaluated_otherwise = false;  // ... with another evaluation than this one's
  if (exists(cfg.output_dir + "/summary.json")) {
    std::ifstream in(cfg.output_dir + "/summary.json");
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = text.find("\"rounds\": ");
    ended = at == std::string::npos ? c.round : std::atoi(text.c_str() + at + 10);
    // a summary from before summary.json named its evaluation may be another's (an earlier evaluation again did not
    // write the checkpoint): kept whenever it would be written anew
    evaluated_otherwise = text.find("\"evaluation\": " + s->evaluation_json() + ",") == std::string::npos;
  }
  if (ended >= 0 && (s->cfg_.rounds > c.round || ended != c.round || evaluated_otherwise)) {
    const std::string base = cfg.output_dir + "/ended_round" + std::to_string(ended);
    std::string kept = base;
    for (int k = 2; exists(kept); ++k) kept = base + "-" + std::to_string(k);  // never over an earlier one
    make_output_dir(kept);
    for (const char* f : {"summary.json", "ensemble.txt", "evaluation.gif", "learning_curve.png"}) {
      const std::string from = cfg.output_dir + "/" + f, to = kept + "/" + f;
      if (exists(from) && std::rename(from.c_str(), to.c_str()) != 0)
        throw std::runtime_error("resume: cannot move '" + from + "' to '" + to + "'");
    }
    length += "; the files of its end after round " + std::to_string(ended) + " (summary.json, ...) moved to " + kept;
  }
  if (note)
    *note = "resumed from '" + path + "' after round " + std::to_string(c.round) + " (" + std::to_string(c.labels.size()) +
            " labels)" + length + (eval_changed.empty() ? "" : "; evaluation settings changed (" + eval_changed +
                                                                  "): evaluations from now on use the new ones");
  return s;
}

// ---------------------------------------------------------------- recorded answers

RecordedAnswers::RecordedAnswers(const DatasetContents& c) {
  for (const auto& q : c.queries) rec_[q.query.id].query = q.query;
  for (const auto& a : c.answers) {
    Recorded& r = rec_[a.query.id];
    answered_ += r.answered ? 0 : 1;
    r.answered = true;
    r.answer = a.answer;
    r.answerer = a.answerer;
  }
  for (int64_t id : c.expired) {  // expired unanswered: asked again
    auto it = rec_.find(id);
    if (it != rec_.end() && !it->second.answered) rec_.erase(it);
  }
}

RecordedAnswers RecordedAnswers::read(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return RecordedAnswers();
  return RecordedAnswers(read_dataset(path));
}

std::vector<Query> RecordedAnswers::give(Session& s, std::vector<Query> qs) {
  std::vector<Query> ask;
  for (auto& q : qs) {
    auto it = rec_.find(q.id);
    if (it == rec_.end()) {
      ask.push_back(std::move(q));
      continue;
    }
    const Query& r = it->second.query;
    if (r.first.traj_seed != q.first.traj_seed || r.first.start != q.first.start ||
        r.second.traj_seed != q.second.traj_seed || r.second.start != q.second.start || r.round != q.round)
      throw std::runtime_error("resume: query " + std::to_string(q.id) +
                               " is not the recorded one (were the settings or the build changed?)");
    if (it->second.answered) {
      std::string why;
      if (!s.give_answer(q.id, it->second.answer, it->second.answerer, &why))
        throw std::runtime_error("resume: recorded answer to query " + std::to_string(q.id) + " refused: " + why);
    }  // else: asked before the crash and still pending at the server: its answer will come
    rec_.erase(it);
  }
  return ask;
}

std::vector<std::pair<int, std::vector<LabeledQuery>>> recorded_rounds(const DatasetContents& c) {
  std::map<int64_t, int> round_of;
  for (const auto& q : c.queries) round_of[q.query.id] = q.query.round;
  std::map<int, std::vector<LabeledQuery>> by_round;
  for (const auto& a : c.answers) by_round[round_of[a.query.id]].push_back(a);
  std::vector<std::pair<int, std::vector<LabeledQuery>>> out(by_round.begin(), by_round.end());
  for (auto& kv : out)
    std::stable_sort(kv.second.begin(), kv.second.end(),
                     [](const LabeledQuery& x, const LabeledQuery& y) { return x.query.id < y.query.id; });
  return out;
}

}  // namespace hsbc
