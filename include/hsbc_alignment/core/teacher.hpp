#pragma once
// Synthetic teachers. A teacher sees only the two segments of a query (their per-step true rewards come from the
// task's ground-truth reward) and answers FIRST / SECOND / EQUAL / SKIP. Teachers are pipelines of stages,
// written "stage[:param]+stage[:param]...", applied in order to each batch of queries:
//   labellers (set the label):  oracle            the higher mean true reward wins
//                               stoc:BETA         P(first) = sigmoid(BETA * (R0 - R1)) on segment mean rewards
//                               myopic:GAMMA      compares sum_t GAMMA^(T-1-t) r_t (later steps weigh more)
//   modifiers (change labels):  mistake:EPS       flips each FIRST/SECOND label with probability EPS
//                               flips:E           flips exactly E of the batch's FIRST/SECOND labels (the paper's)
//                               equal:DELTA       EQUAL when |R0 - R1| < DELTA (mean rewards)
//                               skip:THRESH       SKIP when both mean rewards are below THRESH
// A pipeline that starts with a modifier starts with oracle. Examples: "oracle", "flips:2", "stoc:5+mistake:0.2".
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
  /// The answer stream's state (checkpoints).
  Rng& rng() { return rng_; }

 private:
  std::string spec_;
  std::vector<Stage> stages_;
  Rng rng_;
};

}  // namespace hsbc
