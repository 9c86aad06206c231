#pragma once
// The learner node: runs a learning session (HSBC or the BT baseline) with the core's Session, asking its queries
// through the preference server and taking the answers as they come. The session runs in its own thread; ROS
// callbacks only queue answers or read snapshots, so none of them waits for training or for a human.
//   params    ~config (session YAML; default: the package's config/session.yaml), ~args (overrides, the session
//             executable's "key=value ..." syntax, e.g. "task=cartpole teacher=flips:2 seed=3"), ~session_dir
//             (overrides output_dir), ~server (default "preference_server"), ~ttl (s a query stays asked; 0: never),
//             ~resume (bool: continue the session in session_dir after a crash or a kill; also implied when the
//             environment variable HSBC_RESPAWN is set, as scripts/respawn_node.py does when it starts a killed
//             learner again), ~answer_resync (s without news while answers are outstanding before the learner asks
//             the server's ~get_answers for them, so that an answer missed on ~answers is not waited for forever;
//             default 2), ~dataset (the server's
//             dataset; default <session_dir>/preferences.log), ~replay (a recorded preference dataset: learn
//             from its answers, round by round as they were asked, instead of asking; no server needed),
//             ~planners (int, default 0: plan in this process; N: the planner nodes planner_1 .. planner_N, see
//             planner_node.hpp), ~planner_names (space-separated action names, e.g. "robot1/planner/plan
//             robot2/planner/plan": overrides ~planners), ~planner_wait (s without any planner before the session
//             fails; default 60), ~wait_for_recorder (bool: wait until something subscribes to the server's
//             ~queries and ~answers, e.g. rosbag record, before asking; learn.launch sets it with bag:=)
// With planner nodes, each wave of parallel_rollouts rollouts (a session setting) is spread over them; the session
// is the same whichever planner plans what, and the same as with in-process planning.
// Resume continues from the session's checkpoint (hsbc::Session::resume: the state after the last completed
// round, refused with the reason when it is of other settings, truncated or corrupted) and gives the open round
// the dataset's answers to its queries (hsbc::RecordedAnswers) instead of asking again; a query asked but not yet
// answered before the crash is waited for, not asked again. The session's settings are kept in
// <session_dir>/learner_args.txt and must not change across a resume.
//   topics    ~status (LearningStatus, latched, at every stage), ~ensemble (RewardEnsemble, latched, every round)
//   services  ~get_status (GetStatus), ~pause (std_srvs/SetBool: true pauses before the next round), ~save
//             (std_srvs/Trigger: writes the last round's ensemble to <session_dir>/ensemble.txt)
#include <ros/ros.h>
#include <std_srvs/SetBool.h>
#include <std_srvs/Trigger.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/GetStatus.h>
#include <hsbc_alignment/LearningStatus.h>
#include <hsbc_alignment/PendingQueries.h>
#include <hsbc_alignment/RewardEnsemble.h>

#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/ros/action_rollout_provider.hpp"

namespace hsbc_ros {

class LearnerNode {
 public:
  /// Throws std::invalid_argument naming a bad parameter or config key.
  LearnerNode(ros::NodeHandle nh, ros::NodeHandle pnh);
  /// Runs the session to its end (or until ROS shuts down); returns the process exit code.
  int run();

 private:
  struct Event {
    bool expired = false;
    int64_t id = 0;
    hsbc::Answer answer = hsbc::Answer::kFirst;
    std::string answerer;
  };
  void on_answer(const hsbc_alignment::Answer::ConstPtr& m);
  void queue_answers(const std::vector<hsbc_alignment::Answer>& ms);  // as events for the session thread
  void on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m);
  bool on_get_status(hsbc_alignment::GetStatus::Request&, hsbc_alignment::GetStatus::Response& res);
  bool on_pause(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res);
  bool on_save(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res);

  bool submit(const std::vector<hsbc::Query>& qs, int64_t group);
  void resync_answers();  // the server's record of the outstanding queries' answers, queued as events
  void collect_answers();
  int finish();  // final evaluation and summary; the exit code
  int interrupted();  // ROS shut down (Ctrl-C, rosnode kill, a node of the same name) mid-session: says how to go on
  void set_state(const std::string& state, const std::string& message = "");
  void publish_round(const hsbc::RoundRecord& r);
  bool write_ensemble(std::string* msg);

  ros::NodeHandle nh_, pnh_;
  hsbc::SessionConfig cfg_;
  std::unique_ptr<hsbc::Session> session_;
  std::shared_ptr<ActionRolloutProvider> planners_;  // null: in-process planning
  std::string server_;
  double ttl_ = 0;
  bool wait_for_recorder_ = false;
  ros::Subscriber answers_sub_, pending_sub_;
  ros::Publisher status_pub_, ensemble_pub_;
  ros::ServiceServer status_srv_, pause_srv_, save_srv_;
  ros::ServiceClient submit_client_, get_answers_client_;
  double answer_resync_ = 2.0;

  std::mutex ev_mu_;
  std::condition_variable ev_cv_;
  std::deque<Event> events_;
  std::atomic<bool> paused_{false};

  hsbc::RecordedAnswers recorded_;  // resume: the dataset's queries and answers
  std::vector<std::pair<int, std::vector<hsbc::LabeledQuery>>> replay_;  // replay: the recorded answers by round
  std::string replay_path_;

  std::mutex snap_mu_;                        // guards the snapshots read by callbacks
  hsbc_alignment::LearningStatus status_;
  hsbc_alignment::RewardEnsemble ensemble_msg_;
  std::unique_ptr<hsbc::RewardEnsemble> ensemble_snapshot_;
};

/// The lines of a session's learner_args.txt (its config file and overrides, one a line) that a resume without a
/// checkpoint (the session was killed in its first round) must give again: all but `threads=`, `output_dir=` (the
/// directory, however it is named) and the evaluation's settings (hsbc::is_evaluation_setting; as
/// task_overrides.KEY), which a resume may change. With a checkpoint, Session::resume compares the settings.
std::string resume_relevant_args(const std::string& learner_args);

}  // namespace hsbc_ros
