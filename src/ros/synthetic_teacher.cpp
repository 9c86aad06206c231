#include "hsbc_alignment/ros/synthetic_teacher.hpp"

#include <hsbc_alignment/AnswerQuery.h>
#include <hsbc_alignment/LearningStatus.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <sstream>

#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

SyntheticTeacher::SyntheticTeacher(ros::NodeHandle nh, ros::NodeHandle pnh) : pnh_(pnh) {
  const std::string spec = required_param<std::string>(pnh, "teacher");
  const int seed = param_or<int>(pnh, "seed", 1);
  if (seed < 0) throw std::invalid_argument("parameter " + pnh.resolveName("seed") + " must be >= 0");
  delay_ = param_or<double>(pnh, "delay", 0.0);
  if (!(delay_ >= 0)) throw std::invalid_argument("parameter " + pnh.resolveName("delay") + " must be >= 0");
  const std::string server = param_or<std::string>(pnh, "server", "preference_server");
  answerer_ = param_or<std::string>(pnh, "answerer", "teacher:" + spec);
  limit_ = param_or<int>(pnh, "limit", 0);
  if (limit_ < 0) throw std::invalid_argument("parameter " + pnh.resolveName("limit") + " must be >= 0");
  identity_ = "teacher " + spec + " seed " + std::to_string(seed);
  try {
    teacher_ = std::make_unique<hsbc::Teacher>(spec, hsbc::Session::teacher_seed(static_cast<uint64_t>(seed)));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("parameter " + pnh.resolveName("teacher") + ": " + e.what());
  }
  state_file_ = param_or<std::string>(pnh, "state_file", "");
  const bool resume = param_or<bool>(pnh, "resume", false);
  const char* respawn = std::getenv("HSBC_RESPAWN");
  const bool restarted = respawn != nullptr && *respawn != '\0';
  std::string state;
  auto read_file = [&]() {
    std::ifstream in(state_file_);
    if (state_file_.empty() || !in) return false;
    state.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    restore(state, "'" + state_file_ + "' (parameter " + pnh.resolveName("state_file") + ")");
    return true;
  };
  if (restarted && pnh.getParam("state", state)) {
    restore(state, "parameter " + pnh.resolveName("state"));
    ROS_WARN("synthetic_teacher: started again after it was killed (restart %s): answer stream restored (%d answers "
             "given, %zu of the interrupted batch kept)", respawn, taken_, restored_.size());
  } else if (restarted && read_file()) {  // a master started again has lost ~state
    ROS_WARN("synthetic_teacher: started again after it was killed (restart %s): answer stream restored from %s (%d "
             "answers given, %zu of the interrupted batch kept)", respawn, state_file_.c_str(), taken_, restored_.size());
  } else {
    pnh.deleteParam("state");  // a stale state of an earlier launch on the same master
    if (resume && read_file()) {
      ROS_INFO("synthetic_teacher: resuming: answer stream restored from %s (%d answers given, %zu of the last "
               "batch kept)", state_file_.c_str(), taken_, restored_.size());
    } else if (resume && !state_file_.empty()) {
      ROS_WARN("synthetic_teacher: resuming, but no %s: the answer stream starts from the beginning, so the "
               "session's further labels will not be an uninterrupted session's%s",
               state_file_.c_str(), limit_ > 0 ? " and this teacher gives its ~limit of answers again" : "");
    }
  }
  answer_client_ = nh.serviceClient<hsbc_alignment::AnswerQuery>(server + "/answer", /*persistent=*/true);
  const std::string status = param_or<std::string>(pnh, "session_status", "");
  if (!status.empty()) {
    session_open_ = false;
    status_sub_ = nh.subscribe<hsbc_alignment::LearningStatus>(
        status, 1, [this](const hsbc_alignment::LearningStatus::ConstPtr& m) {
          if (m->state != "failed") session_open_ = true;
        });
  }
  sub_ = nh.subscribe(server + "/pending_queries", 10, &SyntheticTeacher::on_pending, this);
  timer_ = nh.createTimer(ros::Duration(0.01), &SyntheticTeacher::on_timer, this);
  ROS_INFO("synthetic_teacher: %s (seed %d, delay %.2fs) answering %s", spec.c_str(), seed, delay_, server.c_str());
}

void SyntheticTeacher::on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m) {
  std::lock_guard<std::mutex> lk(mu_);
  for (const auto& qm : m->queries) {
    if (done_.count(qm.id)) continue;
    auto& g = groups_[qm.group];
    if (g.count(qm.id)) continue;
    try {
      g.emplace(qm.id, from_msg(qm));
    } catch (const std::exception& e) {
      ROS_WARN("synthetic_teacher: query %lld ignored: %s", static_cast<long long>(qm.id), e.what());
      done_.insert(qm.id);
      continue;
    }
    if (!first_seen_.count(qm.group)) first_seen_[qm.group] = ros::WallTime::now();
  }
}

void SyntheticTeacher::restore(const std::string& state, const std::string& source) {
  std::istringstream in(state);
  std::string line, word;
  std::getline(in, line);
  if (line != identity_)  // another teacher's or seed's stream would give other answers without a word
    throw std::invalid_argument(source + " is the answer stream of '" + line + "', not of this '" + identity_ + "'");
  std::getline(in, line);
  try {
    teacher_->restore_state(line);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source + ": " + e.what());
  }
  in >> word >> taken_;
  if (word != "taken" || taken_ < 0) throw std::invalid_argument(source + ": no 'taken N'");
  in >> word;
  if (word != "answers") throw std::invalid_argument(source + ": no 'answers' line");
  for (long long id; in >> id;) {
    int code = -1;
    hsbc::Answer a;
    in >> code;
    if (!in || code < 0 || !from_answer_code(static_cast<uint8_t>(code), a))
      throw std::invalid_argument(source + ": bad answer of query " + std::to_string(id));
    restored_[id] = a;
  }
  if (!in.eof()) throw std::invalid_argument(source + ": malformed answers line");
}

void SyntheticTeacher::save_state(const std::vector<std::pair<int64_t, hsbc::Answer>>& batch) {
  std::ostringstream os;
  os << identity_ << '\n' << teacher_->save_state() << "\ntaken " << taken_ << "\nanswers";
  for (const auto& kv : batch) os << ' ' << kv.first << ' ' << static_cast<int>(to_answer_code(kv.second));
  pnh_.setParam("state", os.str());
  if (state_file_.empty()) return;
  os << '\n';
  try {
    hsbc::write_file_atomically(state_file_, os.str());
  } catch (const std::runtime_error& e) {  // the session goes on; a resume after a full stop then says it has none
    std::remove(state_file_.c_str());
    ROS_WARN_THROTTLE(60, "synthetic_teacher: %s: a resumed session will not continue this answer stream", e.what());
  }
}

void SyntheticTeacher::on_timer(const ros::TimerEvent&) {
  // answers whose call failed go first, in order; then the oldest group (the teacher's random stream then follows
  // the learner's order)
  if (!session_open_) {  // the learner has not taken the session up (yet): its queries are not ours to answer
    ROS_INFO_ONCE("synthetic_teacher: waiting for the learner to accept the session before answering");
    return;
  }
  std::deque<std::pair<int64_t, hsbc::Answer>> todo;
  todo.swap(retry_);
  if (todo.empty()) {
    std::vector<hsbc::Query> batch;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (groups_.empty()) return;
      auto it = groups_.begin();
      if ((ros::WallTime::now() - first_seen_[it->first]).toSec() < delay_) return;
      for (auto& kv : it->second) {
        auto r = restored_.find(kv.first);
        if (r != restored_.end()) {  // answered before the restart: the same answer again (the server may have it)
          todo.emplace_back(kv.first, r->second);
          done_.insert(kv.first);
          restored_.erase(r);
          continue;
        }
        if (limit_ > 0 && taken_ >= limit_) {  // the rest is for people
          if (!said_limit_) ROS_INFO("synthetic_teacher: gave its %d answers; the rest are left to people", limit_);
          said_limit_ = true;
          done_.insert(kv.first);
          continue;
        }
        ++taken_;
        batch.push_back(std::move(kv.second));
      }
      first_seen_.erase(it->first);
      groups_.erase(it);
      for (const auto& q : batch) done_.insert(q.id);
      if (batch.empty() && todo.empty()) return;
    }
    if (!batch.empty()) {
      try {
        const auto answers = teacher_->answer(batch);
        std::vector<std::pair<int64_t, hsbc::Answer>> given;
        for (size_t i = 0; i < batch.size(); ++i) given.emplace_back(batch[i].id, answers[i]);
        save_state(given);  // before any is sent: a restart sends the rest of these, not new draws
        todo.insert(todo.end(), given.begin(), given.end());
      } catch (const std::exception& e) {
        ROS_ERROR("synthetic_teacher: cannot answer: %s", e.what());
        return;
      }
    }
  }
  while (!todo.empty()) {
    hsbc_alignment::AnswerQuery srv;
    srv.request.query_id = todo.front().first;
    srv.request.answer = to_answer_code(todo.front().second);
    srv.request.answerer = answerer_;
    if (!answer_client_.call(srv)) {
      ROS_ERROR_THROTTLE(5, "synthetic_teacher: answer service %s unavailable; will retry", answer_client_.getService().c_str());
      // a persistent client keeps its broken link (a server that was restarted): a new one looks the server up again
      answer_client_ = ros::NodeHandle().serviceClient<hsbc_alignment::AnswerQuery>(answer_client_.getService(), true);
      retry_ = std::move(todo);
      return;
    }
    if (!srv.response.success)
      ROS_WARN("synthetic_teacher: query %lld: %s", static_cast<long long>(srv.request.query_id), srv.response.message.c_str());
    else
      ++answered_;
    todo.pop_front();
  }
}

}  // namespace hsbc_ros
