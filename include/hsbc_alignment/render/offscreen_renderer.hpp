#pragma once
// Offscreen MuJoCo rendering without an X server: an OSMesa context, MuJoCo's renderer into its offscreen buffer,
// pixels read back. ROS-free (MuJoCo, OSMesa, std); not part of the core library because of OSMesa.
// A renderer may be used from any one thread at a time (its context is made current on each call).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

/// An RGB image, 8 bits per channel, top row first.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // width * height * 3
};

struct ClipSettings {
  int width = 320, height = 240;  // of one segment's view; a side-by-side clip is twice as wide (plus a gap)
  double fps = 20;                // frames per second of the clip; a frame is taken every round(1/(fps dt)) steps,
                                  // so the clip plays at about real time
  void validate() const;          // throws std::invalid_argument naming the field
};

class OffscreenRenderer {
 public:
  /// Films the task with its camera settings (TaskSpec::camera). Throws std::invalid_argument naming a bad camera
  /// setting (e.g. a camera or body the model lacks), std::runtime_error when no OpenGL context can be made.
  OffscreenRenderer(std::shared_ptr<const Task> task, int width, int height);
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  /// Renders the model at qpos (nq values), with an optional caption in the top-left corner.
  Image render(const double* qpos, const std::string& caption = "");
  int width() const { return width_; }
  int height() const { return height_; }
  int nq() const { return task_->nq(); }

 private:
  struct Gl;
  std::shared_ptr<const Task> task_;
  int width_, height_;
  std::unique_ptr<Gl> gl_;
};

/// The frames of a query's clip: both segments side by side (first on the left, captioned "1", second on the
/// right, "2"), a frame every round(1/(fps dt)) steps; the shorter segment holds its last frame.
std::vector<Image> render_query_frames(OffscreenRenderer& r, const Query& q, double dt, double fps);

/// The frames of a whole rollout (e.g. the learned reward's evaluation rollout), a frame every round(1/(fps dt))
/// steps, each captioned.
std::vector<Image> render_trajectory_frames(OffscreenRenderer& r, const Trajectory& t, double fps,
                                            const std::string& caption = "");

/// Renders the evaluation rollout of a finished session into `path` (.gif or .mp4) at 320x240, 20 fps. Returns
/// false, with the reason in *why, when it cannot (no OpenGL context, an unknown extension, ffmpeg failing): a
/// session's results do not depend on its clip.
bool write_evaluation_clip(std::shared_ptr<const Task> task, const Trajectory& t, const std::string& path,
                           std::string* why = nullptr);

/// Draws a session directory's learning curves into <dir>/learning_curve.png with scripts/plot_session.py (Debian's
/// python3 and matplotlib; the script's folder is HSBC_SCRIPTS_DIR, or the source tree's scripts/). Returns false,
/// with the script's message in *why, when it cannot: like the clip, the picture is not part of the results.
bool write_learning_curve(const std::string& dir, std::string* why = nullptr);

/// Writes frames as a clip a person can open, by the path's extension: .gif (animated, looping) or .mp4 (H.264),
/// encoded by ffmpeg (Debian's). The file appears complete or not at all (written aside, then renamed). Throws
/// std::runtime_error with ffmpeg's message when encoding fails, std::invalid_argument for an unknown extension.
void write_clip(const std::vector<Image>& frames, double fps, const std::string& path);
/// Whether write_clip writes a clip at `path`: its extension is .gif or .mp4.
bool clip_format_known(const std::string& path);

/// Writes one image as a binary PPM (P6), e.g. a clip's poster frame.
void write_ppm(const Image& img, const std::string& path);

}  // namespace hsbc
