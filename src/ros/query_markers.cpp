#include "hsbc_alignment/ros/query_markers.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

namespace {
using visualization_msgs::Marker;

// MuJoCo shows geom groups 0, 1 and 2 by default (3 and above: e.g. collision-only geoms)
constexpr int kShownGroups = 3;

Eigen::Vector3d col(const mjtNum* mat, int j) { return {mat[j], mat[3 + j], mat[6 + j]}; }  // row-major 3x3

// Half the extent of geom g along the unit vector u (world), from its current pose
double half_extent(const mjModel* m, const mjData* d, int g, const Eigen::Vector3d& u) {
  const mjtNum* R = d->geom_xmat + 9 * g;
  const mjtNum* s = m->geom_size + 3 * g;
  const double a[3] = {std::abs(u.dot(col(R, 0))), std::abs(u.dot(col(R, 1))), std::abs(u.dot(col(R, 2)))};
  switch (m->geom_type[g]) {
    case mjGEOM_SPHERE: return s[0];
    case mjGEOM_CAPSULE: return a[2] * s[1] + s[0];
    case mjGEOM_CYLINDER: return a[2] * s[1] + std::sqrt(std::max(0.0, 1 - a[2] * a[2])) * s[0];
    case mjGEOM_BOX:
    case mjGEOM_ELLIPSOID: return a[0] * s[0] + a[1] * s[1] + a[2] * s[2];
    default: return m->geom_rbound[g];  // mesh, hfield: the bounding sphere
  }
}

// A mesh's bounding box in its geom's frame: centre and half sizes
void mesh_box(const mjModel* m, int g, Eigen::Vector3d* centre, Eigen::Vector3d* half) {
  const int mesh = m->geom_dataid[g];
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  if (mesh >= 0)
    for (int v = 0; v < m->mesh_vertnum[mesh]; ++v) {
      const float* p = m->mesh_vert + 3 * (m->mesh_vertadr[mesh] + v);
      const Eigen::Vector3d q(p[0], p[1], p[2]);
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
  if (!(lo.array() <= hi.array()).all()) lo = hi = Eigen::Vector3d::Zero();
  *centre = (lo + hi) / 2;
  *half = ((hi - lo) / 2).cwiseMax(1e-3);
}

// The colour MuJoCo draws a geom in: its rgba, or its material's when the geom's is the default; a white material
// with a texture is shown in the texture's mean colour (e.g. a checkered floor)
std::array<float, 4> geom_colour(const mjModel* m, int g) {
  const float* rgba = m->geom_rgba + 4 * g;
  const int mat = m->geom_matid[g];
  const bool default_rgba = rgba[0] == 0.5f && rgba[1] == 0.5f && rgba[2] == 0.5f && rgba[3] == 1.0f;
  std::array<float, 4> c{rgba[0], rgba[1], rgba[2], rgba[3]};
  if (mat < 0 || !default_rgba) return c;
  std::copy(m->mat_rgba + 4 * mat, m->mat_rgba + 4 * mat + 4, c.begin());
  const int tex = m->mat_texid[mat];
  if (tex >= 0 && c[0] >= 0.99f && c[1] >= 0.99f && c[2] >= 0.99f) {
    const size_t n = static_cast<size_t>(m->tex_width[tex]) * m->tex_height[tex];
    double sum[3] = {0, 0, 0};
    for (size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) sum[k] += m->tex_rgb[m->tex_adr[tex] + 3 * i + k];  // tex_adr: a byte address
    for (int k = 0; k < 3 && n > 0; ++k) c[k] = static_cast<float>(sum[k] / (255.0 * n));
  }
  return c;
}

geometry_msgs::Quaternion quaternion(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  geometry_msgs::Quaternion o;
  o.w = q.w(), o.x = q.x(), o.y = q.y(), o.z = q.z();
  return o;
}

geometry_msgs::Point point(const Eigen::Vector3d& p) {
  geometry_msgs::Point o;
  o.x = p.x(), o.y = p.y(), o.z = p.z();
  return o;
}
}  // namespace

QueryMarkers::QueryMarkers(std::shared_ptr<const hsbc::Task> task, double fps, double spacing, std::string frame_id)
    : task_(std::move(task)), m_(task_->model()), d_(task_->make_data()), frame_id_(std::move(frame_id)),
      fixed_spacing_(spacing) {
  if (!(fps > 0)) throw std::invalid_argument("query markers: fps must be > 0");
  if (!(spacing >= 0)) throw std::invalid_argument("query markers: spacing must be >= 0");
  if (frame_id_.empty()) throw std::invalid_argument("query markers: an empty frame id");
  const double dt = m_->opt.timestep * task_->spec().frame_skip;
  stride_ = std::max(1, static_cast<int>(std::lround(1.0 / (fps * dt))));  // as the clips (render_query_frames)

  // the view's horizontal axis, left to right: the model camera's x axis, or the free camera's (azimuth)
  const hsbc::CameraSpec& cam = task_->spec().camera;
  side_ = Eigen::Vector3d::UnitX();
  if (!cam.camera.empty()) {
    const int id = mj_name2id(m_, mjOBJ_CAMERA, cam.camera.c_str());
    if (id >= 0) {
      mj_kinematics(m_, d_.get());
      mj_comPos(m_, d_.get());
      mj_camlight(m_, d_.get());
      side_ = col(d_->cam_xmat + 9 * id, 0);
    }
  } else {
    const double az = cam.view(m_).azimuth * M_PI / 180;
    side_ = Eigen::Vector3d(std::sin(az), -std::cos(az), 0);
  }
  side_.z() = 0;
  side_ = side_.norm() > 1e-6 ? side_.normalized() : Eigen::Vector3d::UnitX();
  depth_ = up_.cross(side_);  // away from the camera
  if (!cam.track_body.empty()) track_body_ = mj_name2id(m_, mjOBJ_BODY, cam.track_body.c_str());

  rgba_.resize(m_->ngeom);
  for (int g = 0; g < m_->ngeom; ++g) {
    rgba_[g] = geom_colour(m_, g);
    if (m_->geom_group[g] >= kShownGroups) rgba_[g][3] = 0;
  }
  // the ground: the model's lowest horizontal plane (a world geom: its pose does not depend on the state)
  mj_kinematics(m_, d_.get());
  for (int g = 0; g < m_->ngeom; ++g)
    if (m_->geom_type[g] == mjGEOM_PLANE && rgba_[g][3] > 0 && col(d_->geom_xmat + 9 * g, 2).dot(up_) > 0.99) {
      const double z = Eigen::Map<const Eigen::Vector3d>(d_->geom_xpos + 3 * g).dot(up_);
      if (!(z >= plane_z_)) plane_z_ = z, ground_rgba_ = rgba_[g];
    }
}

void QueryMarkers::kinematics(const hsbc::Segment& s, int step) {
  const int k = std::min<int>(step, static_cast<int>(s.qpos.cols()) - 1);
  std::copy(s.qpos.col(k).data(), s.qpos.col(k).data() + m_->nq, d_->qpos);
  mj_kinematics(m_, d_.get());
}

Eigen::Vector3d QueryMarkers::recentre(const hsbc::Segment& s) {
  if (track_body_ < 0) return Eigen::Vector3d::Zero();
  // the tracked body's horizontal position at the segment's start is the copy's origin: the segment's own motion
  // stays visible against its ground tile
  kinematics(s, 0);
  const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3d>(d_->xpos + 3 * track_body_);
  return -(p - p.dot(up_) * up_);
}

QueryMarkers::Extent QueryMarkers::extent(const hsbc::Segment& s) {
  const Eigen::Vector3d shift = recentre(s);
  const Eigen::Vector3d axes[3] = {side_, depth_, up_};
  Extent e;
  e.lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  e.hi = -e.lo;
  for (int t = 0; t < s.qpos.cols(); ++t) {
    kinematics(s, t);
    for (int g = 0; g < m_->ngeom; ++g) {
      if (rgba_[g][3] <= 0 || m_->geom_type[g] == mjGEOM_PLANE) continue;
      const Eigen::Vector3d c = Eigen::Map<const Eigen::Vector3d>(d_->geom_xpos + 3 * g) + shift;
      for (int a = 0; a < 3; ++a) {
        const double h = half_extent(m_, d_.get(), g, axes[a]), x = c.dot(axes[a]);
        e.lo[a] = std::min(e.lo[a], x - h);
        e.hi[a] = std::max(e.hi[a], x + h);
      }
    }
  }
  if (!(e.lo.array() <= e.hi.array()).all()) e.lo = e.hi = Eigen::Vector3d::Zero();  // nothing shown
  return e;
}

void QueryMarkers::set_query(const hsbc::Query& q) {
  for (const hsbc::Segment* s : {&q.first, &q.second})
    if (s->qpos.cols() < 1 || s->qpos.rows() != m_->nq)
      throw std::invalid_argument("query " + std::to_string(q.id) + " has a segment without states of this task (nq " +
                                  std::to_string(s->qpos.rows()) + ", the model's " + std::to_string(m_->nq) + ")");
  query_ = q;
  has_query_ = true;
  const int L = static_cast<int>(std::max(q.first.qpos.cols(), q.second.qpos.cols()));
  frames_ = (L + stride_ - 1) / stride_;
  const hsbc::Segment* segs[2] = {&query_.first, &query_.second};
  for (int i = 0; i < 2; ++i) ext_[i] = extent(*segs[i]);
  size_ = 0;
  for (int i = 0; i < 2; ++i) size_ = std::max({size_, ext_[i].hi[0] - ext_[i].lo[0], ext_[i].hi[2] - ext_[i].lo[2]});
  size_ = std::max(size_, 0.1);
  ground_ = std::isfinite(plane_z_) ? plane_z_ : std::min(ext_[0].lo[2], ext_[1].lo[2]);  // else below the geoms
  double o[2];
  if (fixed_spacing_ > 0) {
    o[0] = -fixed_spacing_ / 2, o[1] = fixed_spacing_ / 2;
  } else {  // the first's right edge a gap from the second's left edge, the pair centred on the origin
    const double gap = 0.15 * size_, lo1 = ext_[0].lo[0], hi1 = ext_[0].hi[0], lo2 = ext_[1].lo[0], hi2 = ext_[1].hi[0];
    o[0] = (lo2 - hi1 - gap - lo1 - hi2) / 2;
    o[1] = o[0] - (lo2 - hi1 - gap);
  }
  for (int i = 0; i < 2; ++i) {
    offset_[i] = o[i] * side_;
    shift_[i] = offset_[i] + recentre(*segs[i]);
  }
}

Marker QueryMarkers::marker(const std::string& ns, int id, int type, const ros::Time& stamp) const {
  Marker k;
  k.header.frame_id = frame_id_;
  k.header.stamp = stamp;
  k.ns = ns;
  k.id = id;
  k.type = type;
  k.action = Marker::ADD;
  k.pose.orientation.w = 1;
  k.color.r = k.color.g = k.color.b = k.color.a = 1;
  return k;
}

void QueryMarkers::add_geoms(visualization_msgs::MarkerArray& out, const std::string& ns, const Eigen::Vector3d& shift,
                             const ros::Time& stamp) const {
  for (int g = 0; g < m_->ngeom; ++g) {
    const int type = m_->geom_type[g];
    if (rgba_[g][3] <= 0 || type == mjGEOM_PLANE || type == mjGEOM_HFIELD) continue;  // the ground: a tile
    const mjtNum* s = m_->geom_size + 3 * g;
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = d_->geom_xmat[9 * g + 3 * r + c];
    Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3d>(d_->geom_xpos + 3 * g) + shift;
    Marker k = marker(ns, 3 * g, Marker::SPHERE, stamp);
    k.color.r = rgba_[g][0], k.color.g = rgba_[g][1], k.color.b = rgba_[g][2], k.color.a = rgba_[g][3];
    k.pose.orientation = quaternion(R);
    switch (type) {
      case mjGEOM_SPHERE: k.scale.x = k.scale.y = k.scale.z = 2 * s[0]; break;
      case mjGEOM_ELLIPSOID: k.scale.x = 2 * s[0], k.scale.y = 2 * s[1], k.scale.z = 2 * s[2]; break;
      case mjGEOM_BOX: k.type = Marker::CUBE, k.scale.x = 2 * s[0], k.scale.y = 2 * s[1], k.scale.z = 2 * s[2]; break;
      case mjGEOM_CAPSULE:
      case mjGEOM_CYLINDER:
        k.type = Marker::CYLINDER, k.scale.x = k.scale.y = 2 * s[0], k.scale.z = 2 * s[1];
        if (type == mjGEOM_CAPSULE)
          for (int end = 0; end < 2; ++end) {  // the caps: spheres at both ends of the axis (geom z)
            Marker cap = k;
            cap.id = 3 * g + 1 + end;
            cap.type = Marker::SPHERE;
            cap.scale.z = 2 * s[0];
            cap.pose.position = point(p + (end == 0 ? -1.0 : 1.0) * s[1] * R.col(2));
            out.markers.push_back(cap);
          }
        break;
      default: {  // mesh: its bounding box
        Eigen::Vector3d centre, half;
        mesh_box(m_, g, &centre, &half);
        p += R * centre;
        k.type = Marker::CUBE, k.scale.x = 2 * half.x(), k.scale.y = 2 * half.y(), k.scale.z = 2 * half.z();
      }
    }
    k.pose.position = point(p);
    out.markers.push_back(k);
  }
}

visualization_msgs::MarkerArray QueryMarkers::markers(int frame, const ros::Time& stamp) {
  if (!has_query_) throw std::logic_error("query markers: no query set");
  frame = ((frame % frames_) + frames_) % frames_;
  const int step = frame * stride_;
  const hsbc::Segment* segs[2] = {&query_.first, &query_.second};
  const char* names[2] = {"first", "second"};
  visualization_msgs::MarkerArray out;

  double top = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < 2; ++i) top = std::max(top, ext_[i].hi[2]);
  const double margin = 0.06 * size_, thick = 0.01 * size_;
  for (int i = 0; i < 2; ++i) {
    const Extent& e = ext_[i];
    Marker t = marker("ground", i, Marker::CUBE, stamp);
    const Eigen::Vector3d centre = side_ * (e.lo[0] + e.hi[0]) / 2 + depth_ * (e.lo[1] + e.hi[1]) / 2 +
                                   up_ * (ground_ - thick / 2) + offset_[i];  // the extent is the copy's
    t.pose.position = point(centre);
    Eigen::Matrix3d R;
    R << side_, depth_, up_;
    t.pose.orientation = quaternion(R);
    t.scale.x = e.hi[0] - e.lo[0] + 2 * margin;
    t.scale.y = std::max(e.hi[1] - e.lo[1] + 2 * margin, 0.5 * t.scale.x);  // deep enough to read as a floor
    t.scale.z = thick;
    t.color.r = ground_rgba_[0], t.color.g = ground_rgba_[1], t.color.b = ground_rgba_[2], t.color.a = 1;
    out.markers.push_back(t);
  }

  for (int i = 0; i < 2; ++i) {
    kinematics(*segs[i], step);
    add_geoms(out, names[i], shift_[i], stamp);
  }

  const double label_h = 0.14 * size_, title_h = 0.07 * size_;
  const double label_z = top + 0.6 * label_h;
  for (int i = 0; i < 2; ++i) {
    Marker l = marker("labels", i, Marker::TEXT_VIEW_FACING, stamp);
    l.text = i == 0 ? "1" : "2";
    l.scale.z = label_h;
    l.pose.position = point(side_ * (ext_[i].lo[0] + ext_[i].hi[0]) / 2 + up_ * label_z + offset_[i]);
    out.markers.push_back(l);
  }
  Marker title = marker("title", 0, Marker::TEXT_VIEW_FACING, stamp);
  std::ostringstream os;
  const int L = static_cast<int>(std::max(query_.first.qpos.cols(), query_.second.qpos.cols()));
  os << "query " << query_.id << " (round " << query_.round << ")   step " << std::min(step + 1, L) << " / " << L;
  title.text = os.str();
  title.scale.z = title_h;
  title.pose.position = point((offset_[0] + offset_[1]) / 2 + up_ * (label_z + 0.9 * label_h));
  out.markers.push_back(title);
  return out;
}

visualization_msgs::MarkerArray QueryMarkers::idle(const ros::Time& stamp, const std::string& text_shown) const {
  visualization_msgs::MarkerArray out;
  Marker clear = marker("", 0, Marker::CUBE, stamp);
  clear.action = Marker::DELETEALL;
  out.markers.push_back(clear);
  Marker text = marker("title", 0, Marker::TEXT_VIEW_FACING, stamp);
  text.text = text_shown;
  text.scale.z = 0.25;
  text.pose.position.z = 1;
  out.markers.push_back(text);
  return out;
}

QueryMarkersNode::QueryMarkersNode(ros::NodeHandle nh, ros::NodeHandle pnh) {
  const hsbc::SessionConfig cfg = session_from_params(pnh);
  const double fps = param_or<double>(pnh, "fps", 20.0);
  const double spacing = param_or<double>(pnh, "spacing", 0.0);
  const std::string frame_id = param_or<std::string>(pnh, "frame_id", "world");
  if (!(fps > 0 && fps <= 1000)) throw std::invalid_argument("parameter " + pnh.resolveName("fps") + " must be in (0, 1000]");
  if (!(spacing >= 0)) throw std::invalid_argument("parameter " + pnh.resolveName("spacing") + " must be >= 0");
  if (frame_id.empty()) throw std::invalid_argument("parameter " + pnh.resolveName("frame_id") + " is empty");
  builder_ = std::make_unique<QueryMarkers>(std::make_shared<hsbc::Task>(cfg.task), fps, spacing, frame_id);
  const std::string server = param_or<std::string>(pnh, "server", "preference_server");
  markers_pub_ = pnh.advertise<visualization_msgs::MarkerArray>("markers", 2, true);
  pending_sub_ = nh.subscribe(server + "/pending_queries", 10, &QueryMarkersNode::on_pending, this);
  timer_ = nh.createWallTimer(ros::WallDuration(1.0 / fps), &QueryMarkersNode::on_timer, this);
  ROS_INFO("query_markers: %s's queries replayed at %g fps in frame %s, from %s", cfg.task.name.c_str(), fps,
           frame_id.c_str(), server.c_str());
}

void QueryMarkersNode::on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m) {
  std::lock_guard<std::mutex> lk(mu_);
  latest_ = m;  // looked at by the timer: conversion and kinematics stay off this callback
}

void QueryMarkersNode::on_timer(const ros::WallTimerEvent&) {
  hsbc_alignment::PendingQueries::ConstPtr m;
  {
    std::lock_guard<std::mutex> lk(mu_);
    m.swap(latest_);
  }
  if (m) {  // the oldest pending query this task can show; the one shown stays while it is pending
    std::vector<const hsbc_alignment::Query*> qs;
    for (const auto& q : m->queries) qs.push_back(&q);
    std::sort(qs.begin(), qs.end(), [](const auto* a, const auto* b) { return a->id < b->id; });
    bool shown = false;
    for (const auto* q : qs) {
      if (builder_->has_query() && builder_->query_id() == q->id) {
        shown = true;
        break;
      }
      if (std::find(refused_.begin(), refused_.end(), q->id) != refused_.end()) continue;
      try {
        builder_->set_query(from_msg(*q));
        frame_ = 0;
        shown = true;
        break;
      } catch (const std::exception& e) {
        ROS_WARN("query_markers: query %lld not shown: %s", static_cast<long long>(q->id), e.what());
        refused_.push_back(q->id);
      }
    }
    if (!shown) builder_->clear();
    refused_.erase(std::remove_if(refused_.begin(), refused_.end(),
                                  [&](int64_t id) { return std::none_of(qs.begin(), qs.end(), [&](const auto* q) { return q->id == id; }); }),
                   refused_.end());
  }
  const ros::Time now = ros::Time::now();
  if (builder_->has_query()) {
    markers_pub_.publish(builder_->markers(frame_++, now));
    frame_ %= builder_->frames();
    idle_text_.clear();
    return;
  }
  const std::string text = refused_.empty() ? "no query pending" : "no query of this task pending (see the node's log)";
  if (text != idle_text_) markers_pub_.publish(builder_->idle(now, text));  // once (latched)
  idle_text_ = text;
}

}  // namespace hsbc_ros
