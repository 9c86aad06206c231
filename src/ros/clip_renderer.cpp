#include "hsbc_alignment/ros/clip_renderer.hpp"

#include <sensor_msgs/Image.h>
#include <sys/stat.h>

#include <filesystem>
#include <iterator>

#include <hsbc_alignment/ClipList.h>

#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/param_loader.hpp"

namespace hsbc_ros {

namespace {
constexpr size_t kFramesKept = 3;  // queries whose frames stay in memory for ~image
bool file_exists(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0;
}
}  // namespace

ClipRenderer::ClipRenderer(ros::NodeHandle nh, ros::NodeHandle pnh) : pnh_(pnh) {
  const hsbc::SessionConfig cfg = session_from_params(pnh);
  task_ = std::make_shared<hsbc::Task>(cfg.task);
  dt_ = task_->model()->opt.timestep * cfg.task.frame_skip;
  clip_.width = param_or<int>(pnh, "width", clip_.width);
  clip_.height = param_or<int>(pnh, "height", clip_.height);
  clip_.fps = param_or<double>(pnh, "fps", clip_.fps);
  try {
    clip_.validate();
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();  // "clip.width: ..." names the parameter ~width
    throw std::invalid_argument("parameter " + pnh.getNamespace() + "/" + what.substr(what.find('.') + 1));
  }
  format_ = param_or<std::string>(pnh, "format", "gif");
  if (!hsbc::clip_format_known("clip." + format_))
    throw std::invalid_argument("parameter " + pnh.resolveName("format") + ": '" + format_ + "' (gif or mp4)");
  // absolute: the clips' paths it publishes are read by programs in other directories (label_queries.py --open)
  dir_ = std::filesystem::absolute(param_or<std::string>(pnh, "clip_dir", "/tmp/hsbc_clips")).lexically_normal().string();
  if (dir_.size() > 1 && dir_.back() == '/') dir_.pop_back();
  hsbc::Session::make_output_dir(dir_);
  publish_images_ = param_or<bool>(pnh, "publish_images", true);
  const std::string server = param_or<std::string>(pnh, "server", "preference_server");
  { hsbc::OffscreenRenderer probe(task_, clip_.width, clip_.height); }  // camera settings and OSMesa, checked now
  clips_pub_ = pnh.advertise<hsbc_alignment::Clip>("clips", 100);
  ready_pub_ = pnh.advertise<hsbc_alignment::ClipList>("ready", 1, true);
  image_pub_ = pnh.advertise<sensor_msgs::Image>("image", 2);
  pending_sub_ = nh.subscribe(server + "/pending_queries", 10, &ClipRenderer::on_pending, this);
  if (publish_images_) frame_timer_ = nh.createWallTimer(ros::WallDuration(1.0 / clip_.fps), &ClipRenderer::on_frame_timer, this);
  worker_ = std::thread([this] { work(); });
  std::lock_guard<std::mutex> lk(mu_);
  publish_ready_locked();
  ROS_INFO("clip_renderer: %s clips of %dx%d per view at %g fps into %s, from %s", format_.c_str(), clip_.width,
           clip_.height, clip_.fps, dir_.c_str(), server.c_str());
}

ClipRenderer::~ClipRenderer() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

std::string ClipRenderer::clip_path(int64_t id) const { return dir_ + "/query_" + std::to_string(id) + "." + format_; }

void ClipRenderer::on_pending(const hsbc_alignment::PendingQueries::ConstPtr& m) {
  std::lock_guard<std::mutex> lk(mu_);
  std::map<int64_t, Job> now;
  for (const auto& q : m->queries) {
    const auto known = pending_.find(q.id);
    if (known != pending_.end()) {  // converted when it was first heard of
      now.emplace(q.id, std::move(known->second));
      continue;
    }
    Job j;
    try {
      j.query = from_msg(q);
    } catch (const std::exception& e) {
      ROS_WARN_THROTTLE(5, "clip_renderer: query %lld not rendered: %s", static_cast<long long>(q.id), e.what());
      continue;
    }
    j.posted = q.posted.toSec();
    now.emplace(q.id, std::move(j));
  }
  bool changed = false;
  for (auto it = ready_.begin(); it != ready_.end();)
    if (!now.count(it->first)) it = ready_.erase(it), changed = true;
    else ++it;
  for (auto it = frames_.begin(); it != frames_.end();)
    if (!now.count(it->first)) it = frames_.erase(it);
    else ++it;
  for (auto it = queued_.begin(); it != queued_.end();)  // a query asked again (after it expired) is shown again
    if (!now.count(*it)) it = queued_.erase(it);
    else ++it;
  for (const auto& kv : now)
    if (!queued_.count(kv.first)) {
      queued_.insert(kv.first);
      jobs_.push_back(kv.second);
    }
  pending_ = std::move(now);
  update_shown_locked();
  if (changed) publish_ready_locked();
  cv_.notify_one();
}

void ClipRenderer::update_shown_locked() {
  const int64_t before = shown_;
  shown_ = ready_.empty() ? -1 : ready_.begin()->first;
  if (shown_ != before) frame_ = 0;
  if (shown_ >= 0 && publish_images_ && !frames_.count(shown_)) {
    bool queued = false;
    for (const auto& j : jobs_) queued = queued || (j.frames_only && j.query.id == shown_);
    if (!queued) {
      Job j = pending_.at(shown_);
      j.frames_only = true;
      jobs_.push_front(std::move(j));
      cv_.notify_one();
    }
  }
}

void ClipRenderer::publish_ready_locked() {
  hsbc_alignment::ClipList l;
  l.stamp = ros::Time::now();
  for (const auto& kv : ready_) l.clips.push_back(kv.second);
  ready_pub_.publish(l);
}

void ClipRenderer::work() {
  std::unique_ptr<hsbc::OffscreenRenderer> renderer;
  try {
    renderer = std::make_unique<hsbc::OffscreenRenderer>(task_, clip_.width, clip_.height);  // this thread's context
  } catch (const std::exception& e) {
    ROS_FATAL("clip_renderer: %s", e.what());
    ros::shutdown();
    return;
  }
  while (true) {
    Job job;
    {
      std::unique_lock<std::mutex> lk(mu_);
      cv_.wait(lk, [&] { return stop_ || !jobs_.empty(); });
      if (stop_) return;
      job = std::move(jobs_.front());
      jobs_.pop_front();
      if (!pending_.count(job.query.id)) continue;  // answered meanwhile
    }
    const ros::WallTime t0 = ros::WallTime::now();
    const std::string path = clip_path(job.query.id);
    std::vector<hsbc::Image> frames;
    hsbc_alignment::Clip c;
    try {
      frames = hsbc::render_query_frames(*renderer, job.query, dt_, clip_.fps);
      if (!job.frames_only && !file_exists(path)) hsbc::write_clip(frames, clip_.fps, path);
    } catch (const std::exception& e) {
      ROS_ERROR("clip_renderer: query %lld: %s", static_cast<long long>(job.query.id), e.what());
      continue;
    }
    c.query_id = job.query.id;
    c.round = job.query.round;
    c.path = path;
    c.frames = static_cast<int>(frames.size());
    c.width = frames.empty() ? 0 : frames[0].width;
    c.height = frames.empty() ? 0 : frames[0].height;
    c.fps = clip_.fps;
    c.posted = job.posted > 0 ? ros::Time(job.posted) : ros::Time();
    c.ready = ros::Time::now();
    c.render_seconds = (ros::WallTime::now() - t0).toSec();
    std::lock_guard<std::mutex> lk(mu_);
    if (!pending_.count(job.query.id)) continue;
    if (publish_images_) {
      frames_[job.query.id] = std::move(frames);
      while (frames_.size() > kFramesKept) frames_.erase(std::prev(frames_.end()));  // keep the oldest queries'
    }
    if (!job.frames_only) {
      ready_[c.query_id] = c;
      clips_pub_.publish(c);
      publish_ready_locked();
    }
    update_shown_locked();
  }
}

void ClipRenderer::on_frame_timer(const ros::WallTimerEvent&) {
  sensor_msgs::Image img;
  {
    std::lock_guard<std::mutex> lk(mu_);
    const auto it = frames_.find(shown_);
    if (it == frames_.end() || it->second.empty()) return;
    const hsbc::Image& f = it->second[frame_++ % it->second.size()];
    img.width = static_cast<uint32_t>(f.width);
    img.height = static_cast<uint32_t>(f.height);
    img.encoding = "rgb8";
    img.step = static_cast<uint32_t>(f.width * 3);
    img.data = f.rgb;
  }
  img.header.stamp = ros::Time::now();
  img.header.frame_id = "query_" + std::to_string(shown_);
  image_pub_.publish(img);
}

}  // namespace hsbc_ros
