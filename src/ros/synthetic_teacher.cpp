#include "hsbc_alignment/ros/synthetic_teacher.hpp"

#include <hsbc_alignment/AnswerQuery.h>

#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

SyntheticTeacher::SyntheticTeacher(ros::NodeHandle nh, ros::NodeHandle pnh) {
  const std::string spec = required_param<std::string>(pnh, "teacher");
  const int seed = param_or<int>(pnh, "seed", 1);
  if (seed < 0) throw std::invalid_argument("parameter " + pnh.resolveName("seed") + " must be >= 0");
  delay_ = param_or<double>(pnh, "delay", 0.0);
  if (!(delay_ >= 0)) throw std::invalid_argument("parameter " + pnh.resolveName("delay") + " must be >= 0");
  const std::string server = param_or<std::string>(pnh, "server", "preference_server");
  answerer_ = param_or<std::string>(pnh, "answerer", "teacher:" + spec);
  limit_ = param_or<int>(pnh, "limit", 0);
  if (limit_ < 0) throw std::invalid_argument("parameter " + pnh.resolveName("limit") + " must be >= 0");
  try {
    teacher_ = std::make_unique<hsbc::Teacher>(spec, hsbc::Session::teacher_seed(static_cast<uint64_t>(seed)));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("parameter " + pnh.resolveName("teacher") + ": " + e.what());
  }
  answer_client_ = nh.serviceClient<hsbc_alignment::AnswerQuery>(server + "/answer", /*persistent=*/true);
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

void SyntheticTeacher::on_timer(const ros::TimerEvent&) {
  // answers whose call failed go first, in order; then the oldest group (the teacher's random stream then follows
  // the learner's order)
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
      if (batch.empty()) return;
    }
    try {
      const auto answers = teacher_->answer(batch);
      for (size_t i = 0; i < batch.size(); ++i) todo.emplace_back(batch[i].id, answers[i]);
    } catch (const std::exception& e) {
      ROS_ERROR("synthetic_teacher: cannot answer: %s", e.what());
      return;
    }
  }
  while (!todo.empty()) {
    hsbc_alignment::AnswerQuery srv;
    srv.request.query_id = todo.front().first;
    srv.request.answer = to_answer_code(todo.front().second);
    srv.request.answerer = answerer_;
    if (!answer_client_.isValid())
      answer_client_ = ros::NodeHandle().serviceClient<hsbc_alignment::AnswerQuery>(answer_client_.getService(), true);
    if (!answer_client_.call(srv)) {
      ROS_ERROR_THROTTLE(5, "synthetic_teacher: answer service %s unavailable; will retry", answer_client_.getService().c_str());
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
