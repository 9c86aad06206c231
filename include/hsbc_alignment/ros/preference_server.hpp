#pragma once
// The preference server node: holds the pending queries of a session and takes answers from anyone (a person, a
// labelling script, the synthetic teacher) through one service. Every query and answer is in the session's
// preference dataset on disk before the call returns. Callbacks never wait for a human: the learner submits and
// later hears the answers on ~answers.
//   services  ~submit (SubmitQueries), ~pending (ListPending), ~answer (AnswerQuery), ~get_answers (GetAnswers: the
//             accepted answers to given ids, for a learner that missed some on ~answers)
//   topics    ~pending_queries (PendingQueries, latched), ~answers (Answer, every accepted answer), ~queries (Query,
//             every accepted submission): ~queries and ~answers are the dataset as a stream
//   params    ~dataset (path, required), ~sync (bool, fdatasync every record; default false),
//             ~bag (path; the dataset also written to this bag as it grows, the ~queries and ~answers messages
//             (learn.launch bag:=...); a bag replays like the dataset file, see dataset_bag.hpp),
//             ~publish_period (s, default 0.05: pending_queries at most this often), ~expiry_period (s, default 0.5)
#include <ros/ros.h>

#include <memory>
#include <mutex>
#include <vector>

#include <hsbc_alignment/AnswerQuery.h>
#include <hsbc_alignment/GetAnswers.h>
#include <hsbc_alignment/ListPending.h>
#include <hsbc_alignment/SubmitQueries.h>

#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/ros/dataset_bag.hpp"

namespace hsbc_ros {

class PreferenceServer {
 public:
  /// Throws std::invalid_argument for a bad parameter, std::runtime_error for a dataset that cannot be opened.
  PreferenceServer(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  bool on_submit(hsbc_alignment::SubmitQueries::Request& req, hsbc_alignment::SubmitQueries::Response& res);
  bool on_pending(hsbc_alignment::ListPending::Request& req, hsbc_alignment::ListPending::Response& res);
  bool on_answer(hsbc_alignment::AnswerQuery::Request& req, hsbc_alignment::AnswerQuery::Response& res);
  bool on_get_answers(hsbc_alignment::GetAnswers::Request& req, hsbc_alignment::GetAnswers::Response& res);
  void on_timer(const ros::TimerEvent&);
  void publish_pending_locked();
  template <class Msg>
  void write_bag(const Msg& m);  // to ~bag, if set

  ros::NodeHandle pnh_;
  std::mutex mu_;
  std::unique_ptr<hsbc::PreferenceStore> store_;
  std::unique_ptr<DatasetBagWriter> bag_;
  ros::ServiceServer submit_srv_, pending_srv_, answer_srv_, get_answers_srv_;
  ros::Publisher pending_pub_, answers_pub_, queries_pub_;
  ros::Timer timer_;
  bool dirty_ = true;
  std::vector<int64_t> expired_since_publish_;
  double publish_period_ = 0.05, expiry_period_ = 0.5;
  ros::WallTime last_publish_, last_expiry_;
};

}  // namespace hsbc_ros
