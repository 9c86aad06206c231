#include "hsbc_alignment/core/query.hpp"

#include <stdexcept>

namespace hsbc {

void QuerySettings::validate() const {
  if (buffer_size < 1) throw std::invalid_argument("buffer_size: must be >= 1");
  if (segment_length < 2) throw std::invalid_argument("segment_length: must be >= 2");
  if (pairs_per_traj < 1) throw std::invalid_argument("pairs_per_traj: must be >= 1");
  if (!(eta >= 0.0 && eta <= 1.0)) throw std::invalid_argument("eta: must be in [0, 1]");
}

double disagreement_from_returns(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t M = a.size();
  if (M == 0 || b.size() != M) throw std::invalid_argument("disagreement: member counts differ or are zero");
  size_t plus = 0;
  for (size_t m = 0; m < M; ++m) plus += a[m] > b[m] ? 1 : 0;
  const double np = static_cast<double>(plus), nm = static_cast<double>(M - plus);
  return 4.0 * np * nm / (static_cast<double>(M) * static_cast<double>(M));
}

double disagreement(const RewardEnsemble& e, const Segment& first, const Segment& second, MlpWorkspace& ws) {
  const int M = e.members();
  std::vector<double> ra(M), rb(M);
  for (int m = 0; m < M; ++m) {
    e.forward(m, first.features, ws);
    ra[m] = ws.out.mean();
    e.forward(m, second.features, ws);
    rb[m] = ws.out.mean();
  }
  return disagreement_from_returns(ra, rb);
}

QueryGenerator::QueryGenerator(const QuerySettings& s) : s_(s) { s_.validate(); }

// Every segment of every pair is scored by every member in one batched pass.
std::vector<Query> QueryGenerator::score(std::vector<std::pair<Segment, Segment>>& pairs, const RewardEnsemble& e) {
  std::vector<Query> out;
  if (pairs.empty()) return out;
  const int L = s_.segment_length, M = e.members();
  const int n = static_cast<int>(pairs.size());
  MatrixXf x(e.input_dim(), static_cast<Eigen::Index>(2 * n) * L);
  for (int j = 0; j < n; ++j) {
    x.middleCols(static_cast<Eigen::Index>(2 * j) * L, L) = pairs[j].first.features;
    x.middleCols(static_cast<Eigen::Index>(2 * j + 1) * L, L) = pairs[j].second.features;
  }
  MatrixXf all;
  e.forward_all(x, ws_, all);
  for (int j = 0; j < n; ++j) {
    std::vector<double> ra(M), rb(M);
    for (int m = 0; m < M; ++m) {
      ra[m] = all.row(m).segment(static_cast<Eigen::Index>(2 * j) * L, L).mean();
      rb[m] = all.row(m).segment(static_cast<Eigen::Index>(2 * j + 1) * L, L).mean();
    }
    Query q;
    q.disagreement = disagreement_from_returns(ra, rb);
    q.first = std::move(pairs[j].first);
    q.second = std::move(pairs[j].second);
    out.push_back(std::move(q));
  }
  return out;
}

std::vector<Query> QueryGenerator::resample_buffer(int n, const RewardEnsemble& e, Rng& rng) {
  const int B = static_cast<int>(buffer_.size());
  std::vector<std::pair<Segment, Segment>> pairs;
  if (B < 2) return {};
  const int L = s_.segment_length;
  for (int i = 0; i < n; ++i) {
    const int a = static_cast<int>(rng.below(B));
    int b = static_cast<int>(rng.below(B - 1));
    if (b >= a) ++b;
    const auto& ta = *buffer_[a];
    const auto& tb = *buffer_[b];
    pairs.emplace_back(make_segment(ta, static_cast<int>(rng.below(ta.length() - L + 1)), L),
                       make_segment(tb, static_cast<int>(rng.below(tb.length() - L + 1)), L));
  }
  std::vector<Query> out = score(pairs, e);
  for (auto& q : out) q.buffer_pair = true;
  return out;
}

std::vector<Query> QueryGenerator::add_trajectory(std::shared_ptr<const Trajectory> traj, const RewardEnsemble& e,
                                                  Rng& rng) {
  std::vector<Query> out;
  const int L = s_.segment_length;
  if (!traj || traj->length() < L) return out;  // too short to cut a segment from: not buffered
  std::vector<std::pair<Segment, Segment>> pairs;
  for (const auto& old : buffer_) {
    for (int p = 0; p < s_.pairs_per_traj; ++p) {
      const int s0 = static_cast<int>(rng.below(traj->length() - L + 1));
      const int s1 = static_cast<int>(rng.below(old->length() - L + 1));
      pairs.emplace_back(make_segment(*traj, s0, L), make_segment(*old, s1, L));
    }
  }
  out = score(pairs, e);
  buffer_.push_front(std::move(traj));
  while (static_cast<int>(buffer_.size()) > s_.buffer_size) buffer_.pop_back();
  return out;
}

}  // namespace hsbc
