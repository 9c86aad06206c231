#include "hsbc_alignment/rviz/answer_panel.hpp"

#include <QCheckBox>
#include <QGridLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QShortcut>
#include <QVBoxLayout>

#include <cstdlib>

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/AnswerQuery.h>

namespace hsbc_rviz {

namespace {
// flat, distinct colours: people find the buttons at a glance (and UI tests find them on a screenshot)
const char* kStyle[4] = {"background-color: #2e7d32; color: white; font-weight: bold; padding: 8px;",
                         "background-color: #1565c0; color: white; font-weight: bold; padding: 8px;",
                         "background-color: #6a1b9a; color: white; font-weight: bold; padding: 8px;",
                         "background-color: #616161; color: white; font-weight: bold; padding: 8px;"};
const char* kText[4] = {"First better (1)", "Second better (2)", "Equal (E)", "Can't tell (S)"};
const char* kKey[4] = {"1", "2", "E", "S"};
}  // namespace

AnswerPanel::AnswerPanel(QWidget* parent) : rviz::Panel(parent) {
  auto* layout = new QVBoxLayout;
  auto* settings = new QGridLayout;
  settings->addWidget(new QLabel("Server"), 0, 0);
  server_edit_ = new QLineEdit("preference_server");
  settings->addWidget(server_edit_, 0, 1);
  settings->addWidget(new QLabel("Answerer"), 1, 0);
  const char* user = std::getenv("USER");
  answerer_edit_ = new QLineEdit(user && *user ? user : "person");
  settings->addWidget(answerer_edit_, 1, 1);
  wait_clips_ = new QCheckBox("show a query once its clip is ready");
  wait_clips_->setChecked(true);
  settings->addWidget(wait_clips_, 2, 0, 1, 2);
  layout->addLayout(settings);
  query_label_ = new QLabel("no query yet");
  query_label_->setStyleSheet("font-size: 14pt; font-weight: bold;");
  layout->addWidget(query_label_);
  progress_label_ = new QLabel("");
  layout->addWidget(progress_label_);
  auto* row1 = new QHBoxLayout, *row2 = new QHBoxLayout;
  for (int i = 0; i < 4; ++i) {
    buttons_[i] = new QPushButton(kText[i]);
    buttons_[i]->setStyleSheet(kStyle[i]);
    buttons_[i]->setEnabled(false);
    (i < 2 ? row1 : row2)->addWidget(buttons_[i]);
    connect(buttons_[i], &QPushButton::clicked, this, [this, i] { answer(i); });
    auto* sc = new QShortcut(QKeySequence(kKey[i]), this, nullptr, nullptr, Qt::WidgetWithChildrenShortcut);
    connect(sc, &QShortcut::activated, this, [this, i] { answer(i); });
  }
  layout->addLayout(row1);
  layout->addLayout(row2);
  message_label_ = new QLabel("");
  message_label_->setWordWrap(true);
  layout->addWidget(message_label_);
  layout->addStretch(1);
  setLayout(layout);
  connect(server_edit_, &QLineEdit::editingFinished, this, &AnswerPanel::reconnect);
  connect(wait_clips_, &QCheckBox::toggled, this, &AnswerPanel::refresh);
  reconnect();
}

void AnswerPanel::reconnect() {
  const std::string server = server_edit_->text().trimmed().toStdString();
  pending_.clear();
  clips_.clear();
  heard_clips_ = false;
  pending_sub_ = nh_.subscribe(server + "/pending_queries", 10, &AnswerPanel::on_pending, this);
  ready_sub_ = nh_.subscribe("/clip_renderer/ready", 10, &AnswerPanel::on_ready, this);
  refresh();
}

// rviz spins the global callback queue in its GUI thread: these run where the widgets live
void AnswerPanel::on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m) {
  pending_.clear();
  for (const auto& q : m->queries) pending_[q.id] = Shown{q.round, q.disagreement};
  refresh();
}

void AnswerPanel::on_ready(const hsbc_alignment::ClipList::ConstPtr& m) {
  heard_clips_ = true;
  clips_.clear();
  for (const auto& c : m->clips) clips_.insert(c.query_id);
  refresh();
}

void AnswerPanel::refresh() {
  current_ = -1;
  const bool need_clip = wait_clips_->isChecked() && heard_clips_;
  for (const auto& kv : pending_) {
    if (skipped_.count(kv.first) || (need_clip && !clips_.count(kv.first))) continue;
    current_ = kv.first;
    break;
  }
  if (current_ >= 0) {
    const Shown& s = pending_[current_];
    query_label_->setText(QString("Query %1 (round %2)").arg(current_).arg(s.round));
    progress_label_->setText(QString("disagreement %1 - %2 pending - %3 answered here")
                                 .arg(s.disagreement, 0, 'f', 2).arg(pending_.size()).arg(answered_));
  } else {
    query_label_->setText(pending_.empty() ? "no query pending" : "waiting for clips");
    progress_label_->setText(QString("%1 pending - %2 answered here").arg(pending_.size()).arg(answered_));
  }
  for (auto* b : buttons_) b->setEnabled(current_ >= 0);
}

void AnswerPanel::answer(int code) {
  if (current_ < 0) return;
  hsbc_alignment::AnswerQuery srv;
  srv.request.query_id = current_;
  srv.request.answer = static_cast<uint8_t>(code);  // FIRST 0, SECOND 1, EQUAL 2, SKIP 3: the buttons' order
  srv.request.answerer = answerer_edit_->text().trimmed().toStdString();
  const std::string service = server_edit_->text().trimmed().toStdString() + "/answer";
  if (!ros::service::call(service, srv)) {
    message_label_->setStyleSheet("color: #c62828;");
    message_label_->setText(QString::fromStdString("cannot reach " + service + "; is the preference server running?"));
    return;
  }
  if (srv.response.success) {
    ++answered_;
    if (code == hsbc_alignment::Answer::SKIP) skipped_.insert(current_);
    pending_.erase(current_);  // the next pending_queries message will say so too
    message_label_->setStyleSheet("color: #2e7d32;");
    message_label_->setText(QString("query %1: %2 - %3").arg(srv.request.query_id).arg(kText[code])
                                .arg(QString::fromStdString(srv.response.message)));
  } else {
    message_label_->setStyleSheet("color: #c62828;");
    message_label_->setText(QString("refused: %1").arg(QString::fromStdString(srv.response.message)));
  }
  refresh();
}

void AnswerPanel::save(rviz::Config config) const {
  rviz::Panel::save(config);
  config.mapSetValue("Server", server_edit_->text());
  config.mapSetValue("Answerer", answerer_edit_->text());
  config.mapSetValue("WaitForClips", wait_clips_->isChecked());
}

void AnswerPanel::load(const rviz::Config& config) {
  rviz::Panel::load(config);
  QString s;
  if (config.mapGetString("Server", &s)) server_edit_->setText(s);
  if (config.mapGetString("Answerer", &s) && !s.isEmpty()) answerer_edit_->setText(s);
  bool b = true;
  if (config.mapGetBool("WaitForClips", &b)) wait_clips_->setChecked(b);
  reconnect();
}

}  // namespace hsbc_rviz

#include <pluginlib/class_list_macros.hpp>
PLUGINLIB_EXPORT_CLASS(hsbc_rviz::AnswerPanel, rviz::Panel)
