// Offscreen rendering (OSMesa, no X server): images of the expected size, not blank, different for different
// states; a query's side-by-side frames; clips a person can open (GIF, MP4) written whole or not at all.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/render/offscreen_renderer.hpp"

using namespace hsbc;

namespace {
std::shared_ptr<Task> task(const std::string& name) {
  return std::make_shared<Task>(load_task_file(std::string(HSBC_TEST_CONFIG_DIR) + "/tasks/" + name + ".yaml"));
}
double pixel_std(const Image& im) {
  double m = 0, q = 0;
  for (uint8_t v : im.rgb) m += v;
  m /= im.rgb.size();
  for (uint8_t v : im.rgb) q += (v - m) * (v - m);
  return std::sqrt(q / im.rgb.size());
}
int differing_pixels(const Image& a, const Image& b) {
  int n = 0;
  for (size_t i = 0; i + 2 < a.rgb.size(); i += 3)
    if (std::abs(a.rgb[i] - b.rgb[i]) + std::abs(a.rgb[i + 1] - b.rgb[i + 1]) + std::abs(a.rgb[i + 2] - b.rgb[i + 2]) > 30) ++n;
  return n;
}
std::string head(const std::string& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string s(n, '\0');
  in.read(&s[0], static_cast<std::streamsize>(n));
  return s.substr(0, static_cast<size_t>(in.gcount()));
}
bool exists(const std::string& p) { return static_cast<bool>(std::ifstream(p)); }
}  // namespace

TEST(Render, CartpoleImagesHaveTheSizeAreNotBlankAndDifferBetweenStates) {
  auto t = task("cartpole");
  OffscreenRenderer r(t, 160, 120);
  const double down[2] = {0.0, M_PI}, up[2] = {0.0, 0.0}, moved[2] = {1.0, 0.0};
  const Image a = r.render(down), b = r.render(up), c = r.render(moved);
  EXPECT_EQ(a.width, 160);
  EXPECT_EQ(a.height, 120);
  ASSERT_EQ(a.rgb.size(), 160u * 120u * 3u);
  EXPECT_GT(pixel_std(a), 10.0) << "a blank image";
  EXPECT_GT(differing_pixels(a, b), 100) << "pole down and up look the same";
  EXPECT_GT(differing_pixels(b, c), 100) << "the cart moved but the image did not";
  const Image a2 = r.render(down);
  EXPECT_EQ(a.rgb, a2.rgb) << "the same state renders the same";
  const Image captioned = r.render(down, "1");
  EXPECT_GT(differing_pixels(a, captioned), 10) << "the caption is drawn";
}

TEST(Render, WalkerIsFollowedByItsCamera) {
  auto t = task("walker");
  OffscreenRenderer r(t, 128, 96);
  std::vector<double> q0(t->model()->qpos0, t->model()->qpos0 + t->nq()), q1 = q0;
  q1[1] += 3.0;  // rootx (qpos[1]; rootz is qpos[0]): 3 m further on, the tracking camera keeps it in view
  const Image a = r.render(q0.data()), b = r.render(q1.data());
  EXPECT_GT(pixel_std(a), 10.0);
  EXPECT_GT(pixel_std(b), 10.0) << "the walker left the picture";
  // the camera is on the body at every frame, whatever was rendered before (a query's two clips alternate)
  OffscreenRenderer fresh(t, 128, 96);
  EXPECT_EQ(fresh.render(q1.data()).rgb, b.rgb) << "the view lags behind the body";
  EXPECT_EQ(r.render(q0.data()).rgb, a.rgb);
}

// A model brought without a camera block, standing 5 m from the origin: the clips frame it (the model's own centre
// and extent), so moving its arm changes the picture. (A view fixed on the origin would not see it at all.)
TEST(Render, AModelWithoutACameraBlockIsFramed) {
  const std::string dir = ::testing::TempDir();
  std::ofstream(dir + "away.xml") << R"(<mujoco><worldbody><light pos="5 0 4"/>
      <body pos="5 0 1"><joint name="j" type="hinge" axis="0 1 0"/><geom type="capsule" fromto="0 0 0 0.8 0 0" size="0.1"/>
      </body></worldbody><actuator><motor joint="j"/></actuator></mujoco>)";
  std::ofstream(dir + "away.yaml") << "name: away\nmodel_file: away.xml\nfeatures: [{type: qpos}]\n";
  auto t = std::make_shared<Task>(load_task_file(dir + "away.yaml"));
  OffscreenRenderer r(t, 128, 96);
  const double level[1] = {0.0}, raised[1] = {-1.2};
  const Image a = r.render(level), b = r.render(raised);
  EXPECT_GT(differing_pixels(a, b), 200) << "the arm moved out of sight of the camera";
}

TEST(Render, BadCameraSettingsNameTheField) {
  TaskSpec s = load_task_file(std::string(HSBC_TEST_CONFIG_DIR) + "/tasks/cartpole.yaml");
  s.camera.camera = "nope";
  try {
    OffscreenRenderer r(std::make_shared<Task>(s), 64, 64);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("task.camera.camera"), std::string::npos) << e.what();
  }
  s.camera.camera.clear();
  s.camera.track_body = "nobody";
  EXPECT_THROW(OffscreenRenderer(std::make_shared<Task>(s), 64, 64), std::invalid_argument);
  EXPECT_THROW(OffscreenRenderer(task("cartpole"), 8, 64), std::invalid_argument);
}

TEST(Render, QueryClipsSideBySide) {
  auto t = task("cartpole");
  MppiPlanner p(t, 1);
  RolloutRequest rr;
  rr.mode = PolicyMode::kRandom;
  rr.length = 60;
  rr.seed = 3;
  const Trajectory tr = p.rollout(rr);
  Query q;
  q.id = 7;
  q.first = make_segment(tr, 0, 50);
  q.second = make_segment(tr, 10, 50);
  OffscreenRenderer r(t, 96, 72);
  const double dt = tr.dt;  // 0.05 s: at 10 fps a frame every 2 steps
  const std::vector<Image> frames = render_query_frames(r, q, dt, 10.0);
  ASSERT_EQ(frames.size(), 25u);
  EXPECT_EQ(frames[0].width, 2 * 96 + 4);
  EXPECT_EQ(frames[0].height, 72);
  EXPECT_GT(differing_pixels(frames.front(), frames.back()), 20) << "the clip does not move";

  const std::string dir = ::testing::TempDir();
  const std::string gif = dir + "hsbc_query_7.gif", mp4 = dir + "hsbc_query_7.mp4";
  std::remove(gif.c_str());
  std::remove(mp4.c_str());
  write_clip(frames, 10.0, gif);
  EXPECT_EQ(head(gif, 6), "GIF89a");
  write_clip(frames, 10.0, mp4);
  EXPECT_EQ(head(mp4, 12).substr(4, 4), "ftyp");
  EXPECT_FALSE(exists(dir + "hsbc_query_7.part.gif")) << "the partial file is renamed";
  EXPECT_THROW(write_clip(frames, 10.0, dir + "x.avi"), std::invalid_argument);
  EXPECT_THROW(write_clip({}, 10.0, gif), std::invalid_argument);
  try {
    write_clip(frames, 10.0, "/nonexistent/dir/q.gif");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/q.gif"), std::string::npos) << e.what();
  }
  Query bad = q;
  bad.first.qpos.resize(0, 0);
  EXPECT_THROW(render_query_frames(r, bad, dt, 10.0), std::invalid_argument);
}
