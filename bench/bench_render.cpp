// Rendering a query's clip: for each task, a query of two 50-step segments (from a random-policy rollout) is
// rendered side by side offscreen (OSMesa) and encoded with ffmpeg as GIF and MP4; prints the time of each stage
// (median of `repeats`) and writes a markdown table. This is the work between a query being submitted and its clip
// being ready (the clip renderer hears of a query within the server's publish period, 0.05 s by default).
//   hsbc_bench_render [tasks=cartpole,walker] [width=320] [height=240] [fps=20] [repeats=5] [out=FILE]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <sys/stat.h>

#include "bench_common.hpp"
#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/render/offscreen_renderer.hpp"

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
long file_size(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0 ? static_cast<long>(st.st_size) : -1;
}
}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a{{"tasks", "cartpole,walker"}, {"width", "320"}, {"height", "240"},
                                       {"fps", "20"}, {"repeats", "5"}, {"out", ""}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_render [tasks=cartpole,walker] [width=320] [height=240] [fps=20] [repeats=5] [out=FILE]"))
    return 2;
  using Clock = std::chrono::steady_clock;
  auto secs = [](Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  try {
    hsbc::ClipSettings cs;
    cs.width = std::stoi(a["width"]);
    cs.height = std::stoi(a["height"]);
    cs.fps = std::stod(a["fps"]);
    cs.validate();
    const int repeats = std::max(1, std::stoi(a["repeats"]));
    std::ostringstream md;
    md << "# Query clips: rendering and encoding\n\n"
       << "commit " << hsbc_bench::commit() << ", " << hsbc_bench::today() << ", " << hsbc_bench::machine() << "\n\n"
       << "command: `hsbc_bench_render tasks=" << a["tasks"] << " width=" << cs.width << " height=" << cs.height
       << " fps=" << cs.fps << " repeats=" << repeats << "` (median of the repeats; OSMesa software rendering, one thread)\n\n"
       << "| task | view | frames | render s | GIF encode s | GIF total s | GIF KiB | MP4 encode s | MP4 total s | MP4 KiB |\n"
       << "|---|---|---|---|---|---|---|---|---|---|\n";
    std::stringstream tasks(a["tasks"]);
    for (std::string name; std::getline(tasks, name, ',');) {
      auto task = std::make_shared<const hsbc::Task>(hsbc::load_task_file(hsbc::resolve_task(name, hsbc::default_config_dir())));
      hsbc::MppiPlanner planner(task, 1);
      hsbc::RolloutRequest rr;
      rr.mode = hsbc::PolicyMode::kRandom;
      rr.length = 110;
      rr.seed = 5;
      const hsbc::Trajectory t = planner.rollout(rr);
      hsbc::Query q;
      q.id = 1;
      q.first = hsbc::make_segment(t, 0, 50);
      q.second = hsbc::make_segment(t, 55, 50);
      hsbc::OffscreenRenderer r(task, cs.width, cs.height);
      std::vector<double> tr, tg, tm;
      size_t frames = 0;
      const std::string gif = "/tmp/hsbc_bench_clip.gif", mp4 = "/tmp/hsbc_bench_clip.mp4";
      for (int i = 0; i < repeats; ++i) {
        auto t0 = Clock::now();
        const auto f = hsbc::render_query_frames(r, q, t.dt, cs.fps);
        tr.push_back(secs(t0));
        frames = f.size();
        t0 = Clock::now();
        hsbc::write_clip(f, cs.fps, gif);
        tg.push_back(secs(t0));
        t0 = Clock::now();
        hsbc::write_clip(f, cs.fps, mp4);
        tm.push_back(secs(t0));
      }
      char row[512];
      std::snprintf(row, sizeof row, "| %s | %dx%d (x2) | %zu | %.3f | %.3f | %.3f | %.0f | %.3f | %.3f | %.0f |\n", name.c_str(),
                    cs.width, cs.height, frames, median(tr), median(tg), median(tr) + median(tg), file_size(gif) / 1024.0,
                    median(tm), median(tr) + median(tm), file_size(mp4) / 1024.0);
      md << row;
      std::remove(gif.c_str());
      std::remove(mp4.c_str());
    }
    std::cout << md.str();
    if (!a["out"].empty()) std::ofstream(a["out"]) << md.str();
  } catch (const std::exception& e) {
    std::cerr << "hsbc_bench_render: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
