#include "hsbc_alignment/ros/preference_server.hpp"

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/PendingQueries.h>

#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/dataset_bag.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

PreferenceServer::PreferenceServer(ros::NodeHandle nh, ros::NodeHandle pnh) : pnh_(pnh) {
  const std::string path = required_param<std::string>(pnh, "dataset");
  const bool sync = param_or<bool>(pnh, "sync", false);
  publish_period_ = param_or<double>(pnh, "publish_period", 0.05);
  expiry_period_ = param_or<double>(pnh, "expiry_period", 0.5);
  if (!(publish_period_ > 0)) throw std::invalid_argument("parameter " + pnh.resolveName("publish_period") + " must be > 0");
  if (!(expiry_period_ > 0)) throw std::invalid_argument("parameter " + pnh.resolveName("expiry_period") + " must be > 0");
  store_ = std::make_unique<hsbc::PreferenceStore>(path, sync);
  const std::string bag = param_or<std::string>(pnh, "bag", "");
  if (!bag.empty()) {
    bag_ = std::make_unique<DatasetBagWriter>(bag, pnh.getNamespace());
    bag_->write(hsbc::read_dataset(path));  // what the dataset held already (a resumed session)
  }
  pending_pub_ = pnh.advertise<hsbc_alignment::PendingQueries>("pending_queries", 1, /*latch=*/true);
  answers_pub_ = pnh.advertise<hsbc_alignment::Answer>("answers", 1000);
  queries_pub_ = pnh.advertise<hsbc_alignment::Query>("queries", 1000);
  submit_srv_ = pnh.advertiseService("submit", &PreferenceServer::on_submit, this);
  pending_srv_ = pnh.advertiseService("pending", &PreferenceServer::on_pending, this);
  answer_srv_ = pnh.advertiseService("answer", &PreferenceServer::on_answer, this);
  get_answers_srv_ = pnh.advertiseService("get_answers", &PreferenceServer::on_get_answers, this);
  {
    std::lock_guard<std::mutex> lk(mu_);
    publish_pending_locked();
  }
  timer_ = pnh.createTimer(ros::Duration(std::min(publish_period_, expiry_period_)), &PreferenceServer::on_timer, this);
  ROS_INFO("preference_server: dataset %s (%zu answered, %zu pending)%s%s", path.c_str(), store_->answered_count(),
           store_->pending().size(), sync ? ", fdatasync on every record" : "", bag.empty() ? "" : (", bag " + bag).c_str());
}

bool PreferenceServer::on_submit(hsbc_alignment::SubmitQueries::Request& req, hsbc_alignment::SubmitQueries::Response& res) {
  std::vector<hsbc::Query> qs;
  try {
    for (const auto& m : req.queries) qs.push_back(from_msg(m));
  } catch (const std::exception& e) {
    res.success = false;
    res.message = std::string("refused: ") + e.what();
    ROS_WARN("preference_server: submit %s", res.message.c_str());
    return true;
  }
  std::lock_guard<std::mutex> lk(mu_);
  try {
    const auto r = store_->submit(qs, req.group, ros::Time::now().toSec(), req.ttl);
    res.success = r.ok;
    res.message = r.message;
  } catch (const std::exception& e) {  // the disk refused: nothing was acknowledged
    res.success = false;
    res.message = e.what();
    ROS_ERROR("preference_server: %s", e.what());
  }
  if (res.success) {
    dirty_ = true;
    for (const auto& q : qs)  // the dataset as a stream; the dataset file has them already
      if (const hsbc::PendingQuery* p = store_->find_pending(q.id)) {
        const hsbc_alignment::Query m = to_msg(*p);
        queries_pub_.publish(m);
        write_bag(m);
      }
  }
  return true;
}

template <class Msg>
void PreferenceServer::write_bag(const Msg& m) {
  if (!bag_) return;
  try {
    bag_->write(m);
  } catch (const std::exception& e) {  // the dataset file has the record: the bag is a copy, the session goes on
    ROS_ERROR_THROTTLE(10, "preference_server: %s", e.what());
  }
}

bool PreferenceServer::on_pending(hsbc_alignment::ListPending::Request& req, hsbc_alignment::ListPending::Response& res) {
  std::lock_guard<std::mutex> lk(mu_);
  for (const auto* p : store_->pending()) {
    res.headers.push_back(to_header_msg(*p));
    if (req.with_segments) res.queries.push_back(to_msg(*p));
  }
  return true;
}

bool PreferenceServer::on_answer(hsbc_alignment::AnswerQuery::Request& req, hsbc_alignment::AnswerQuery::Response& res) {
  hsbc::Answer a;
  if (!from_answer_code(req.answer, a)) {
    res.success = false;
    res.message = "invalid answer value " + std::to_string(req.answer) + " (FIRST=0, SECOND=1, EQUAL=2, SKIP=3)";
    return true;
  }
  std::lock_guard<std::mutex> lk(mu_);
  const ros::Time now = ros::Time::now();
  try {
    const auto r = store_->answer(req.query_id, a, req.answerer, now.toSec());
    res.success = r.ok;
    res.message = r.message;
  } catch (const std::exception& e) {
    res.success = false;
    res.message = e.what();
    ROS_ERROR("preference_server: %s", e.what());
  }
  if (res.success) {
    hsbc_alignment::Answer m;
    m.query_id = req.query_id;
    m.answer = req.answer;
    m.answerer = req.answerer;
    m.stamp = now;
    answers_pub_.publish(m);
    write_bag(m);
    dirty_ = true;
  }
  return true;
}

bool PreferenceServer::on_get_answers(hsbc_alignment::GetAnswers::Request& req, hsbc_alignment::GetAnswers::Response& res) {
  std::lock_guard<std::mutex> lk(mu_);
  const ros::Time now = ros::Time::now();
  for (int64_t id : req.query_ids)
    if (const auto* a = store_->find_answer(id)) {
      hsbc_alignment::Answer m;
      m.query_id = id;
      m.answer = to_answer_code(a->answer);
      m.answerer = a->answerer;
      m.stamp = now;
      res.answers.push_back(m);
    }
  return true;
}

void PreferenceServer::on_timer(const ros::TimerEvent&) {
  std::lock_guard<std::mutex> lk(mu_);
  const ros::WallTime now = ros::WallTime::now();
  if ((now - last_expiry_).toSec() >= expiry_period_) {
    last_expiry_ = now;
    try {
      for (int64_t id : store_->expire(ros::Time::now().toSec())) {
        expired_since_publish_.push_back(id);
        dirty_ = true;
      }
    } catch (const std::exception& e) {
      ROS_ERROR_THROTTLE(5, "preference_server: %s", e.what());
    }
  }
  if (dirty_ && (now - last_publish_).toSec() >= publish_period_) publish_pending_locked();
}

void PreferenceServer::publish_pending_locked() {
  hsbc_alignment::PendingQueries m;
  m.stamp = ros::Time::now();
  for (const auto* p : store_->pending()) m.queries.push_back(to_msg(*p));
  m.expired = expired_since_publish_;
  expired_since_publish_.clear();
  pending_pub_.publish(m);
  dirty_ = false;
  last_publish_ = ros::WallTime::now();
}

}  // namespace hsbc_ros
