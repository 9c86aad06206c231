#pragma once
// The synthetic teacher node: answers pending queries through the same answer service a person uses, with the
// core's teachers. Queries are answered group by group (a group = the queries the learner submitted together, in
// id order), so a teacher seeded like the session executable's gives the same answers.
//   subscribes  <server>/pending_queries
//   calls       <server>/answer
//   params      ~teacher (spec, required, e.g. "flips:2" or "stoc:5+mistake:0.2"), ~seed (the session's seed,
//               default 1), ~delay (s per group before answering, default 0), ~server (default "preference_server"),
//               ~answerer (default "teacher:<spec>"), ~limit (answer only the first this many queries, then leave
//               the rest to people: the paper's protocol of simulated labels first; default 0: no limit),
//               ~session_status (the learner's status topic, e.g. /learner/status: no answer is given before the
//               learner has accepted the session there, so a learner that refuses, e.g. a resume with other
//               settings, leaves a dataset's pending queries unanswered; default "": answer at once)
// The teacher keeps its answer stream's state (the generator, the returns seen, the answers of the batch it is
// giving) in the parameter ~state, and in the file ~state_file if set (learn.launch: <session_dir>/teacher.state),
// before it sends a batch's answers. Started again after a kill (HSBC_RESPAWN set, see scripts/respawn_node.py), it
// takes the state back from ~state (from ~state_file when a master started again has lost it); started with ~resume
// true (a session resumed after the whole launch stopped), from ~state_file. Another spec's or seed's is refused.
// Either way it sends the rest of that batch's answers as they were and continues the stream, so the session's
// labels are those of an uninterrupted one. Started otherwise, it clears a stale ~state.
#include <ros/ros.h>

#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <set>

#include <hsbc_alignment/PendingQueries.h>

#include "hsbc_alignment/core/teacher.hpp"

namespace hsbc_ros {

class SyntheticTeacher {
 public:
  SyntheticTeacher(ros::NodeHandle nh, ros::NodeHandle pnh);
  long answered() const { return answered_; }

 private:
  void on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m);
  void on_timer(const ros::TimerEvent&);
  void save_state(const std::vector<std::pair<int64_t, hsbc::Answer>>& batch);
  void restore(const std::string& state, const std::string& source);  // save_state's text; source names it in errors

  std::unique_ptr<hsbc::Teacher> teacher_;
  std::string answerer_;
  double delay_ = 0;
  ros::Subscriber sub_, status_sub_;
  std::atomic<bool> session_open_{true};  // false until the learner's status says it runs the session
  ros::ServiceClient answer_client_;
  ros::Timer timer_;
  std::mutex mu_;
  std::map<int64_t, std::map<int64_t, hsbc::Query>> groups_;  // group -> id -> query, not yet answered
  std::map<int64_t, ros::WallTime> first_seen_;
  std::set<int64_t> done_;                                     // ids answered (or refused) already
  std::deque<std::pair<int64_t, hsbc::Answer>> retry_;          // answers the server could not be reached for
  std::map<int64_t, hsbc::Answer> restored_;                   // a restarted teacher: the interrupted batch's answers
  ros::NodeHandle pnh_;
  std::string state_file_;
  std::string identity_;  // "teacher <spec> seed <seed>": the first line of its state, checked on restore
  long answered_ = 0;
  int limit_ = 0, taken_ = 0;
  bool said_limit_ = false;
};

}  // namespace hsbc_ros
