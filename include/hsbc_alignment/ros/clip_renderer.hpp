#pragma once
// The clip renderer node: renders every pending query of the preference server as a clip a person can open (both
// segments side by side, offscreen through OSMesa: no X server) and publishes it. Rendering happens in this node's
// own worker thread, never in the learner; a person is shown a query only once its clip is there.
//   topics    in: <server>/pending_queries. out: ~clips (Clip, one per clip written), ~ready (ClipList: the pending
//             queries whose clips exist; latched), ~image (sensor_msgs/Image: the frames of
//             the oldest pending query with a clip, looping at ~fps, for rviz)
//   params    ~config, ~args (the session's task settings, as the learner's), ~server (default preference_server),
//             ~clip_dir (default /tmp/hsbc_clips), ~format (gif | mp4, default gif), ~width, ~height (of one view,
//             default 320 x 240), ~fps (default 20), ~publish_images (default true)
// Files: <clip_dir>/query_<id>.<format>, written aside and renamed, so a file that exists is complete.
#include <ros/ros.h>

#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

#include <hsbc_alignment/Clip.h>
#include <hsbc_alignment/PendingQueries.h>

#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/render/offscreen_renderer.hpp"

namespace hsbc_ros {

class ClipRenderer {
 public:
  /// Throws std::invalid_argument naming a bad parameter or config key.
  ClipRenderer(ros::NodeHandle nh, ros::NodeHandle pnh);
  ~ClipRenderer();

 private:
  struct Job {
    hsbc::Query query;
    double posted = 0;
    bool frames_only = false;  // re-render the frames of a query for ~image (its clip exists)
  };
  void on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m);
  void work();
  void on_frame_timer(const ros::WallTimerEvent&);
  void publish_ready_locked();
  std::string clip_path(int64_t id) const;

  ros::NodeHandle pnh_;
  std::shared_ptr<const hsbc::Task> task_;
  hsbc::ClipSettings clip_;
  std::string dir_, format_;
  bool publish_images_ = true;
  double dt_ = 0;
  ros::Subscriber pending_sub_;
  ros::Publisher clips_pub_, ready_pub_, image_pub_;
  ros::WallTimer frame_timer_;

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  std::set<int64_t> queued_;                       // pending, and queued or rendered
  std::map<int64_t, hsbc_alignment::Clip> ready_;  // pending queries whose clips exist
  std::map<int64_t, Job> pending_;                 // the server's pending queries, last heard
  std::map<int64_t, std::vector<hsbc::Image>> frames_;  // frames kept for ~image (a few queries, oldest first)
  int64_t shown_ = -1;                             // the query ~image shows
  size_t frame_ = 0;
  void update_shown_locked();
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace hsbc_ros
