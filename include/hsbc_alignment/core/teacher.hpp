#pragma once
// Synthetic teachers. A teacher sees only the two segments of a query (their per-step true rewards come from the
// task's ground-truth reward) and answers FIRST / SECOND / EQUAL / SKIP. Teachers are pipelines of stages,
// written "stage[:param]+stage[:param]...", applied in order to each batch of queries. The names are B-Pref's
// (Lee et al. 2021, the paper's teachers), a missing parameter the paper's setting: G is a segment's return, the
// sum of its true rewards.
//   labellers (set the label):  oracle            the higher return wins
//                               stoc:BETA         P(first) = sigmoid(BETA * (G0 - G1)) (B-Pref's "Stoc"; 5)
//                               myopic:GAMMA      compares sum_t GAMMA^(T-1-t) r_t, later steps weigh more
//                                                 (B-Pref's "Myopic"; 0.98)
//                               stoc_mean:BETA    P(first) = sigmoid(BETA * (mean r0 - mean r1)): on mean rewards,
//                                                 i.e. stoc with BETA / segment length (earlier versions' stoc)
//   modifiers (change labels):  mistake:EPS       flips each FIRST/SECOND label with probability EPS (B-Pref's
//                                                 "Mistake"; 0.2)
//                               flips:E           flips exactly E of the batch's FIRST/SECOND labels (the paper's
//                                                 error rates E / 10)
//                               equal:EPS         EQUAL when |G0 - G1| < EPS * Gbar (B-Pref's "Equal"; 0.1)
//                               skip:EPS          SKIP when both G0 and G1 <= EPS * Gbar (B-Pref's "Skip"; 0.1)
//                               equal_abs:DELTA   EQUAL when |mean r0 - mean r1| < DELTA (earlier versions' equal)
//                               skip_abs:THRESH   SKIP when both mean rewards are below THRESH (earlier versions' skip)
// Gbar is the mean return of every segment the teacher has been asked about so far, this batch's included: B-Pref
// scales its thresholds by the mean return of recent training episodes over a segment's length, which a teacher
// that sees only queries estimates from their segments (query selection favours disagreement, so it is not quite
// the episodes' mean). With negative returns Gbar is negative, and so are the thresholds, as in B-Pref.
// A pipeline that starts with a modifier starts with oracle. Examples: "oracle", "flips:2", "stoc:1+mistake:0.1".
#include <string>
#include <vector>

#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

class Teacher {
 public:
  struct Stage {
    std::string kind;
    double param = 0;
  };
  /// Throws std::invalid_argument("teacher: ...") for an unknown stage or a bad parameter.
  Teacher(const std::string& spec, uint64_t seed);
  /// Answers a batch; seeded and stateful (the n-th batch's answers depend only on the seed and n).
  std::vector<Answer> answer(const std::vector<const Query*>& batch);
  std::vector<Answer> answer(const std::vector<Query>& batch);
  const std::string& spec() const { return spec_; }
  const std::vector<Stage>& stages() const { return stages_; }
  /// The answer stream's state and the segments seen so far (checkpoints).
  Rng& rng() { return rng_; }
  double seen_return_sum() const { return seen_sum_; }
  int64_t seen_segments() const { return seen_; }
  void set_seen(double return_sum, int64_t segments) { seen_sum_ = return_sum, seen_ = segments; }
  /// The same state as one line of text (a teacher node keeps it where a restarted teacher finds it):
  /// restore_state(save_state()) continues the answer stream exactly. restore_state throws std::invalid_argument
  /// naming what is wrong with a malformed line, changing nothing.
  std::string save_state() const;
  void restore_state(const std::string& line);

 private:
  std::string spec_;
  std::vector<Stage> stages_;
  Rng rng_;
  double seen_sum_ = 0;  // returns of every segment asked about so far
  int64_t seen_ = 0;     // ... and their number
};

}  // namespace hsbc
