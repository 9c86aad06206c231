// Preference server benchmark client (needs a running master and preference_server; bench/prefs_bench.sh sets
// them up). Submits `count` queries of cartpole-sized segments (L = 50, d = 6, nq = nv = 2) in groups of 10, then
// answers them one service call at a time over a persistent connection, printing the acknowledged answers per
// second. With ack_file=PATH, every acknowledged id is appended to PATH (flushed) as soon as it is acknowledged, and
// the client stops at the first failed call (the server was killed).
// With clients=N (load), N answering clients run at once for `seconds`, beside a submitter that keeps about 200
// queries pending (as a learner would): each client polls ~pending (headers only) every 5th answer, answers a pending
// query of its own seeded choice, and after each accepted answer sends a second one to the same query, which must be
// refused. Clients racing for one query: exactly one may be accepted, the others refused as already answered. Every
// accepted id goes to ack_file; the script compares it with the dataset.
//   hsbc_bench_prefs [count=5000] [ack_file=PATH] [server=preference_server] [clients=N seconds=S]
#include <ros/ros.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <hsbc_alignment/AnswerQuery.h>
#include <hsbc_alignment/ListPending.h>
#include <hsbc_alignment/SubmitQueries.h>

#include "bench_common.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/ros/conversions.hpp"

namespace {

template <class MakeSegment>
int load(ros::NodeHandle& nh, const std::string& server, int clients, double seconds, const std::string& ack_path,
         MakeSegment& segment) {
  std::atomic<bool> stop{false};
  std::atomic<long> answers{0}, polls{0}, races{0}, seconds_sent{0}, seconds_refused{0}, errors{0};
  std::mutex mu;
  std::set<int64_t> accepted;
  long accepted_twice = 0;
  FILE* ack = ack_path.empty() ? nullptr : std::fopen(ack_path.c_str(), "w");
  std::mutex seg_mu;  // the segment maker's generator
  std::thread submitter([&] {
    auto submit = nh.serviceClient<hsbc_alignment::SubmitQueries>(server + "/submit", true);
    auto pending = nh.serviceClient<hsbc_alignment::ListPending>(server + "/pending", true);
    int64_t next = 0;
    while (!stop) {
      hsbc_alignment::ListPending lp;
      lp.request.with_segments = false;
      if (!pending.call(lp)) break;
      if (lp.response.headers.size() >= 200) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
      hsbc_alignment::SubmitQueries srv;
      srv.request.group = next;
      for (int i = 0; i < 10; ++i, ++next) {
        hsbc::Query q;
        q.id = next;
        std::lock_guard<std::mutex> lk(seg_mu);
        q.first = segment(static_cast<int>(next % 50));
        q.second = segment(static_cast<int>((next + 7) % 50));
        srv.request.queries.push_back(hsbc_ros::to_msg(q));
      }
      if (!submit.call(srv) || !srv.response.success) ++errors;
    }
  });
  std::vector<std::thread> ts;
  for (int c = 0; c < clients; ++c)
    ts.emplace_back([&, c] {
      auto answer = nh.serviceClient<hsbc_alignment::AnswerQuery>(server + "/answer", true);
      auto pending = nh.serviceClient<hsbc_alignment::ListPending>(server + "/pending", true);
      hsbc::Rng rng(100 + static_cast<uint64_t>(c));
      std::vector<int64_t> view;
      for (long n = 0; !stop; ++n) {
        if (n % 5 == 0 || view.empty()) {
          hsbc_alignment::ListPending lp;
          lp.request.with_segments = false;
          if (!pending.call(lp)) {
            ++errors;
            return;
          }
          ++polls;
          view.clear();
          for (const auto& h : lp.response.headers) view.push_back(h.id);
          if (view.empty()) continue;
        }
        const size_t k = static_cast<size_t>(rng.below(view.size()));
        const int64_t id = view[k];
        view.erase(view.begin() + static_cast<long>(k));
        hsbc_alignment::AnswerQuery srv;
        srv.request.query_id = id;
        srv.request.answer = static_cast<uint8_t>(id % 4);
        srv.request.answerer = "client" + std::to_string(c);
        if (!answer.call(srv)) {
          ++errors;
          return;
        }
        if (!srv.response.success) {
          if (srv.response.message.find("already answered") != std::string::npos) ++races;
          else ++errors;
          continue;
        }
        ++answers;
        {
          std::lock_guard<std::mutex> lk(mu);
          if (!accepted.insert(id).second) ++accepted_twice;
          if (ack) {
            std::fprintf(ack, "%lld\n", static_cast<long long>(id));
            std::fflush(ack);
          }
        }
        hsbc_alignment::AnswerQuery again = srv;  // a second answer to the same query: refused
        again.request.answer = static_cast<uint8_t>((id + 1) % 4);
        ++seconds_sent;
        if (answer.call(again) && !again.response.success &&
            again.response.message.find("already answered") != std::string::npos)
          ++seconds_refused;
      }
    });
  const auto t0 = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  for (auto& t : ts) t.join();
  submitter.join();
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (ack) std::fclose(ack);
  std::printf("%d clients, %.1f s: %ld answers acknowledged (%.0f/s), %ld polls of ~pending (%.0f/s), %ld races refused "
              "as already answered, %ld of %ld second answers refused, %ld acknowledged twice, %ld errors\n",
              clients, t, answers.load(), answers / t, polls.load(), polls / t, races.load(), seconds_refused.load(),
              seconds_sent.load(), accepted_twice, errors.load());
  return errors == 0 && accepted_twice == 0 && seconds_refused == seconds_sent ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "hsbc_bench_prefs", ros::init_options::AnonymousName);
  std::map<std::string, std::string> a{{"count", "5000"}, {"ack_file", ""}, {"server", "preference_server"},
                                       {"clients", "0"}, {"seconds", "10"}};
  if (!hsbc_bench::parse_args(argc, argv, a,
                              "hsbc_bench_prefs [count=N] [ack_file=PATH] [server=NAME] [clients=N seconds=S]"))
    return 2;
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
  if (std::stoi(a["clients"]) > 0)
    return load(nh, server, std::stoi(a["clients"]), std::stod(a["seconds"]), a["ack_file"], segment);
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
