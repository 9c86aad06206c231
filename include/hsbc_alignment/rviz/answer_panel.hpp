#pragma once
// rviz panel for answering preference queries: shows the oldest pending query whose clip is ready (id, round,
// disagreement, pending and answered counts; the clip itself plays in an Image display of /clip_renderer/image),
// four buttons -- First better, Second better, Equal, Can't tell -- with keyboard shortcuts 1, 2, E, S (while the
// panel has focus), and calls the preference server's ~answer service, showing its message when it refuses.
// Settings kept in the .rviz file: Server (default preference_server), Answerer (default $USER), Wait for clips.
#ifndef Q_MOC_RUN
#include <ros/ros.h>
#include <rviz/panel.h>

#include <hsbc_alignment/ClipList.h>
#include <hsbc_alignment/PendingQueries.h>
#endif

#include <map>
#include <set>

class QCheckBox;
class QLabel;
class QLineEdit;
class QPushButton;

namespace hsbc_rviz {

class AnswerPanel : public rviz::Panel {
  Q_OBJECT
 public:
  explicit AnswerPanel(QWidget* parent = nullptr);
  void load(const rviz::Config& config) override;
  void save(rviz::Config config) const override;

 private Q_SLOTS:
  void answer(int code);
  void reconnect();
  void refresh();

 private:
  void on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m);
  void on_ready(const hsbc_alignment::ClipList::ConstPtr& m);

  ros::NodeHandle nh_;
  ros::Subscriber pending_sub_, ready_sub_;
  QLineEdit* server_edit_;
  QLineEdit* answerer_edit_;
  QCheckBox* wait_clips_;
  QLabel* query_label_;
  QLabel* progress_label_;
  QLabel* message_label_;
  QPushButton* buttons_[4];
  struct Shown {
    int round = 0;
    double disagreement = 0;
  };
  std::map<int64_t, Shown> pending_;   // the server's pending queries
  std::set<int64_t> clips_;            // pending queries whose clips are ready
  bool heard_clips_ = false;           // a clip renderer publishes
  std::set<int64_t> skipped_;          // "can't tell" here: not shown again
  int64_t current_ = -1;
  int answered_ = 0;
};

}  // namespace hsbc_rviz
