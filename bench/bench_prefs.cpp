// Preference server benchmark client (needs a running master and preference_server; bench/prefs_bench.sh sets
// them up). Submits `count` queries of cartpole-sized segments (L = 50, d = 6, nq = nv = 2) in groups of 10, then
// answers them one service call at a time over a persistent connection, printing the acknowledged answers per
// second. With ack_file=PATH, every acknowledged id is appended to PATH (flushed) as soon as it is acknowledged, and
// the client stops at the first failed call (the server was killed).
//   hsbc_bench_prefs [count=5000] [ack_file=PATH] [server=preference_server]
#include <ros/ros.h>

#include <chrono>
#include <cstdio>
#include <map>

#include <hsbc_alignment/AnswerQuery.h>
#include <hsbc_alignment/SubmitQueries.h>

#include "bench_common.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/ros/conversions.hpp"

int main(int argc, char** argv) {
  ros::init(argc, argv, "hsbc_bench_prefs", ros::init_options::AnonymousName);
  std::map<std::string, std::string> a{{"count", "5000"}, {"ack_file", ""}, {"server", "preference_server"}};
  if (!hsbc_bench::parse_args(argc, argv, a, "hsbc_bench_prefs [count=N] [ack_file=PATH] [server=NAME]")) return 2;
  const int count = std::stoi(a["count"]);
  const std::string server = a["server"];
  ros::NodeHandle nh;
  if (!ros::service::waitForService(server + "/submit", ros::Duration(30))) {
    std::fprintf(stderr, "hsbc_bench_prefs: no %s/submit\n", server.c_str());
    return 1;
  }
  auto submit = nh.serviceClient<hsbc_alignment::SubmitQueries>(server + "/submit", true);
  auto answer = nh.serviceClient<hsbc_alignment::AnswerQuery>(server + "/answer", true);
  hsbc::Rng rng(1);
  auto segment = [&](int start) {
    hsbc::Segment s;
    s.features = hsbc::MatrixXf::Random(6, 50);
    s.true_reward.assign(50, 0.0);
    for (auto& r : s.true_reward) r = rng.uniform();
    s.qpos = Eigen::MatrixXd::Random(2, 50);
    s.qvel = Eigen::MatrixXd::Random(2, 50);
    s.traj_seed = rng();
    s.start = start;
    return s;
  };
  const auto t0 = std::chrono::steady_clock::now();
  for (int g = 0; g < count; g += 10) {
    hsbc_alignment::SubmitQueries srv;
    srv.request.group = g;
    for (int i = g; i < std::min(count, g + 10); ++i) {
      hsbc::Query q;
      q.id = i;
      q.first = segment(i % 50);
      q.second = segment((i + 7) % 50);
      srv.request.queries.push_back(hsbc_ros::to_msg(q));
    }
    if (!submit.call(srv) || !srv.response.success) {
      std::fprintf(stderr, "hsbc_bench_prefs: submit failed: %s\n", srv.response.message.c_str());
      return 1;
    }
  }
  const double t_submit = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  FILE* ack = a["ack_file"].empty() ? nullptr : std::fopen(a["ack_file"].c_str(), "w");
  int acked = 0;
  const auto t1 = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) {
    hsbc_alignment::AnswerQuery srv;
    srv.request.query_id = i;
    srv.request.answer = static_cast<uint8_t>(i % 4);
    srv.request.answerer = "bench";
    if (!answer.call(srv)) break;  // the server is gone
    if (!srv.response.success) {
      std::fprintf(stderr, "hsbc_bench_prefs: answer %d refused: %s\n", i, srv.response.message.c_str());
      return 1;
    }
    ++acked;
    if (ack) {
      std::fprintf(ack, "%d\n", i);
      std::fflush(ack);
    }
  }
  const double t_answer = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  if (ack) std::fclose(ack);
  std::printf("submitted %d queries in %.2f s (%.0f/s); %d answers acknowledged in %.2f s: %.0f answers/s\n", count,
              t_submit, count / t_submit, acked, t_answer, acked / t_answer);
  return 0;
}
