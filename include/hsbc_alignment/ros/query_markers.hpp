#pragma once
// The query markers node: replays the oldest pending query in rviz's 3D view, where a person looks. Both segments
// are shown side by side and looping (first on the left, labelled "1", second on the right, "2"), the model's geoms
// as markers placed by MuJoCo kinematics on the segments' own states: no renderer, no OpenGL.
//   topics    in: <server>/pending_queries. out: ~markers (visualization_msgs/MarkerArray, latched: a frame every
//             1/~fps s while a query is pending; DELETEALL and a "no query pending" text once when none is, or
//             none of this task: a query whose segments lack the model's states is refused with a ROS_WARN)
//   params    ~config, ~args (the session's task settings, as the learner's), ~server (default preference_server),
//             ~fps (default 20; a frame every round(1/(fps dt)) steps, as the clips), ~frame_id (default world),
//             ~spacing (m between the two copies' centres; default 0: from the extent of the segments' geoms)
// QueryMarkers builds the markers (no master needed: tested as is); QueryMarkersNode wires it to ROS.
#include <ros/ros.h>

#include <array>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <hsbc_alignment/PendingQueries.h>
#include <visualization_msgs/MarkerArray.h>

#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc_ros {

/// Builds the marker frames of a query for a task. Holds an mjData for the kinematics: one thread at a time.
class QueryMarkers {
 public:
  /// spacing: metres between the two copies' centres along the view's horizontal axis; <= 0: each query's copies
  /// are placed from the extent of their geoms over the segments, a gap apart. Throws std::invalid_argument.
  QueryMarkers(std::shared_ptr<const hsbc::Task> task, double fps, double spacing = 0, std::string frame_id = "world");

  /// Selects the query shown. Throws std::invalid_argument when a segment has no states or the wrong nq.
  void set_query(const hsbc::Query& q);
  void clear() { has_query_ = false; }
  bool has_query() const { return has_query_; }
  int64_t query_id() const { return query_.id; }
  /// Frames of one loop: a frame every stride() steps of the longer segment (the shorter holds its last state).
  int frames() const { return frames_; }
  int stride() const { return stride_; }
  /// The markers of loop frame `frame` (taken modulo frames()): both copies' geoms (namespaces "first" and
  /// "second"), a ground tile under each ("ground"), the labels "1" and "2" ("labels") and the query's id and
  /// round ("title"). Requires has_query().
  visualization_msgs::MarkerArray markers(int frame, const ros::Time& stamp = ros::Time());
  /// DELETEALL, then a text (by default "no query pending").
  visualization_msgs::MarkerArray idle(const ros::Time& stamp = ros::Time(),
                                       const std::string& text = "no query pending") const;

  /// Unit horizontal axis, left to right as the task's camera sees the scene (world x when it looks straight down).
  const Eigen::Vector3d& side() const { return side_; }
  /// World offsets of the first and second copies (along side()) for the current query.
  const Eigen::Vector3d& offset(int which) const { return offset_[which]; }

 private:
  struct Extent {  // of a segment's geoms over its steps, in the copy's own frame
    Eigen::Vector3d lo, hi;
  };
  void kinematics(const hsbc::Segment& s, int step);
  Eigen::Vector3d recentre(const hsbc::Segment& s);  // shift of a tracked body's copy (zero otherwise)
  Extent extent(const hsbc::Segment& s);
  void add_geoms(visualization_msgs::MarkerArray& out, const std::string& ns, const Eigen::Vector3d& shift,
                 const ros::Time& stamp) const;
  visualization_msgs::Marker marker(const std::string& ns, int id, int type, const ros::Time& stamp) const;

  std::shared_ptr<const hsbc::Task> task_;
  const mjModel* m_;
  hsbc::DataPtr d_;
  std::string frame_id_;
  double fixed_spacing_;
  int stride_ = 1, frames_ = 0;
  int track_body_ = -1;  // the camera's tracked body: each copy is recentred on its position at the segment's start
  Eigen::Vector3d side_, depth_, up_{0, 0, 1};
  std::vector<std::array<float, 4>> rgba_;  // per geom (alpha 0: not shown)
  bool has_query_ = false;
  hsbc::Query query_;
  Eigen::Vector3d offset_[2], shift_[2];  // offset: placement along side; shift: offset + recentring
  Extent ext_[2];                         // in the copies' frames
  double size_ = 1;                       // the scene's typical size (text heights, margins)
  double plane_z_ = std::numeric_limits<double>::quiet_NaN();  // the model's ground plane's height (NaN: none)
  std::array<float, 4> ground_rgba_{0.35f, 0.35f, 0.38f, 1};  // its colour, grey without one
  double ground_ = 0;                     // the ground tiles' height for the current query
};

/// The node: the task from ~config / ~args (load_session), the pending queries, a wall timer at ~fps.
class QueryMarkersNode {
 public:
  /// Throws std::invalid_argument naming a bad parameter or config key.
  QueryMarkersNode(ros::NodeHandle nh, ros::NodeHandle pnh);

 private:
  void on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m);
  void on_timer(const ros::WallTimerEvent&);

  std::unique_ptr<QueryMarkers> builder_;
  ros::Subscriber pending_sub_;
  ros::Publisher markers_pub_;
  ros::WallTimer timer_;
  std::mutex mu_;
  hsbc_alignment::PendingQueries::ConstPtr latest_;  // the last pending list heard, not yet looked at by the timer
  std::vector<int64_t> refused_;                      // ids already warned about
  int frame_ = 0;
  std::string idle_text_;  // the idle text last published ("": markers of a query since)
};

}  // namespace hsbc_ros
