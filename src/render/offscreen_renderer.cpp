#include "hsbc_alignment/render/offscreen_renderer.hpp"

#include <GL/osmesa.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <stdexcept>

namespace hsbc {

void ClipSettings::validate() const {
  if (width < 16 || width > 4096) throw std::invalid_argument("clip.width: must be in [16, 4096]");
  if (height < 16 || height > 4096) throw std::invalid_argument("clip.height: must be in [16, 4096]");
  if (width % 2 || height % 2) throw std::invalid_argument("clip.width/height: must be even (H.264)");
  if (!(fps > 0 && fps <= 120)) throw std::invalid_argument("clip.fps: must be in (0, 120]");
}

struct OffscreenRenderer::Gl {
  OSMesaContext ctx = nullptr;
  std::vector<unsigned char> buffer;  // OSMesa's window buffer (MuJoCo renders into its own offscreen buffer)
  mjModel* model = nullptr;           // a copy: the offscreen size is set in it
  mjData* data = nullptr;
  mjvScene scn;
  mjvCamera cam;
  mjvOption opt;
  mjrContext con;
  bool scene = false, context = false;
  void make_current(int w, int h) {
    if (!OSMesaMakeCurrent(ctx, buffer.data(), GL_UNSIGNED_BYTE, w, h))
      throw std::runtime_error("render: OSMesaMakeCurrent failed");
  }
  ~Gl() {
    if (context) mjr_freeContext(&con);
    if (scene) mjv_freeScene(&scn);
    if (data) mj_deleteData(data);
    if (model) mj_deleteModel(model);
    if (ctx) OSMesaDestroyContext(ctx);
  }
};

OffscreenRenderer::OffscreenRenderer(std::shared_ptr<const Task> task, int width, int height)
    : task_(std::move(task)), width_(width), height_(height), gl_(std::make_unique<Gl>()) {
  if (width < 16 || height < 16 || width > 4096 || height > 4096)
    throw std::invalid_argument("render: size " + std::to_string(width) + "x" + std::to_string(height) + " outside [16, 4096]");
  const CameraSpec& cs = task_->spec().camera;
  cs.validate();
  Gl& g = *gl_;
  g.model = mj_copyModel(nullptr, task_->model());
  g.model->vis.global.offwidth = width;
  g.model->vis.global.offheight = height;
  g.data = mj_makeData(g.model);
  mjv_defaultCamera(&g.cam);
  if (!cs.camera.empty()) {
    const int id = mj_name2id(g.model, mjOBJ_CAMERA, cs.camera.c_str());
    if (id < 0) throw std::invalid_argument("task.camera.camera: the model has no camera '" + cs.camera + "'");
    g.cam.type = mjCAMERA_FIXED;
    g.cam.fixedcamid = id;
  } else {
    if (!cs.track_body.empty()) {
      const int id = mj_name2id(g.model, mjOBJ_BODY, cs.track_body.c_str());
      if (id < 0) throw std::invalid_argument("task.camera.track_body: the model has no body '" + cs.track_body + "'");
      g.cam.type = mjCAMERA_TRACKING;
      g.cam.trackbodyid = id;
    } else {
      g.cam.type = mjCAMERA_FREE;
    }
    const CameraSpec::View v = cs.view(g.model);
    for (int i = 0; i < 3; ++i) g.cam.lookat[i] = v.lookat[i];
    g.cam.distance = v.distance;
    g.cam.azimuth = v.azimuth;
    g.cam.elevation = v.elevation;
  }
  mjv_defaultOption(&g.opt);
  g.ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!g.ctx) throw std::runtime_error("render: OSMesaCreateContextExt failed (is libosmesa6 installed?)");
  g.buffer.resize(static_cast<size_t>(width) * height * 4);
  g.make_current(width, height);
  mjv_defaultScene(&g.scn);
  mjv_makeScene(g.model, &g.scn, 2000);
  g.scene = true;
  mjr_defaultContext(&g.con);
  mjr_makeContext(g.model, &g.con, mjFONTSCALE_150);
  g.context = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &g.con);
  if (g.con.currentBuffer != mjFB_OFFSCREEN) throw std::runtime_error("render: no offscreen buffer in this OpenGL context");
}

OffscreenRenderer::~OffscreenRenderer() {
  if (gl_ && gl_->ctx) {
    try {
      gl_->make_current(width_, height_);  // MuJoCo frees its GL objects in the current context
    } catch (...) {
    }
  }
}

Image OffscreenRenderer::render(const double* qpos, const std::string& caption) {
  Gl& g = *gl_;
  g.make_current(width_, height_);
  mjr_setBuffer(mjFB_OFFSCREEN, &g.con);
  mju_copy(g.data->qpos, qpos, g.model->nq);
  mju_zero(g.data->qvel, g.model->nv);
  mj_forward(g.model, g.data);
  // A tracking camera looks exactly at its body: MuJoCo's own tracking eases toward it render by render, so a query's
  // two clips, rendered alternately, would share a view that lags between them.
  if (g.cam.type == mjCAMERA_TRACKING) mju_copy3(g.cam.lookat, g.data->subtree_com + 3 * g.cam.trackbodyid);
  mjv_updateScene(g.model, g.data, &g.opt, nullptr, &g.cam, mjCAT_ALL, &g.scn);
  const mjrRect viewport{0, 0, width_, height_};
  mjr_render(viewport, &g.scn, &g.con);
  if (!caption.empty()) mjr_overlay(mjFONT_BIG, mjGRID_TOPLEFT, viewport, caption.c_str(), nullptr, &g.con);
  Image img;
  img.width = width_;
  img.height = height_;
  std::vector<uint8_t> up(static_cast<size_t>(width_) * height_ * 3);
  mjr_readPixels(up.data(), nullptr, viewport, &g.con);
  img.rgb.resize(up.size());
  const size_t row = static_cast<size_t>(width_) * 3;
  for (int y = 0; y < height_; ++y)  // OpenGL's rows go bottom-up
    std::copy(up.begin() + static_cast<std::ptrdiff_t>((height_ - 1 - y) * row),
              up.begin() + static_cast<std::ptrdiff_t>((height_ - y) * row), img.rgb.begin() + static_cast<std::ptrdiff_t>(y * row));
  return img;
}

std::vector<Image> render_query_frames(OffscreenRenderer& r, const Query& q, double dt, double fps) {
  if (!(dt > 0)) throw std::invalid_argument("render: dt must be > 0");
  if (!(fps > 0)) throw std::invalid_argument("render: fps must be > 0");
  const Segment* segs[2] = {&q.first, &q.second};
  for (const Segment* s : segs)
    if (s->qpos.cols() < 1 || s->qpos.rows() != r.nq())
      throw std::invalid_argument("render: query " + std::to_string(q.id) + " has a segment without states of this task (nq " +
                                  std::to_string(s->qpos.rows()) + ", the model's " + std::to_string(r.nq()) + ")");
  const int stride = std::max(1, static_cast<int>(std::lround(1.0 / (fps * dt))));
  const int L = static_cast<int>(std::max(q.first.qpos.cols(), q.second.qpos.cols()));
  const int gap = 4, w = r.width(), h = r.height(), W = 2 * w + gap;
  std::vector<Image> frames;
  for (int t = 0; t < L; t += stride) {
    Image f;
    f.width = W;
    f.height = h;
    f.rgb.assign(static_cast<size_t>(W) * h * 3, 255);
    for (int side = 0; side < 2; ++side) {
      const Segment& s = *segs[side];
      const int k = std::min<int>(t, static_cast<int>(s.qpos.cols()) - 1);
      const Image v = r.render(s.qpos.col(k).data(), side == 0 ? "1" : "2");
      for (int y = 0; y < h; ++y)
        std::copy(v.rgb.begin() + static_cast<std::ptrdiff_t>(y) * w * 3, v.rgb.begin() + static_cast<std::ptrdiff_t>(y + 1) * w * 3,
                  f.rgb.begin() + (static_cast<std::ptrdiff_t>(y) * W + side * (w + gap)) * 3);
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

std::vector<Image> render_trajectory_frames(OffscreenRenderer& r, const Trajectory& t, double fps, const std::string& caption) {
  if (!(t.dt > 0)) throw std::invalid_argument("render: the trajectory's dt must be > 0");
  if (!(fps > 0)) throw std::invalid_argument("render: fps must be > 0");
  if (t.qpos.cols() < 1 || t.qpos.rows() != r.nq())
    throw std::invalid_argument("render: the trajectory has no states of this task (nq " + std::to_string(t.qpos.rows()) +
                                ", the model's " + std::to_string(r.nq()) + ")");
  const int stride = std::max(1, static_cast<int>(std::lround(1.0 / (fps * t.dt))));
  std::vector<Image> frames;
  for (int k = 0; k < t.qpos.cols(); k += stride) frames.push_back(r.render(t.qpos.col(k).data(), caption));
  return frames;
}

bool write_evaluation_clip(std::shared_ptr<const Task> task, const Trajectory& t, const std::string& path, std::string* why) {
  try {
    OffscreenRenderer r(std::move(task), 320, 240);
    const double fps = 20;
    write_clip(render_trajectory_frames(r, t, fps, "learned reward"), fps, path);
    return true;
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return false;
  }
}

void write_ppm(const Image& img, const std::string& path) {
  std::ofstream os(path, std::ios::binary);
  os << "P6\n" << img.width << " " << img.height << "\n255\n";
  os.write(reinterpret_cast<const char*>(img.rgb.data()), static_cast<std::streamsize>(img.rgb.size()));
  if (!os) throw std::runtime_error("cannot write '" + path + "'");
}

namespace {
std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}
}  // namespace

#ifndef HSBC_SOURCE_SCRIPTS_DIR
#define HSBC_SOURCE_SCRIPTS_DIR "scripts"
#endif

bool write_learning_curve(const std::string& dir, std::string* why) {
  const char* env = std::getenv("HSBC_SCRIPTS_DIR");
  const std::string script = std::string(env && *env ? env : HSBC_SOURCE_SCRIPTS_DIR) + "/plot_session.py";
  const std::string log = dir + "/learning_curve.log";
  const std::string cmd = "/usr/bin/python3 " + shell_quote(script) + " --quiet " + shell_quote(dir) + " >" +
                          shell_quote(log) + " 2>&1";
  const int status = std::system(cmd.c_str());
  std::string err;
  {
    std::ifstream in(log);
    std::getline(in, err);
  }
  std::remove(log.c_str());
  if (status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0) return true;
  if (why) *why = err.empty() ? "'" + cmd + "' failed" : err;
  return false;
}

namespace {
// ffmpeg's output options for a clip at `path`, by its extension; nullptr for a format write_clip does not write.
const char* clip_codec(const std::string& path) {
  const auto dot = path.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : path.substr(dot);
  if (ext == ".gif") return "-filter_complex \"split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse\" -loop 0";
  if (ext == ".mp4") return "-c:v libx264 -pix_fmt yuv420p -preset veryfast -crf 23 -movflags +faststart";
  return nullptr;
}
}  // namespace

bool clip_format_known(const std::string& path) { return clip_codec(path) != nullptr; }

void write_clip(const std::vector<Image>& frames, double fps, const std::string& path) {
  if (frames.empty()) throw std::invalid_argument("clip '" + path + "': no frames");
  const char* codec_options = clip_codec(path);
  if (!codec_options) throw std::invalid_argument("clip '" + path + "': unknown format (.gif or .mp4)");
  const std::string codec = codec_options;
  const auto dot = path.rfind('.');  // a known format has its extension
  const std::string ext = path.substr(dot);
  {
    const auto slash = path.rfind('/');
    const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash ? slash : 1);
    struct stat st;
    if (stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
      throw std::runtime_error("clip '" + path + "': no directory '" + dir + "'");
  }
  const int W = frames[0].width, H = frames[0].height;
  const std::string tmp = path.substr(0, dot) + ".part" + ext, errfile = path + ".ffmpeg.log";
  char rate[32];
  std::snprintf(rate, sizeof rate, "%.6g", fps);
  const std::string cmd = "ffmpeg -nostdin -y -loglevel error -f rawvideo -pix_fmt rgb24 -s " + std::to_string(W) + "x" +
                          std::to_string(H) + " -r " + rate + " -i - " + codec + " " + shell_quote(tmp) + " 2>" +
                          shell_quote(errfile);
  static std::once_flag no_sigpipe;  // an encoder that dies must give an error here, not kill the process
  std::call_once(no_sigpipe, [] { std::signal(SIGPIPE, SIG_IGN); });
  FILE* p = popen(cmd.c_str(), "w");
  if (!p) throw std::runtime_error("clip '" + path + "': cannot start ffmpeg");
  bool ok = true;
  for (const Image& f : frames) {
    if (f.width != W || f.height != H) {
      ok = false;
      break;
    }
    if (std::fwrite(f.rgb.data(), 1, f.rgb.size(), p) != f.rgb.size()) {
      ok = false;
      break;
    }
  }
  const int status = pclose(p);
  std::string err;
  {
    std::ifstream in(errfile);
    std::getline(in, err, '\0');
  }
  std::remove(errfile.c_str());
  if (!ok || status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::remove(tmp.c_str());
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127) err = "ffmpeg not found (Debian package ffmpeg)";
    throw std::runtime_error("clip '" + path + "': " + (ok ? "ffmpeg failed: " + err : "frames of different sizes"));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error("clip '" + path + "': cannot rename " + tmp);
}

}  // namespace hsbc
