#include "hsbc_alignment/ros/learner_node.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include <hsbc_alignment/GetAnswers.h>
#include <hsbc_alignment/SubmitQueries.h>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/dataset_bag.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"
#include "hsbc_alignment/render/offscreen_renderer.hpp"

namespace hsbc_ros {

namespace {
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Whether the master lists a subscriber, other than this node, on every topic.
bool topics_subscribed(const std::vector<std::string>& topics) {
  XmlRpc::XmlRpcValue args, result, payload;
  args[0] = ros::this_node::getName();
  if (!ros::master::execute("getSystemState", args, result, payload, false)) return false;
  const XmlRpc::XmlRpcValue& subs = payload[1];
  for (const auto& t : topics) {
    bool found = false;
    for (int i = 0; i < subs.size() && !found; ++i) {
      if (static_cast<std::string>(subs[i][0]) != t) continue;
      for (int j = 0; j < subs[i][1].size(); ++j)
        if (static_cast<std::string>(subs[i][1][j]) != ros::this_node::getName()) found = true;
    }
    if (!found) return false;
  }
  return true;
}
}  // namespace

std::string resume_relevant_args(const std::string& learner_args) {
  std::istringstream in(learner_args);
  std::string out;
  for (std::string line; std::getline(in, line);) {
    const std::string key = line.substr(0, line.find('='));
    const std::string task_key = "task_overrides.";
    const std::string setting = key.rfind(task_key, 0) == 0 ? "task." + key.substr(task_key.size()) : key;
    if (hsbc::resume_may_change(setting)) continue;
    out += line + "\n";
  }
  return out;
}

LearnerNode::LearnerNode(ros::NodeHandle nh, ros::NodeHandle pnh) : nh_(nh), pnh_(pnh) {
  const std::string config_dir = hsbc::default_config_dir();
  const std::string config = param_or<std::string>(pnh, "config", config_dir + "/session.yaml");
  std::vector<std::string> overrides = split_overrides(param_or<std::string>(pnh, "args", ""), pnh.resolveName("args"));
  const std::string dir = param_or<std::string>(pnh, "session_dir", "");
  if (!dir.empty()) overrides.push_back("output_dir=" + dir);
  server_ = param_or<std::string>(pnh, "server", "preference_server");
  ttl_ = param_or<double>(pnh, "ttl", 0.0);
  if (!(ttl_ >= 0)) throw std::invalid_argument("parameter " + pnh.resolveName("ttl") + " must be >= 0");
  bool resume = param_or<bool>(pnh, "resume", false);
  const int resume_rounds = param_or<int>(pnh, "resume_rounds", 0);  // a resumed session's length, set anew (0: its own)
  if (resume_rounds < 0) throw std::invalid_argument("parameter " + pnh.resolveName("resume_rounds") + " must be >= 0");
  answer_resync_ = param_or<double>(pnh, "answer_resync", 2.0);
  if (!(answer_resync_ > 0)) throw std::invalid_argument("parameter " + pnh.resolveName("answer_resync") + " must be > 0");
  wait_for_recorder_ = param_or<bool>(pnh, "wait_for_recorder", false);
  replay_path_ = param_or<std::string>(pnh, "replay", "");
  const char* respawn = std::getenv("HSBC_RESPAWN");  // set by scripts/respawn_node.py when it restarts this node
  const bool respawned = respawn != nullptr && *respawn != '\0';
  if (respawned && replay_path_.empty() && !resume) {
    ROS_WARN("learner: started again after it was killed (restart %s): resuming the session", respawn);
    resume = true;
  }
  if (resume_rounds > 0 && !resume)
    throw std::invalid_argument("parameter ~resume_rounds sets a resumed session's length: it needs ~resume (resume:=true)");
  if (!replay_path_.empty()) {
    if (resume) throw std::invalid_argument("parameters ~replay and ~resume exclude each other");
    replay_ = hsbc::recorded_rounds(is_bag_path(replay_path_) ? read_dataset_bag(replay_path_) : hsbc::read_dataset(replay_path_));
    if (replay_.empty()) throw std::invalid_argument("parameter ~replay: '" + replay_path_ + "' holds no answer");
    overrides.push_back("rounds=" + std::to_string(replay_.size()));
    overrides.push_back("teacher=none");  // the answers are the dataset's
  }
  std::vector<std::string> planner_actions;  // read before any file is touched
  const int n_planners = param_or<int>(pnh, "planners", 0);
  if (n_planners < 0) throw std::invalid_argument("parameter " + pnh.resolveName("planners") + " must be >= 0");
  for (int i = 1; i <= n_planners; ++i) planner_actions.push_back("planner_" + std::to_string(i) + "/plan");
  {
    std::istringstream names(param_or<std::string>(pnh, "planner_names", ""));
    std::vector<std::string> given;
    for (std::string n; names >> n;) given.push_back(n);
    if (!given.empty()) planner_actions = given;
  }
  const double planner_wait = param_or<double>(pnh, "planner_wait", 60.0);
  if (!(planner_wait > 0)) throw std::invalid_argument("parameter " + pnh.resolveName("planner_wait") + " must be > 0");
  cfg_ = hsbc::load_session(config, overrides, config_dir);  // names the bad key and the file
  if (resume && cfg_.output_dir.empty()) throw std::invalid_argument("parameter ~resume needs a session_dir");
  std::string settings_text;  // learner_args.txt: the session's settings, kept so that a resume continues it
  if (!cfg_.output_dir.empty()) {
    // the settings of the session, kept so that a resume continues the same session
    std::ostringstream settings;
    settings << "config " << config << "\n";
    for (const auto& o : overrides) settings << o << "\n";
    const std::string settings_path = cfg_.output_dir + "/learner_args.txt";
    if (!resume && !respawned && hsbc::Session::holds_session(cfg_.output_dir))  // a replay restarts from scratch
      throw std::invalid_argument("session_dir '" + cfg_.output_dir +
                                  "' already holds a session (rounds.csv); resume it (resume:=true) or choose another directory");
    // a resume the user asked for needs a session there (a learner started again by respawn_node.py, killed before
    // its session began, starts it)
    if (resume && !respawned && !hsbc::Session::holds_session(cfg_.output_dir))
      throw std::invalid_argument("~resume: session_dir '" + cfg_.output_dir + "' holds no session to resume (no " +
                                  "checkpoint.bin, no rounds.csv): start it without resume:=true, or name the directory it "
                                  "ran in");
    // With a checkpoint, Session::resume compares the settings it holds (only the evaluation's may change); without
    // one (killed in the first round) the arguments are all there is to compare, but for those a resume may change
    // (hsbc::resume_may_change).
    if (resume && !hsbc::Session::has_checkpoint(cfg_.output_dir)) {
      std::ifstream in(settings_path);
      std::stringstream before;
      before << in.rdbuf();
      if (in && resume_relevant_args(before.str()) != resume_relevant_args(settings.str()))
        throw std::invalid_argument("~resume: the settings differ from the session's: start it again with the launch "
                                    "arguments it was started with (task:=, teacher:=, args:=, ...; threads, eval_clip, the evaluation's settings and "
                                    "the directory's spelling may differ) and resume:=true; "
                                    "the session's (" + settings_path + "):\n" + before.str() + "now:\n" + settings.str());
    }
    settings_text = settings.str();
  }
  std::string resumed;
  if (resume) {  // from the checkpoint; the open round takes the dataset's answers to its queries
    session_ = hsbc::Session::resume(cfg_, &resumed, resume_rounds);  // a refused checkpoint: the exception names the reason
    cfg_.rounds = session_->config().rounds;  // resume_rounds' when it set them
    const std::string dataset = param_or<std::string>(pnh, "dataset", cfg_.output_dir + "/preferences.log");
    recorded_ = hsbc::RecordedAnswers::read(dataset);
    ROS_INFO("learner: resume: %s; %zu recorded queries in %s, %zu answered", resumed.c_str(), recorded_.queries(),
             dataset.c_str(), recorded_.answered());
  } else {
    session_ = std::make_unique<hsbc::Session>(cfg_);
  }
  if (!settings_text.empty()) {  // once the session has been taken up: a refused resume touches no file
    hsbc::Session::make_output_dir(cfg_.output_dir);
    std::ofstream(cfg_.output_dir + "/learner_args.txt") << settings_text;
  }
  if (!planner_actions.empty()) {
    planners_ = std::make_shared<ActionRolloutProvider>(planner_actions, hsbc::task_fingerprint(session_->task()), planner_wait);
    session_->set_rollout_provider(planners_);
    for (const auto& a : planner_actions) status_.planners.push_back(nh.resolveName(a));
    status_.planner_rollouts.assign(planner_actions.size(), 0);
  }

  status_.task = cfg_.task.name;
  status_.method = cfg_.method;
  status_.rounds = cfg_.rounds;
  status_.members = cfg_.members;
  status_.survivors = cfg_.members;
  status_.last_eval_return = kNaN;
  status_.oracle_return = kNaN;
  status_.gamma = kNaN;
  status_.noise_estimate = kNaN;
  status_pub_ = pnh.advertise<hsbc_alignment::LearningStatus>("status", 1, true);
  ensemble_pub_ = pnh.advertise<hsbc_alignment::RewardEnsemble>("ensemble", 1, true);
  status_srv_ = pnh.advertiseService("get_status", &LearnerNode::on_get_status, this);
  pause_srv_ = pnh.advertiseService("pause", &LearnerNode::on_pause, this);
  save_srv_ = pnh.advertiseService("save", &LearnerNode::on_save, this);
  answers_sub_ = nh.subscribe(server_ + "/answers", 1000, &LearnerNode::on_answer, this);
  pending_sub_ = nh.subscribe(server_ + "/pending_queries", 10, &LearnerNode::on_pending, this);
  submit_client_ = nh.serviceClient<hsbc_alignment::SubmitQueries>(server_ + "/submit", true);
  get_answers_client_ = nh.serviceClient<hsbc_alignment::GetAnswers>(server_ + "/get_answers");
  ensemble_snapshot_ = std::make_unique<hsbc::RewardEnsemble>(session_->learner().ensemble());
  status_.round = session_->rounds_done();
  set_state("starting", (resumed.empty() ? "" : resumed + "; ") + "waiting for " + server_);
}

void LearnerNode::on_answer(const hsbc_alignment::Answer::ConstPtr& m) { queue_answers({*m}); }

void LearnerNode::queue_answers(const std::vector<hsbc_alignment::Answer>& ms) {
  {
    std::lock_guard<std::mutex> lk(ev_mu_);
    for (const auto& m : ms) {
      Event e;
      if (!from_answer_code(m.answer, e.answer)) continue;  // the server never sends one
      e.id = m.query_id;
      e.answerer = m.answerer;
      events_.push_back(std::move(e));
    }
  }
  ev_cv_.notify_one();
}

void LearnerNode::on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m) {
  if (m->expired.empty()) return;
  {
    std::lock_guard<std::mutex> lk(ev_mu_);
    for (int64_t id : m->expired) {
      Event e;
      e.expired = true;
      e.id = id;
      events_.push_back(e);
    }
  }
  ev_cv_.notify_one();
}

bool LearnerNode::on_get_status(hsbc_alignment::GetStatus::Request&, hsbc_alignment::GetStatus::Response& res) {
  std::lock_guard<std::mutex> lk(snap_mu_);
  res.status = status_;
  return true;
}

bool LearnerNode::on_pause(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res) {
  paused_ = req.data;
  res.success = true;
  res.message = req.data ? "pausing before the next round" : "resumed";
  ev_cv_.notify_one();
  return true;
}

bool LearnerNode::on_save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
  res.success = write_ensemble(&res.message);
  return true;
}

bool LearnerNode::write_ensemble(std::string* msg) {
  if (cfg_.output_dir.empty()) {
    *msg = "no session_dir: nothing to save into";
    return false;
  }
  std::lock_guard<std::mutex> lk(snap_mu_);
  const std::string path = cfg_.output_dir + "/ensemble.txt", tmp = path + ".tmp";
  {
    std::ofstream os(tmp);
    ensemble_snapshot_->save(os);
    if (!os) {
      *msg = "cannot write " + tmp;
      return false;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    *msg = "cannot rename " + tmp + " to " + path;
    return false;
  }
  *msg = "saved the ensemble after round " + std::to_string(status_.round) + " to " + path;
  return true;
}

void LearnerNode::set_state(const std::string& state, const std::string& message) {
  hsbc_alignment::LearningStatus s;
  {
    std::lock_guard<std::mutex> lk(snap_mu_);
    status_.state = state;
    status_.message = message;
    status_.stamp = ros::Time::now();
    s = status_;
  }
  status_pub_.publish(s);
}

bool LearnerNode::submit(const std::vector<hsbc::Query>& qs, int64_t group) {
  hsbc_alignment::SubmitQueries srv;
  for (const auto& q : qs) srv.request.queries.push_back(to_msg(q));
  srv.request.group = group;
  srv.request.ttl = ttl_;
  if (!submit_client_.call(srv)) {
    ROS_WARN_THROTTLE(5, "learner: %s/submit unavailable; retrying", server_.c_str());
    // a persistent client keeps its broken link (a server that was restarted): a new one looks the server up again
    submit_client_ = nh_.serviceClient<hsbc_alignment::SubmitQueries>(server_ + "/submit", true);
    return false;
  }
  if (!srv.response.success) throw std::runtime_error("the preference server refused queries: " + srv.response.message);
  return true;
}

void LearnerNode::resync_answers() {
  hsbc_alignment::GetAnswers srv;
  srv.request.query_ids = session_->outstanding_ids();
  if (srv.request.query_ids.empty() || !get_answers_client_.call(srv)) return;  // no server now: the next wait asks again
  if (srv.response.answers.empty()) return;
  queue_answers(srv.response.answers);
  const size_t n = srv.response.answers.size();
  ROS_INFO("learner: %zu answer%s taken from %s/get_answers (not received on %s/answers, e.g. while it connected)", n,
           n == 1 ? "" : "s", server_.c_str(), server_.c_str());
}

void LearnerNode::collect_answers() {
  std::deque<Event> evs;
  {
    std::lock_guard<std::mutex> lk(ev_mu_);
    evs.swap(events_);
  }
  for (const auto& e : evs) {
    if (e.expired) {  // ask it again, same id
      if (const hsbc::Query* q = session_->outstanding_query(e.id)) {
        ROS_INFO("learner: query %lld expired; asking again", static_cast<long long>(e.id));
        while (ros::ok() && !submit({*q}, e.id)) ros::WallDuration(0.2).sleep();
      }
      continue;
    }
    std::string why;
    if (!session_->give_answer(e.id, e.answer, e.answerer, &why))
      ROS_DEBUG("learner: answer to %lld ignored: %s", static_cast<long long>(e.id), why.c_str());
  }
  std::lock_guard<std::mutex> lk(snap_mu_);
  status_.outstanding = static_cast<int>(session_->outstanding_ids().size());
  if (session_->in_round()) {  // the open round's answers so far (publish_round sets the closed round's)
    status_.answered = session_->batch_answered();
    status_.skipped = session_->batch_skipped();
  }
}

void LearnerNode::publish_round(const hsbc::RoundRecord& r) {
  hsbc_alignment::RewardEnsemble em = to_msg(session_->learner().ensemble());
  em.stamp = ros::Time::now();
  em.task = cfg_.task.name;
  em.method = cfg_.method;
  em.round = r.round + 1;
  {
    std::lock_guard<std::mutex> lk(snap_mu_);
    *ensemble_snapshot_ = session_->learner().ensemble();
    status_.round = r.round + 1;
    status_.asked = r.asked;
    status_.answered = r.answered;
    status_.skipped = r.skipped;
    status_.outstanding = 0;
    status_.total_labels = r.total_labels;
    status_.survivors = r.survivors;
    status_.mean_disagreement = r.mean_disagreement;
    status_.label_agreement = r.label_agreement;
    status_.gamma = r.gamma;
    status_.noise_estimate = r.noise_estimate;
    if (std::isfinite(r.eval_return)) status_.last_eval_return = r.eval_return;
    status_.t_rollout = r.t_rollout;
    status_.t_query = r.t_query;
    status_.t_train = r.t_train;
    status_.t_eval = r.t_eval;
    status_.t_round = r.t_round;
    if (planners_) status_.planner_rollouts = planners_->served();
  }
  ensemble_pub_.publish(em);
}

int LearnerNode::run() {
  if (!replay_path_.empty()) {
    ROS_INFO("learner: replaying %zu recorded rounds from %s (%s on %s)", replay_.size(), replay_path_.c_str(),
             cfg_.method.c_str(), cfg_.task.name.c_str());
    try {
      for (const auto& kv : replay_) {
        if (!ros::ok()) return interrupted();
        set_state("replaying", "recorded round " + std::to_string(kv.first));
        const hsbc::RoundRecord r = session_->replay_round(kv.second);
        publish_round(r);
        std::string msg;
        if (!cfg_.output_dir.empty() && !write_ensemble(&msg)) ROS_WARN("learner: %s", msg.c_str());
        ROS_INFO("learner: replayed round %d/%d: %d labels (%d false by the ground truth), survivors %d/%d, train %.2fs",
                 r.round + 1, cfg_.rounds, r.answered, r.false_labels, r.survivors, cfg_.members, r.t_train);
      }
      return finish();
    } catch (const std::exception& e) {
      set_state("failed", e.what());
      ROS_ERROR("learner: %s", e.what());
      return 1;
    }
  }
  // the server first, and the answers topic connected, so that no answer can be published before we listen
  while (ros::ok() && !ros::service::waitForService(server_ + "/submit", ros::Duration(1.0)))
    ROS_INFO_THROTTLE(10, "learner: waiting for %s", server_.c_str());
  while (ros::ok() && answers_sub_.getNumPublishers() == 0) ros::WallDuration(0.05).sleep();
  if (wait_for_recorder_) {  // a rosbag recording the dataset must hear the first query
    const std::vector<std::string> topics{nh_.resolveName(server_ + "/queries"), nh_.resolveName(server_ + "/answers")};
    while (ros::ok() && !topics_subscribed(topics)) {
      ROS_INFO_THROTTLE(5, "learner: waiting for a recorder on %s and %s", topics[0].c_str(), topics[1].c_str());
      ros::WallDuration(0.1).sleep();
    }
    ros::WallDuration(0.5).sleep();  // the server connects to the new subscriber asynchronously
  }
  if (!ros::ok()) return 0;
  if (planners_) ROS_INFO("learner: rollouts planned by %zu planner node(s), %d at a time", planners_->names().size(), cfg_.parallel_rollouts);
  ROS_INFO("learner: %s on %s, teacher answers from %s, %d rounds, session dir '%s'", cfg_.method.c_str(),
           cfg_.task.name.c_str(), server_.c_str(), cfg_.rounds, cfg_.output_dir.c_str());
  try {
    while (ros::ok() && session_->rounds_done() < cfg_.rounds) {
      if (paused_) {
        set_state("paused");
        while (ros::ok() && paused_) {
          std::unique_lock<std::mutex> lk(ev_mu_);
          ev_cv_.wait_for(lk, std::chrono::milliseconds(200));
        }
      }
      set_state("planning", "round " + std::to_string(session_->rounds_done() + 1));
      session_->begin_round();
      {
        std::lock_guard<std::mutex> lk(snap_mu_);
        status_.asked = status_.answered = status_.skipped = 0;
      }
      set_state("asking");
      std::vector<hsbc::Query> unsent;
      ros::WallTime last_news = ros::WallTime::now();
      while (ros::ok()) {
        {
          std::lock_guard<std::mutex> lk(ev_mu_);
          if (!events_.empty()) last_news = ros::WallTime::now();
        }
        collect_answers();
        if (session_->batch_complete()) break;
        if (unsent.empty()) {
          std::vector<hsbc::Query> next = session_->next_queries();
          const size_t n = next.size();
          unsent = recorded_.give(*session_, std::move(next));
          std::lock_guard<std::mutex> lk(snap_mu_);  // those posted before a restart count as asked too
          status_.asked += static_cast<int>(n - unsent.size());
        }
        if (session_->batch_complete()) continue;
        if (!unsent.empty()) {
          if (submit(unsent, unsent.front().id)) {
            std::lock_guard<std::mutex> lk(snap_mu_);
            status_.asked += static_cast<int>(unsent.size());
            unsent.clear();
          } else {
            ros::WallDuration(0.2).sleep();
          }
          continue;
        }
        if ((ros::WallTime::now() - last_news).toSec() >= answer_resync_) {
          resync_answers();
          last_news = ros::WallTime::now();
          continue;
        }
        std::unique_lock<std::mutex> lk(ev_mu_);
        ev_cv_.wait_for(lk, std::chrono::milliseconds(100), [&] { return !events_.empty(); });
      }
      if (!ros::ok()) break;
      set_state("training");
      const hsbc::RoundRecord r = session_->end_round();
      publish_round(r);
      std::string msg;
      if (!cfg_.output_dir.empty() && !write_ensemble(&msg)) ROS_WARN("learner: %s", msg.c_str());
      ROS_INFO("learner: round %d/%d: %d answered (%d skipped), survivors %d/%d, agreement %.3f, train %.2fs, round "
               "%.2fs, session eta %.0fs",
               r.round + 1, cfg_.rounds, r.answered, r.skipped, r.survivors, cfg_.members, r.label_agreement, r.t_train,
               r.t_round, r.eta_seconds);
      set_state("asking");
    }
    if (!ros::ok()) return interrupted();
    return finish();
  } catch (const std::exception& e) {
    if (!ros::ok()) return interrupted();  // planning stops with an exception when ROS shuts down
    set_state("failed", e.what());
    ROS_ERROR("learner: %s", e.what());
    return 1;
  }
}

int LearnerNode::interrupted() {
  const int done = session_->rounds_done();
  std::string where = std::to_string(done) + " of " + std::to_string(cfg_.rounds) + " rounds done";
  if (done >= cfg_.rounds) where = "every round done, stopped in the final evaluation";
  std::string next;
  if (!replay_path_.empty())
    next = "; a replay starts anew, in another session_dir";
  else if (!cfg_.output_dir.empty())
    next = "; the same launch with the same arguments and resume:=true session_dir:=" + cfg_.output_dir +
           " goes on from there, with the answers already given";
  // on stderr: rosconsole prints nothing once ROS has shut down
  std::fprintf(stderr, "[ WARN] learner: stopped by ROS before the %s ended (%s)%s\n",
               replay_path_.empty() ? "session" : "replay", where.c_str(), next.c_str());
  return 0;
}

int LearnerNode::finish() {
  set_state("evaluating");
  const hsbc::SessionSummary s = session_->finish();
  {
    std::lock_guard<std::mutex> lk(snap_mu_);
    status_.last_eval_return = s.learned_return;
    status_.oracle_return = s.oracle_return;
    if (planners_) status_.planner_rollouts = planners_->served();
  }
  char b[240];
  if (s.ground_truth)
    std::snprintf(b, sizeof b, "learned return %.2f, oracle %.2f, pearson %.3f, wall %.1fs", s.learned_return,
                  s.oracle_return, s.pearson, s.wall_seconds);
  else
    std::snprintf(b, sizeof b, "return under the learned reward %.2f (no ground truth), label agreement %.3f, wall %.1fs",
                  s.learned_reward_return, s.label_agreement, s.wall_seconds);
  const auto& rollouts = session_->last_evaluation().rollouts;
  if (cfg_.eval_clip && !cfg_.output_dir.empty() && !rollouts.empty()) {
    std::string why;
    if (!hsbc::write_evaluation_clip(session_->shared_task(), rollouts.front(), cfg_.output_dir + "/evaluation.gif", &why))
      ROS_WARN("learner: no evaluation clip: %s", why.c_str());
  }
  if (!cfg_.output_dir.empty()) {
    std::string why;
    if (!hsbc::write_learning_curve(cfg_.output_dir, &why)) ROS_WARN("learner: no learning_curve.png: %s", why.c_str());
  }
  set_state("done", b);
  ROS_INFO("learner: done: %s", b);
  return 0;
}

}  // namespace hsbc_ros
