#include "hsbc_alignment/core/session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <set>
#include <sstream>
#include <stdexcept>
#include <sys/stat.h>

#include "hsbc_alignment/core/checkpoint.hpp"

namespace hsbc {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument(field + ": " + what);
}
void make_dirs(const std::string& path) {
  std::string cur;
  std::stringstream ss(path);
  std::string part;
  if (!path.empty() && path[0] == '/') cur = "/";
  while (std::getline(ss, part, '/')) {
    if (part.empty()) continue;
    cur += part + "/";
    if (mkdir(cur.c_str(), 0755) != 0 && errno != EEXIST)
      throw std::runtime_error("output_dir: cannot create '" + cur + "'");
  }
}
std::string num(double v) {
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  std::ostringstream os;
  os << std::setprecision(10) << v;
  return os.str();
}
std::string json_num(double v) { return std::isfinite(v) ? num(v) : "null"; }
std::string csv_num(double v) { return std::isfinite(v) ? num(v) : ""; }  // empty: not measured or no ground truth
std::string json_str(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
      continue;
    }
    o += c;
  }
  return o + "\"";
}
constexpr uint64_t kRolloutStream = 0x524F4C4C;
}  // namespace

std::string settings_json(const SessionConfig& c, const Task& task) {
  std::string j = "\"build\": " + json_str(checkpoint_build()) + ", \"settings\": {";
  const Settings s = checkpoint_settings(c, task);
  for (size_t i = 0; i < s.size(); ++i) j += (i ? ", " : "") + json_str(s[i].first) + ": " + json_str(s[i].second);
  j += "}, \"evaluation_settings\": [";
  bool first = true;
  for (const auto& kv : s) {
    if (!is_evaluation_setting(kv.first)) continue;
    j += (first ? "" : ", ") + json_str(kv.first);
    first = false;
  }
  return j + "]";
}

void SessionConfig::validate() const {
  task.validate();
  if (!find_learner(method)) learner_settings(method);  // throws "method: unknown method 'x' (registered: ...)"
  if (members < 2) bad("members", "must be >= 2 (M)");
  if (batch_size < 1) bad("batch_size", "must be >= 1 (N)");
  if (!gamma_auto && !(gamma >= 0.0 && gamma < 1.0)) bad("gamma", "must be in [0, 1) or auto");
  if (rounds < 1) bad("rounds", "must be >= 1");
  if (threads < 1) bad("threads", "must be >= 1");
  if (buffer_size < 1) bad("buffer_size", "must be >= 1");
  if (max_rollouts_per_round < 2) bad("max_rollouts_per_round", "must be >= 2");
  if (parallel_rollouts < 1) bad("parallel_rollouts", "must be >= 1");
  if (eval_every < 0) bad("eval_every", "must be >= 0");
  if (buffer_resample < 0) bad("buffer_resample", "must be >= 0");
  if (eval_rollouts < 1) bad("eval_rollouts", "must be >= 1");
  for (const auto& [name, v] : {std::pair<const char*, double>{"noise.start", noise_start}, {"noise.decay", noise_decay},
                                {"noise.floor", noise_floor}})
    if (!(v >= 0) || !std::isfinite(v)) bad(name, "must be finite and >= 0");
  if (teacher != "none") {
    const Teacher t(teacher, 0);  // throws "teacher: ..." on a bad spec
    for (const auto& st : t.stages())
      if (st.kind == "flips" && st.param > batch_size)
        bad("teacher", "flips:E flips E labels of each batch, and a batch holds batch_size = " +
                           std::to_string(batch_size) + " (E = " + std::to_string(static_cast<long long>(st.param)) + ")");
  }
  std::set<std::string> given;  // every section given, by the session or the task; the method's is validated below
  for (const auto& section : learner_params) {
    if (!find_learner(section.first))
      bad(section.first, "not a registered learner's settings section (registered: " + learner_list() + ")");
    given.insert(section.first);
  }
  for (const auto& section : task.learner_defaults) given.insert(section.first);
  given.erase(method);
  for (const auto& section : given)
    learner_settings(section, params_for(section))->validate(learner_context());  // "SECTION.KEY: ..."
  learner_settings(method, method_params())->validate(learner_context());
}

std::map<std::string, std::string> SessionConfig::params_for(const std::string& section) const {
  std::map<std::string, std::string> out;
  if (const auto t = task.learner_defaults.find(section); t != task.learner_defaults.end()) out = t->second;
  if (const auto s = learner_params.find(section); s != learner_params.end())
    for (const auto& kv : s->second) out[kv.first] = kv.second;
  return out;
}

LearnerContext SessionConfig::learner_context() const {
  LearnerContext c;
  c.members = members;
  c.gamma = gamma;
  c.gamma_auto = gamma_auto;
  c.task = &task;
  c.seed = seed;
  return c;
}

Session::Session(const SessionConfig& cfg) : cfg_(cfg), rng_(mix_seed(cfg.seed, 0x53455353)) {
  cfg_.validate();
  task_ = std::make_shared<Task>(cfg_.task);
  if (!task_->has_true_reward() && cfg_.teacher != "none")
    bad("task.true_reward", "missing: the teacher '" + cfg_.teacher + "' answers from the ground-truth reward and task '" +
                                cfg_.task.name + "' declares none; add a true_reward to the task file, or let only "
                                "people answer in a ROS session: learn.launch teacher:=none, or learn_human.launch "
                                "simulated_labels:=0 (clips of each query for them)");
  pool_ = std::make_shared<ThreadPool>(cfg_.threads);
  planner_ = std::make_unique<MppiPlanner>(task_, pool_);
  provider_ = std::make_shared<LocalRolloutProvider>(*planner_);
  LearnerContext lc = cfg_.learner_context();
  lc.input_dim = task_->feature_dim();
  lc.pool = pool_;
  learner_ = learner_settings(cfg_.method, cfg_.method_params())->make(lc);
  QuerySettings q;
  q.buffer_size = cfg_.buffer_size;
  q.segment_length = cfg_.task.segment_length;
  q.pairs_per_traj = cfg_.task.segment_pairs_per_traj;
  q.eta = cfg_.task.eta;
  qgen_ = std::make_unique<QueryGenerator>(q);
  if (cfg_.teacher != "none") teacher_ = std::make_unique<Teacher>(cfg_.teacher, teacher_seed(cfg_));
  if (!cfg_.output_dir.empty()) {
    make_dirs(cfg_.output_dir);
    csv_.open(cfg_.output_dir + "/rounds.csv");
    labels_csv_.open(cfg_.output_dir + "/labels.csv");
    if (!csv_ || !labels_csv_) bad("output_dir", "cannot write into '" + cfg_.output_dir + "'");
    csv_ << csv_header() << '\n' << std::flush;
    labels_csv_ << labels_csv_header() << '\n' << std::flush;
  }
}

void Session::set_rollout_provider(std::shared_ptr<RolloutProvider> provider) {
  if (in_round_) throw std::logic_error("set_rollout_provider: a round is open");
  provider_ = provider ? std::move(provider) : std::make_shared<LocalRolloutProvider>(*planner_);
}

void Session::make_output_dir(const std::string& path) { make_dirs(path); }

uint64_t Session::teacher_seed(uint64_t session_seed) { return mix_seed(session_seed, 0x54434852); }

std::string Session::csv_header() {
  return "round,random_policy,rollouts,unstable_rollouts,dropped_samples,candidates,fallback,asked,answered,skipped,"
         "equal,false_labels,total_labels,survivors,densified,train_steps,loss,mean_disagreement,label_agreement,"
         "t_rollout,t_query,t_train,t_eval,t_round,eval_return,eval_pearson,eval_learned_reward,gamma,noise_estimate,"
         "noise_upper";
}

std::string Session::labels_csv_header() {
  return "query_id,round,batch,answer,answerer,disagreement,first_seed,first_start,second_seed,second_start,"
         "first_true_mean,second_true_mean";
}

std::string Session::labels_csv_row(const LabeledQuery& l) {
  std::ostringstream os;
  os << l.query.id << ',' << l.query.round << ',' << l.batch << ',' << answer_name(l.answer) << ',' << l.answerer << ','
     << num(l.query.disagreement) << ',' << l.query.first.traj_seed << ',' << l.query.first.start << ','
     << l.query.second.traj_seed << ',' << l.query.second.start << ',' << csv_num(l.query.first.mean_true_reward()) << ','
     << csv_num(l.query.second.mean_true_reward());
  return os.str();
}

std::string Session::csv_row(const RoundRecord& r) {
  std::ostringstream os;
  os << r.round << ',' << r.random_policy << ',' << r.rollouts << ',' << r.unstable_rollouts << ',' << r.dropped_samples
     << ',' << r.candidates << ',' << r.fallback << ',' << r.asked << ',' << r.answered << ',' << r.skipped << ','
     << r.equal << ',' << (r.false_labels >= 0 ? std::to_string(r.false_labels) : "") << ',' << r.total_labels << ',' << r.survivors << ',' << r.densified << ','
     << r.train_steps << ',' << num(r.loss) << ',' << num(r.mean_disagreement) << ',' << num(r.label_agreement) << ','
     << num(r.t_rollout) << ',' << num(r.t_query) << ',' << num(r.t_train) << ',' << num(r.t_eval) << ','
     << num(r.t_round) << ',' << csv_num(r.eval_return) << ',' << csv_num(r.eval_pearson) << ','
     << csv_num(r.eval_learned_reward) << ',' << csv_num(r.gamma) << ',' << csv_num(r.noise_estimate) << ','
     << csv_num(r.noise_upper);
  return os.str();
}

void Session::begin_round() {
  if (in_round_) throw std::logic_error("begin_round: round " + std::to_string(round_) + " is already open");
  if (round_ >= cfg_.rounds) throw std::logic_error("begin_round: all " + std::to_string(cfg_.rounds) + " rounds done");
  cur_ = OpenRound{};
  cur_.t_start = Clock::now();
  RoundRecord& rec = cur_.rec;
  rec.round = round_;
  if (!task_->has_true_reward()) rec.false_labels = -1;
  const TaskSpec& ts = cfg_.task;
  const int N = cfg_.batch_size;
  rec.random_policy = round_ < ts.random_rounds;
  const double sigma_n =
      std::max(cfg_.noise_floor, cfg_.noise_start - cfg_.noise_decay * std::max(0, round_ - ts.random_rounds));

  std::vector<Query>& candidates = cur_.candidates;
  std::vector<Query> others;
  const auto t_roll = Clock::now();
  double t_query = 0;
  std::vector<Query> resampled;  // passing buffer-vs-buffer pairs
  // Pairs whose disagreement passes eta go to `passing`, the rest are kept for the fallback.
  auto split = [&](std::vector<Query>&& pairs, std::vector<Query>& passing) {
    for (auto& q : pairs) (q.disagreement > ts.eta ? passing : others).push_back(std::move(q));
  };
  while (static_cast<int>(candidates.size() + resampled.size()) < N && rec.rollouts < cfg_.max_rollouts_per_round) {
    const int wave = std::min(cfg_.parallel_rollouts, cfg_.max_rollouts_per_round - rec.rollouts);
    std::vector<RolloutRequest> reqs;
    for (int w = 0; w < wave; ++w) {
      RolloutRequest req;
      req.mode = rec.random_policy ? PolicyMode::kRandom : PolicyMode::kMppi;
      req.ensemble = &learner_->ensemble();
      req.mppi = ts.train_mppi;
      req.length = ts.train_length;
      req.seed = mix_seed(cfg_.seed, kRolloutStream, static_cast<uint64_t>(rollout_counter_));
      req.exploration_noise = (!rec.random_policy && rollout_counter_ % 2 == 0) ? sigma_n : 0.0;
      ++rollout_counter_;
      reqs.push_back(req);
    }
    rec.rollouts += wave;
    std::vector<Trajectory> planned = plan_all(*provider_, reqs);
    for (auto& t : planned) {  // in request order, so the session does not depend on who planned what
      auto traj = std::make_shared<Trajectory>(std::move(t));
      rec.dropped_samples += traj->dropped_samples;
      if (traj->unstable || traj->length() < ts.segment_length) {
        ++rec.unstable_rollouts;
        continue;
      }
      const auto tq = Clock::now();
      const bool short_before = static_cast<int>(candidates.size()) < N;  // before this rollout's pairs
      split(qgen_->add_trajectory(traj, learner_->ensemble(), rng_), candidates);
      // buffer-vs-buffer pairs, drawn while short before this rollout and shuffled in with the new ones
      if (!cfg_.new_pairs_first && cfg_.buffer_resample > 0 && short_before)
        split(qgen_->resample_buffer(cfg_.buffer_resample, learner_->ensemble(), rng_), candidates);
      if (cfg_.new_pairs_first && cfg_.buffer_resample > 0 &&
          static_cast<int>(candidates.size() + resampled.size()) < N)  // drawn only while the new pairs fall short
        split(qgen_->resample_buffer(cfg_.buffer_resample, learner_->ensemble(), rng_), resampled);
      t_query += seconds_since(tq);
    }
  }
  rec.t_rollout = seconds_since(t_roll) - t_query;
  const auto tq = Clock::now();
  rec.candidates = static_cast<int>(candidates.size() + resampled.size());
  rng_.shuffle(candidates);
  if (cfg_.new_pairs_first) {  // the new-vs-buffer pairs are asked first
    rng_.shuffle(resampled);
    for (auto& q : resampled) candidates.push_back(std::move(q));
  }
  if (static_cast<int>(candidates.size()) < N) {  // not enough disagreement: take the most-disagreed of the rest
    std::stable_sort(others.begin(), others.end(),
                     [](const Query& a, const Query& b) { return a.disagreement > b.disagreement; });
    for (auto& q : others) {
      if (static_cast<int>(candidates.size()) >= N + N) break;  // keep a reserve for skipped answers
      candidates.push_back(std::move(q));
      ++rec.fallback;
    }
  }
  cur_.t_query = t_query + seconds_since(tq);
  in_round_ = true;
}

std::vector<Query> Session::next_queries() {
  if (!in_round_) throw std::logic_error("next_queries: no open round");
  std::vector<Query> ask;
  const int N = cfg_.batch_size;
  while (static_cast<int>(cur_.batch.size() + cur_.outstanding.size()) < N &&
         cur_.next < cur_.candidates.size()) {
    Query q = std::move(cur_.candidates[cur_.next++]);
    q.id = next_query_id_++;
    q.round = round_;
    ask.push_back(q);
    cur_.outstanding.emplace(q.id, std::move(q));
  }
  cur_.rec.asked += static_cast<int>(ask.size());
  return ask;
}

bool Session::give_answer(int64_t id, Answer a, const std::string& answerer, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!in_round_) return fail("no open round");
  auto it = cur_.outstanding.find(id);
  if (it == cur_.outstanding.end()) return fail("query " + std::to_string(id) + " is not outstanding in round " + std::to_string(round_));
  Query q = std::move(it->second);
  cur_.outstanding.erase(it);
  RoundRecord& rec = cur_.rec;
  if (a == Answer::kSkip) {  // another query is asked in its place (spec decision 3)
    ++rec.skipped;
    return true;
  }
  if (a == Answer::kEqual) ++rec.equal;
  if (rec.false_labels >= 0) {
    const bool truth_first = q.first.mean_true_reward() >= q.second.mean_true_reward();
    if ((a == Answer::kFirst && !truth_first) || (a == Answer::kSecond && truth_first)) ++rec.false_labels;
  }
  cur_.dsum += q.disagreement;
  LabeledQuery l;
  l.query = std::move(q);
  l.answer = a;
  l.answerer = answerer;
  cur_.batch.push_back(std::move(l));
  return true;
}

bool Session::batch_complete() const {
  if (!in_round_) return false;
  return static_cast<int>(cur_.batch.size()) >= cfg_.batch_size ||
         (cur_.outstanding.empty() && cur_.next >= cur_.candidates.size());
}

std::vector<int64_t> Session::outstanding_ids() const {
  std::vector<int64_t> ids;
  for (const auto& kv : cur_.outstanding) ids.push_back(kv.first);
  return ids;
}

const Query* Session::outstanding_query(int64_t id) const {
  auto it = cur_.outstanding.find(id);
  return it == cur_.outstanding.end() ? nullptr : &it->second;
}

RoundRecord Session::end_round() {
  if (!batch_complete()) throw std::logic_error("end_round: the batch of round " + std::to_string(round_) + " is not complete");
  RoundRecord rec = cur_.rec;
  std::vector<LabeledQuery> batch = std::move(cur_.batch);
  // answers may arrive in any order: the batch is always cut in query order, so a session is the same whoever answers
  std::stable_sort(batch.begin(), batch.end(), [](const LabeledQuery& a, const LabeledQuery& b) { return a.query.id < b.query.id; });
  in_round_ = false;
  rec.answered = static_cast<int>(batch.size());
  rec.mean_disagreement = batch.empty() ? 0.0 : cur_.dsum / batch.size();
  rec.t_query = cur_.t_query;
  const int first_new = static_cast<int>(learner_->labels().size());
  if (!batch.empty()) learner_->add_batch(batch);
  const auto& labels = learner_->labels();
  for (size_t i = first_new; i < labels.size() && labels_csv_.is_open(); ++i) labels_csv_ << labels_csv_row(labels[i]) << '\n';
  if (labels_csv_.is_open()) labels_csv_.flush();

  const auto tt = Clock::now();
  const UpdateStats us = learner_->update(round_);
  rec.t_train = seconds_since(tt);
  rec.survivors = us.survivors;
  rec.densified = us.densified;
  rec.train_steps = us.steps_run;
  rec.loss = us.loss;
  rec.gamma = us.gamma;
  rec.noise_estimate = us.noise_estimate;
  rec.noise_upper = us.noise_upper;
  rec.label_agreement = learner_->label_agreement();
  rec.total_labels = static_cast<int>(learner_->labels().size());
  ++round_;
  if (cfg_.eval_every > 0 && round_ % cfg_.eval_every == 0 && round_ < cfg_.rounds) {
    const auto te = Clock::now();
    const EvalResult e = evaluate_learned();
    rec.eval_return = e.mean_return;
    rec.eval_pearson = e.mean_pearson;
    rec.eval_learned_reward = e.mean_learned_reward_return;
    rec.t_eval = seconds_since(te);
  }
  rec.t_round = seconds_since(cur_.t_start);  // includes the time spent waiting for answers
  elapsed_ += rec.t_round;
  rec.eta_seconds = elapsed_ / round_ * (cfg_.rounds - round_);
  if (csv_.is_open()) csv_ << csv_row(rec) << '\n' << std::flush;
  records_.push_back(rec);
  if (!cfg_.output_dir.empty()) write_checkpoint_file(checkpoint_path(cfg_.output_dir), encode_checkpoint(checkpoint()));
  return rec;
}

RoundRecord Session::replay_round(const std::vector<LabeledQuery>& batch) {
  if (in_round_) throw std::logic_error("replay_round: round " + std::to_string(round_) + " is open");
  if (round_ >= cfg_.rounds) throw std::logic_error("replay_round: all " + std::to_string(cfg_.rounds) + " rounds done");
  cur_ = OpenRound{};
  cur_.t_start = Clock::now();
  cur_.rec.round = round_;
  if (!task_->has_true_reward()) cur_.rec.false_labels = -1;
  in_round_ = true;
  for (const auto& l : batch) {
    if (l.query.first.features.rows() != task_->feature_dim())
      bad("replay", "query " + std::to_string(l.query.id) + " has " + std::to_string(l.query.first.features.rows()) +
                        " features; the task's reward input has " + std::to_string(task_->feature_dim()));
    ++cur_.rec.asked;
    if (l.answer == Answer::kSkip) {
      ++cur_.rec.skipped;
      continue;
    }
    if (l.answer == Answer::kEqual) ++cur_.rec.equal;
    if (cur_.rec.false_labels >= 0 && !l.query.first.true_reward.empty() && !l.query.second.true_reward.empty()) {
      const bool truth_first = l.query.first.mean_true_reward() >= l.query.second.mean_true_reward();
      if ((l.answer == Answer::kFirst && !truth_first) || (l.answer == Answer::kSecond && truth_first)) ++cur_.rec.false_labels;
    }
    cur_.dsum += l.query.disagreement;
    cur_.batch.push_back(l);
  }
  return end_round();
}

RoundRecord Session::run_round() {
  if (!teacher_)
    throw std::logic_error("run_round: this session has no teacher of its own (teacher: none): answers come through "
                           "begin_round / next_queries / give_answer / end_round, or replay_round");
  begin_round();
  const std::string answerer = "teacher:" + cfg_.teacher;
  while (!batch_complete()) {
    const auto tq = Clock::now();
    const std::vector<Query> ask = next_queries();
    const auto answers = teacher_->answer(ask);
    for (size_t i = 0; i < ask.size(); ++i) give_answer(ask[i].id, answers[i], answerer);
    cur_.t_query += seconds_since(tq);
  }
  return end_round();
}

EvalSettings Session::eval_settings() const {
  EvalSettings s;
  s.rollouts = cfg_.eval_rollouts;
  s.length = cfg_.task.eval_length;
  s.pearson_steps = std::min(200, std::max(2, cfg_.task.eval_length));
  s.mppi = cfg_.task.eval_mppi;
  return s;
}

EvalResult Session::evaluate_learned() {
  last_eval_ = evaluate(*provider_, *task_, &learner_->ensemble(), eval_settings(), eval_seed());
  return last_eval_;
}

EvalResult Session::evaluate_oracle() {  // the same start states as evaluate_learned
  if (!have_oracle_) {
    oracle_ = evaluate(*provider_, *task_, nullptr, eval_settings(), eval_seed());
    have_oracle_ = true;
  }
  return oracle_;
}

SessionSummary Session::run(const std::function<void(const RoundRecord&)>& on_round) {
  while (round_ < cfg_.rounds) {
    const RoundRecord r = run_round();
    if (on_round) on_round(r);
  }
  return finish();
}

SessionSummary Session::finish() {
  const auto t0 = Clock::now();
  SessionSummary s;
  s.rounds = round_;
  s.labels = static_cast<int>(learner_->labels().size());
  const bool truth = task_->has_true_reward();
  if (cfg_.eval_oracle && truth && !have_oracle_) {
    // learned and oracle rollouts in one request, so that several planners share them
    const EvalSettings es = eval_settings();
    std::vector<RolloutRequest> reqs = evaluation_requests(&learner_->ensemble(), es, eval_seed());
    const std::vector<RolloutRequest> oracle_reqs = evaluation_requests(nullptr, es, eval_seed());
    reqs.insert(reqs.end(), oracle_reqs.begin(), oracle_reqs.end());
    const std::vector<Trajectory> planned = plan_all(*provider_, reqs);
    const auto mid = planned.begin() + static_cast<std::ptrdiff_t>(es.rollouts);
    last_eval_ = score_evaluation(std::vector<Trajectory>(planned.begin(), mid), &learner_->ensemble(), es);
    oracle_ = score_evaluation(std::vector<Trajectory>(mid, planned.end()), nullptr, es);
    last_eval_.seconds = oracle_.seconds = seconds_since(t0);
    have_oracle_ = true;
  } else {
    evaluate_learned();
  }
  const EvalResult& e = last_eval_;
  s.learned_return = e.mean_return;
  s.learned_std = truth ? e.std_return : std::numeric_limits<double>::quiet_NaN();  // null without a ground truth
  s.pearson = e.mean_pearson;
  s.ground_truth = truth;
  s.learned_reward_return = e.mean_learned_reward_return;
  s.label_agreement = learner_->label_agreement();
  for (const auto& l : learner_->labels())
    if (std::find(s.answerers.begin(), s.answerers.end(), l.answerer) == s.answerers.end()) s.answerers.push_back(l.answerer);
  if (cfg_.eval_oracle && truth) {
    const EvalResult& o = oracle_;
    s.oracle_return = o.mean_return;
    s.fraction_of_oracle = o.mean_return != 0 ? e.mean_return / o.mean_return : std::numeric_limits<double>::quiet_NaN();
  }
  s.final_survivors = learner_->final_survivors();
  for (auto it = records_.rbegin(); it != records_.rend(); ++it)
    if (std::isfinite(it->gamma)) {
      s.final_gamma = it->gamma;
      break;
    }
  s.wall_seconds = elapsed_ + seconds_since(t0);  // every round (answer waits included) and this evaluation
  write_outputs(s);
  return s;
}

// The planner and length the final evaluation runs with: they may differ from the task file's (overrides, or a
// finished session resumed with other evaluation settings), and a table must not mix sessions evaluated otherwise.
std::string Session::evaluation_json() const {
  const MppiSettings& m = cfg_.task.eval_mppi;
  std::string j = "{\"method\": " + json_str(m.method) + ", \"samples\": " + std::to_string(m.samples) +
                  ", \"horizon\": " + std::to_string(m.horizon) + ", \"sigma\": " + json_num(m.sigma) +
                  ", \"lambda\": " + json_num(m.lambda) + ", \"samples_per_chunk\": " + std::to_string(m.samples_per_chunk);
  if (m.method == "spline") j += ", \"knots\": " + std::to_string(m.knots);
  return j + ", \"length\": " + std::to_string(cfg_.task.eval_length) + ", \"rollouts\": " +
         std::to_string(cfg_.eval_rollouts) + ", \"oracle\": " +
         (cfg_.eval_oracle && task_->has_true_reward() ? "true" : "false") + "}";
}

void Session::write_outputs(const SessionSummary& s) {
  if (cfg_.output_dir.empty()) return;
  {
    const std::string tmp = cfg_.output_dir + "/ensemble.txt.tmp";
    std::ofstream os(tmp);
    learner_->ensemble().save(os);
    os.close();
    std::rename(tmp.c_str(), (cfg_.output_dir + "/ensemble.txt").c_str());
  }
  std::string answerers;
  for (const auto& a : s.answerers) answerers += (answerers.empty() ? "" : ", ") + json_str(a);
  const std::string tmp = cfg_.output_dir + "/summary.json.tmp";
  std::ofstream js(tmp);
  js << "{\n"
     << "  \"task\": " << json_str(cfg_.task.name) << ",\n"
     << "  \"task_file\": " << json_str(cfg_.task.source_file) << ",\n"
     << "  \"method\": " << json_str(cfg_.method) << ",\n"
     << "  \"teacher\": " << json_str(cfg_.teacher) << ",\n"
     << "  \"answerers\": [" << answerers << "],\n"
     << "  \"ground_truth\": " << (s.ground_truth ? "true" : "false") << ",\n"
     << "  \"gamma\": " << (cfg_.gamma_auto ? json_str("auto") : json_num(cfg_.gamma)) << ",\n"
     << "  \"final_gamma\": " << json_num(s.final_gamma) << ",\n"
     << "  \"seed\": " << cfg_.seed << ",\n"
     << "  \"threads\": " << cfg_.threads << ",\n"
     << "  \"members\": " << cfg_.members << ",\n"
     << "  \"batch_size\": " << cfg_.batch_size << ",\n"
     << "  \"rounds\": " << s.rounds << ",\n"
     << "  \"labels\": " << s.labels << ",\n"
     << "  \"eval_rollouts\": " << cfg_.eval_rollouts << ",\n"
     << "  \"evaluation\": " << evaluation_json() << ",\n"
     << "  \"learned_return\": " << json_num(s.learned_return) << ",\n"
     << "  \"learned_return_std\": " << json_num(s.learned_std) << ",\n"
     << "  \"learned_reward_return\": " << json_num(s.learned_reward_return) << ",\n"
     << "  \"oracle_return\": " << json_num(s.oracle_return) << ",\n"
     << "  \"fraction_of_oracle\": " << json_num(s.fraction_of_oracle) << ",\n"
     << "  \"pearson\": " << json_num(s.pearson) << ",\n"
     << "  \"final_survivors\": " << s.final_survivors << ",\n"
     << "  \"label_agreement\": " << json_num(s.label_agreement) << ",\n"
     << "  \"wall_seconds\": " << json_num(s.wall_seconds) << ",\n"
     << "  " << settings_json(cfg_, *task_) << "\n"
     << "}\n";
  js.close();
  std::rename(tmp.c_str(), (cfg_.output_dir + "/summary.json").c_str());
}

}  // namespace hsbc
