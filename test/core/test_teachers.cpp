// Synthetic teachers: every teacher's statistics, seeding, composition and bad specifications.
#include <gtest/gtest.h>

#include <cmath>

#include "hsbc_alignment/core/teacher.hpp"

using namespace hsbc;

namespace {
Segment seg(const std::vector<double>& r) {
  Segment s;
  s.features = MatrixXf::Zero(1, static_cast<int>(r.size()));
  s.true_reward = r;
  return s;
}
Query query(double r0, double r1, int len = 10) {
  Query q;
  q.first = seg(std::vector<double>(len, r0));
  q.second = seg(std::vector<double>(len, r1));
  return q;
}
// n queries whose true preference is known: even ones prefer first.
std::vector<Query> known(int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<Query> qs;
  for (int i = 0; i < n; ++i) {
    const double a = rng.uniform(0.3, 1.0), b = rng.uniform(0.0, 0.25);
    qs.push_back(i % 2 == 0 ? query(a, b) : query(b, a));
  }
  return qs;
}
int wrong(const std::vector<Query>& qs, const std::vector<Answer>& ans) {
  int w = 0;
  for (size_t i = 0; i < qs.size(); ++i) w += ans[i] != (i % 2 == 0 ? Answer::kFirst : Answer::kSecond);
  return w;
}
}  // namespace

TEST(Teacher, OracleIsAlwaysRight) {
  Teacher t("oracle", 1);
  const auto qs = known(200, 1);
  EXPECT_EQ(wrong(qs, t.answer(qs)), 0);
}

TEST(Teacher, MistakeFlipsTwentyPercent) {
  Teacher t("mistake:0.2", 7);
  const auto qs = known(2000, 2);
  int w = 0;
  for (int b = 0; b < 200; ++b) {
    std::vector<Query> batch(qs.begin() + b * 10, qs.begin() + b * 10 + 10);
    auto ans = t.answer(batch);
    for (int i = 0; i < 10; ++i) w += ans[i] != ((b * 10 + i) % 2 == 0 ? Answer::kFirst : Answer::kSecond);
  }
  EXPECT_GE(w, 340);  // 20 +- 3 % of 2000
  EXPECT_LE(w, 460);
}

TEST(Teacher, ExactFlipsPerBatch) {
  for (int e = 0; e <= 3; ++e) {
    Teacher t("flips:" + std::to_string(e), 3);
    for (int b = 0; b < 50; ++b) {
      const auto qs = known(10, 100 + b);
      EXPECT_EQ(wrong(qs, t.answer(qs)), e);
    }
  }
  Teacher t("flips:3", 4);
  const auto small = known(2, 5);
  EXPECT_EQ(wrong(small, t.answer(small)), 2);  // never more than the batch holds
}

// B-Pref's get_label: with beta > 0 the label is Bernoulli(softmax(beta [G0, G1])[1]) for "second", G the
// segment returns (sums), i.e. P(first) = sigmoid(beta (G0 - G1)); stoc_mean applies beta to mean rewards.
TEST(Teacher, StocFollowsB_PrefsLogisticLawOnReturns) {
  for (const char* kind : {"stoc", "stoc_mean"}) {
    const double beta = std::string(kind) == "stoc" ? 0.5 : 5.0;
    Teacher t(std::string(kind) + ":" + std::to_string(beta), 11);
    for (double delta : {-0.6, -0.2, 0.0, 0.03, 0.08}) {  // mean-reward differences over 10 steps
      std::vector<Query> qs(4000, query(0.5 + delta / 2, 0.5 - delta / 2));
      const auto ans = t.answer(qs);
      int first = 0;
      for (auto a : ans) first += a == Answer::kFirst;
      const double dG = std::string(kind) == "stoc" ? 10 * delta : delta;  // returns: sums of 10 steps
      const double p = 1.0 / (1.0 + std::exp(-beta * dG));
      const double sd = std::sqrt(p * (1 - p) / 4000);
      EXPECT_NEAR(first / 4000.0, p, 4 * sd + 1e-3) << kind << " delta " << delta;
    }
  }
  // the same stoc:BETA is far more rational on 50-step returns than on means (the paper's B-Pref numbers use returns)
  Teacher returns("stoc:1", 3), means("stoc_mean:1", 3);
  std::vector<Query> qs(2000, query(0.55, 0.45, 50));
  int r = 0, m = 0;
  const auto ar = returns.answer(qs), am = means.answer(qs);
  for (size_t i = 0; i < qs.size(); ++i) r += ar[i] == Answer::kFirst, m += am[i] == Answer::kFirst;
  EXPECT_GT(r, 0.98 * 2000);               // sigmoid(5) = 0.993
  EXPECT_LT(m, 0.56 * 2000);               // sigmoid(0.1) = 0.525
}

TEST(Teacher, MyopicWeighsLaterStepsMore) {
  // first: good early, bad late; second: the reverse. Equal undiscounted returns.
  std::vector<double> early(20, 0.0), late(20, 0.0);
  for (int i = 0; i < 10; ++i) early[i] = 1.0, late[19 - i] = 1.0;
  Query q;
  q.first = seg(early);
  q.second = seg(late);
  Teacher myopic("myopic:0.9", 1);
  EXPECT_EQ(myopic.answer(std::vector<Query>{q})[0], Answer::kSecond);
  std::swap(q.first, q.second);
  EXPECT_EQ(myopic.answer(std::vector<Query>{q})[0], Answer::kFirst);
}

TEST(Teacher, AbsoluteSkipAndEqualThresholds) {
  Teacher skip("skip_abs:0.2", 1);
  std::vector<Query> qs{query(0.1, 0.15), query(0.1, 0.5), query(0.9, 0.1)};
  EXPECT_EQ(skip.answer(qs), (std::vector<Answer>{Answer::kSkip, Answer::kSecond, Answer::kFirst}));
  Teacher equal("equal_abs:0.05", 1);
  std::vector<Query> qe{query(0.50, 0.52), query(0.5, 0.7)};
  EXPECT_EQ(equal.answer(qe), (std::vector<Answer>{Answer::kEqual, Answer::kSecond}));
}

// B-Pref's thresholds are relative: EPS times the mean return Gbar of the segments seen so far (this batch's
// included), on returns (sums). Gbar here: 10 steps of mean rewards (0.1, 0.15, 0.1, 0.5, 0.9, 0.1) / 6 * 10 = 3.
TEST(Teacher, RelativeSkipAndEqualThresholdsFollowTheReturnsSeen) {
  std::vector<Query> qs{query(0.1, 0.15), query(0.1, 0.5), query(0.9, 0.1)};  // returns 1, 1.5 | 1, 5 | 9, 1
  Teacher skip("skip:0.6", 1);  // threshold 0.6 * 3 = 1.8: both returns of the first pair below it
  EXPECT_EQ(skip.answer(qs), (std::vector<Answer>{Answer::kSkip, Answer::kSecond, Answer::kFirst}));
  EXPECT_EQ(skip.seen_segments(), 6);
  EXPECT_NEAR(skip.seen_return_sum(), 18.5, 1e-9);
  Teacher equal("equal:0.2", 1);  // threshold 0.2 * 3 = 0.6: |1 - 1.5| = 0.5 is equal, 4 and 8 are not
  EXPECT_EQ(equal.answer(qs), (std::vector<Answer>{Answer::kEqual, Answer::kSecond, Answer::kFirst}));
  // the threshold moves with what the teacher has seen: after a pair of large returns (200 each) the same batch
  // gives Gbar = (18.5 + 400 + 18.5) / 14 = 31.2, threshold 6.2, and the second pair (4 apart) is equal too...
  EXPECT_EQ(equal.answer(std::vector<Query>{query(20, 20)}), (std::vector<Answer>{Answer::kEqual}));
  EXPECT_EQ(equal.answer(qs), (std::vector<Answer>{Answer::kEqual, Answer::kEqual, Answer::kFirst}));
  // ... and a teacher resumed from the returns seen answers as the uninterrupted one
  Teacher resumed("equal:0.2", 1);
  resumed.set_seen(equal.seen_return_sum() - 18.5, equal.seen_segments() - 6);
  EXPECT_EQ(resumed.answer(qs), (std::vector<Answer>{Answer::kEqual, Answer::kEqual, Answer::kFirst}));
}

TEST(Teacher, Composition) {
  Teacher t("stoc:50+mistake:1", 2);  // near-deterministic labels, then every one flipped
  ASSERT_EQ(t.stages().size(), 2u);
  const auto qs = known(100, 9);
  EXPECT_GE(wrong(qs, t.answer(qs)), 95);
  Teacher implicit("mistake:0.1", 2);  // a leading modifier starts from the oracle
  ASSERT_EQ(implicit.stages().size(), 2u);
  EXPECT_EQ(implicit.stages()[0].kind, "oracle");
}

TEST(Teacher, SeededAndReproducible) {
  const auto qs = known(300, 4);
  Teacher a("stoc:3+mistake:0.3", 42), b("stoc:3+mistake:0.3", 42), c("stoc:3+mistake:0.3", 43);
  const auto ra = a.answer(qs);
  EXPECT_EQ(ra, b.answer(qs));
  EXPECT_NE(ra, c.answer(qs));
}

TEST(Teacher, BadSpecificationsNameTheProblem) {
  for (const char* spec : {"", "oracle:3", "bogus", "stoc:-1", "stoc_mean:0", "mistake:1.5", "flips:1.5", "flips",
                           "mistake:abc", "mistake:0.1+stoc:3", "myopic:0", "equal:-0.1", "equal_abs", "skip_abs"}) {
    try {
      Teacher t(spec, 1);
      FAIL() << "accepted '" << spec << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind("teacher:", 0), 0u) << e.what();
    }
  }
}

TEST(Teacher, SavedStateContinuesTheAnswerStreamExactly) {
  // a restarted teacher node takes its state back: the answers after it are those of the uninterrupted teacher
  for (const char* spec : {"flips:3", "stoc:5+mistake:0.2", "oracle+equal:0.1+mistake:0.3"}) {
    const auto qs = known(200, 5);
    Teacher whole(spec, 11), first(spec, 11);
    std::vector<Answer> expected, got;
    for (int b = 0; b < 20; ++b) {
      const std::vector<Query> batch(qs.begin() + b * 10, qs.begin() + b * 10 + 10);
      for (Answer a : whole.answer(batch)) expected.push_back(a);
      if (b < 7) {
        for (Answer a : first.answer(batch)) got.push_back(a);
      } else {
        if (b == 7) {  // "killed" after 7 batches: a new teacher, same spec, another seed, then the saved state
          Teacher restarted(spec, 999);
          restarted.restore_state(first.save_state());
          first = restarted;
        }
        for (Answer a : first.answer(batch)) got.push_back(a);
      }
    }
    EXPECT_EQ(got, expected) << spec;
    EXPECT_EQ(first.seen_segments(), whole.seen_segments()) << spec;
    EXPECT_EQ(first.seen_return_sum(), whole.seen_return_sum()) << spec;
  }
}

TEST(Teacher, MalformedSavedStateIsRefusedAndChangesNothing) {
  Teacher t("mistake:0.2", 3);
  const auto qs = known(10, 1);
  t.answer(qs);
  const std::string good = t.save_state();
  for (const std::string bad : {std::string(""), std::string("teacher_state 2 1 2 3 4 0 0x0p+0 0x0p+0 0"),
                                std::string("teacher_state 1 1 2 3"), std::string("teacher_state 1 zz 2 3 4 0 0x0p+0 0x0p+0 0"),
                                std::string("teacher_state 1 0 0 0 0 0 0x0p+0 0x0p+0 0"),
                                std::string("teacher_state 1 1 2 3 4 2 0x0p+0 0x0p+0 0"),
                                std::string("teacher_state 1 1 2 3 4 0 0x0p+0 nan 0"),
                                std::string("teacher_state 1 1 2 3 4 0 0x0p+0 0x0p+0 -1"),
                                good + " extra"}) {
    try {
      t.restore_state(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("teacher state"), std::string::npos) << e.what();
    }
    EXPECT_EQ(t.save_state(), good) << bad;
  }
}
