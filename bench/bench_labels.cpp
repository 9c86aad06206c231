// hsbc_bench_labels: what a session's learned reward makes of the segments it was taught with.
//   hsbc_bench_labels DIR [DIR ...]      DIR: a session directory (its checkpoint.bin: the last round's ensemble)
// For every labelled segment (both of each pair) the ensemble-mean reward per step and the members' spread per step,
// against the segment's true reward per step: their Pearson correlation over all segments and over the last 30
// rounds' (the ones the latest reward was shown), the true reward of the 5 % the learned reward rates highest against
// the 5 % that are truly best, and how many segments sit at the networks' tanh ceiling (>= 0.95 per step, where a
// better segment can no longer be rated higher); then the same for the trajectory buffer (the latest training
// rollouts, each scored whole). Prints a Markdown table; needs a task with a ground truth.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/session.hpp"

using namespace hsbc;

namespace {
struct Scored {
  double learned = 0, spread = 0, truth = 0;
  int round = 0;
};

Scored score(const RewardEnsemble& e, const MatrixXf& features, const std::vector<double>& truth, int round) {
  MlpWorkspace ws;
  MatrixXf out;  // members x steps
  e.forward_all(features, ws, out);
  Scored s;
  s.round = round;
  for (int t = 0; t < out.cols(); ++t) {
    const Eigen::ArrayXd r = out.col(t).cast<double>().array();
    s.learned += r.mean();
    s.spread += std::sqrt((r - r.mean()).square().mean());
  }
  s.learned /= out.cols();
  s.spread /= out.cols();
  for (double v : truth) s.truth += v / truth.size();
  return s;
}

double correlation(const std::vector<Scored>& v) {
  double ma = 0, mb = 0, ab = 0, aa = 0, bb = 0;
  for (const auto& s : v) ma += s.learned / v.size(), mb += s.truth / v.size();
  for (const auto& s : v) {
    ab += (s.learned - ma) * (s.truth - mb);
    aa += (s.learned - ma) * (s.learned - ma);
    bb += (s.truth - mb) * (s.truth - mb);
  }
  return ab / std::sqrt(aa * bb);
}

template <typename Key>
double mean_truth_of_top(std::vector<Scored> v, Key key, double share, double* learned = nullptr) {
  std::sort(v.begin(), v.end(), [&](const Scored& a, const Scored& b) { return key(a) > key(b); });
  const size_t k = std::max<size_t>(1, static_cast<size_t>(share * v.size()));
  double t = 0, l = 0;
  for (size_t i = 0; i < k; ++i) t += v[i].truth / k, l += v[i].learned / k;
  if (learned) *learned = l;
  return t;
}

std::vector<std::string> buffers;  // printed below the table

void report(const std::string& dir) {
  const SessionCheckpoint c = read_checkpoint_file(Session::checkpoint_path(dir));
  RewardEnsemble e(c.members, c.input_dim, 1, c.hidden);
  if (e.num_params() != c.num_params) throw std::runtime_error(dir + ": the checkpoint's networks are not this build's");
  for (int m = 0; m < c.members; ++m)
    std::memcpy(e.params(m), c.params.data() + static_cast<size_t>(m) * c.num_params, sizeof(float) * c.num_params);
  std::vector<Scored> segs, late;
  for (const auto& l : c.labels)
    for (const Segment* s : {&l.query.first, &l.query.second}) {
      if (s->true_reward.empty()) throw std::runtime_error(dir + ": the labelled segments carry no true reward");
      segs.push_back(score(e, s->features, s->true_reward, l.query.round));
    }
  if (segs.empty()) throw std::runtime_error(dir + ": no label yet");
  int last = 0;
  for (const auto& s : segs) last = std::max(last, s.round);
  for (const auto& s : segs)
    if (s.round > last - 30) late.push_back(s);
  double spread = 0, top_learned = 0;
  size_t ceiling = 0;
  for (const auto& s : segs) spread += s.spread / segs.size(), ceiling += s.learned >= 0.95;
  const double top_by_learned = mean_truth_of_top(segs, [](const Scored& s) { return s.learned; }, 0.05);
  const double top_by_truth = mean_truth_of_top(segs, [](const Scored& s) { return s.truth; }, 0.05, &top_learned);
  const double best_truth = mean_truth_of_top(segs, [](const Scored& s) { return s.truth; }, 0.0);
  std::printf("| %s | %d | %zu | %.3f | %.3f | %.3f | %.3f (%.3f) | %.3f | %.1f %% | %.3f |\n", dir.c_str(), c.round,
              segs.size(), correlation(segs), correlation(late), top_by_learned, top_by_truth, top_learned, best_truth,
              100.0 * ceiling / segs.size(), spread);
  std::string buf;
  for (const auto& t : c.buffer) {
    if (t->true_reward.empty()) continue;
    const Scored s = score(e, t->features, t->true_reward, 0);
    char b[64];
    std::snprintf(b, sizeof b, "%s%.2f/%.2f", buf.empty() ? "" : ", ", s.learned, s.truth);
    buf += b;
  }
  buffers.push_back("- " + dir + ": " + buf);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: hsbc_bench_labels SESSION_DIR [SESSION_DIR ...]\n");
    return argc < 2 ? 2 : 0;
  }
  std::printf("| session | rounds | labelled segments | pearson (all) | pearson (last 30 rounds) | true reward of the top 5 %% "
              "by the learned one | of the top 5 %% by truth (their learned) | best true | at the ceiling (>= 0.95) | "
              "members' spread |\n|---|---|---|---|---|---|---|---|---|---|\n");
  try {
    for (int i = 1; i < argc; ++i) report(argv[i]);
    std::printf("\nThe trajectory buffer (the latest training rollouts, newest first), learned / true reward per step:\n");
    for (const auto& b : buffers) std::printf("%s\n", b.c_str());
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "hsbc_bench_labels: %s\n", ex.what());
    return 1;
  }
  return 0;
}
