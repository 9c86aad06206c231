// The preference dataset and pending book: every accepted answer is on disk when acknowledged, bad answers change
// nothing, a reopened dataset gives back its pending queries, values round-trip exactly, a torn last line is survived.
#include <gtest/gtest.h>

#include <limits>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/rng.hpp"

using namespace hsbc;

namespace {
Segment random_segment(Rng& rng, int L = 5, int d = 3) {
  Segment s;
  s.features.resize(d, L);
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < d; ++i) s.features(i, t) = static_cast<float>(rng.normal());
  for (int t = 0; t < L; ++t) s.true_reward.push_back(rng.uniform());
  s.qpos = Eigen::MatrixXd::Random(2, L);
  s.qvel = Eigen::MatrixXd::Random(2, L);
  s.traj_seed = rng();
  s.start = static_cast<int>(rng.below(40));
  return s;
}
Query random_query(int64_t id, Rng& rng) {
  Query q;
  q.id = id;
  q.round = 3;
  q.disagreement = rng.uniform();
  q.first = random_segment(rng);
  q.second = random_segment(rng);
  return q;
}
struct TempFile {
  std::string path;
  TempFile() {
    char buf[] = "/tmp/hsbc_prefs_XXXXXX";
    const int fd = mkstemp(buf);
    close(fd);
    std::remove(buf);
    path = buf;
  }
  ~TempFile() { std::remove(path.c_str()); }
  std::string text() const {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
};
}  // namespace

TEST(PreferenceStore, AnswersAreOnDiskWhenAcknowledgedAndSurviveAReopen) {
  TempFile f;
  Rng rng(1);
  std::vector<Query> qs{random_query(0, rng), random_query(1, rng), random_query(2, rng)};
  {
    PreferenceStore s(f.path);
    ASSERT_TRUE(s.submit(qs, 7, 10.0, 0).ok);
    EXPECT_EQ(s.pending().size(), 3u);
    const auto r = s.answer(1, Answer::kSecond, "alice smith", 11.0);
    ASSERT_TRUE(r.ok) << r.message;
    // on disk already, before the store is closed
    const DatasetContents c = read_dataset(f.path);
    ASSERT_EQ(c.answers.size(), 1u);
    EXPECT_EQ(c.answers[0].query.id, 1);
    EXPECT_EQ(c.answers[0].answer, Answer::kSecond);
    EXPECT_EQ(c.answers[0].answerer, "alice smith");
  }
  PreferenceStore again(f.path);
  ASSERT_EQ(again.pending().size(), 2u);
  const std::string before = f.text();
  EXPECT_TRUE(again.submit({qs[0]}, 7, 13.0, 0).ok) << "a repeated submission of a pending query is accepted";
  EXPECT_EQ(f.text(), before) << "... and not recorded twice";
  EXPECT_FALSE(again.submit({qs[1]}, 7, 13.0, 0).ok) << "an answered id is refused";
  EXPECT_EQ(again.pending()[0]->query.id, 0);
  EXPECT_EQ(again.pending()[1]->query.id, 2);
  EXPECT_EQ(again.pending()[1]->group, 7);
  EXPECT_TRUE(again.is_answered(1));
  EXPECT_FALSE(again.answer(1, Answer::kFirst, "bob", 12).ok);
  // every value round-trips exactly
  const Query& back = again.pending()[1]->query;
  EXPECT_EQ(back.disagreement, qs[2].disagreement);
  EXPECT_EQ(back.round, 3);
  EXPECT_TRUE((back.first.features.array() == qs[2].first.features.array()).all());
  EXPECT_TRUE((back.second.qvel.array() == qs[2].second.qvel.array()).all());
  EXPECT_EQ(back.first.true_reward, qs[2].first.true_reward);
  EXPECT_EQ(back.second.traj_seed, qs[2].second.traj_seed);
  EXPECT_EQ(back.second.start, qs[2].second.start);
}

TEST(PreferenceStore, BadAnswersAreRefusedWithAMessageAndRecordNothing) {
  TempFile f;
  Rng rng(2);
  PreferenceStore s(f.path);
  ASSERT_TRUE(s.submit({random_query(5, rng), random_query(6, rng)}, 0, 0.0, 10.0).ok);
  ASSERT_TRUE(s.answer(5, Answer::kFirst, "alice", 1).ok);
  ASSERT_TRUE(s.submit({random_query(7, rng)}, 1, 1.0, 10.0).ok);
  ASSERT_TRUE(s.answer(7, Answer::kSkip, "bob", 1).ok);
  const std::string before = f.text();
  struct Case {
    int64_t id;
    Answer a;
    std::string who, expect;
  };
  for (const Case& c : {Case{99, Answer::kFirst, "alice", "unknown"},
                        Case{5, Answer::kSecond, "alice", "already answered (by alice)"},
                        Case{7, Answer::kFirst, "alice", "query 7 was skipped (by bob)"},
                        Case{6, Answer::kFirst, "", "answerer"}, Case{6, static_cast<Answer>(7), "alice", "invalid"}}) {
    const auto r = s.answer(c.id, c.a, c.who, 2);
    EXPECT_FALSE(r.ok) << c.id;
    EXPECT_NE(r.message.find(c.expect), std::string::npos) << r.message;
  }
  EXPECT_EQ(f.text(), before) << "a refused answer must not be recorded";
  EXPECT_EQ(s.pending().size(), 1u);
  // a duplicate id is refused as a whole
  EXPECT_FALSE(s.submit({random_query(8, rng), random_query(6, rng)}, 1, 3, 0).ok);
  EXPECT_EQ(f.text(), before);
  // a query with a feature that is not finite is refused as a whole too, naming the query and the segment
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    Query q = random_query(9, rng);
    q.second.features(0, 1) = bad;
    const auto r = s.submit({random_query(8, rng), q}, 1, 3, 0);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("query 9: a feature of the second segment is not finite"), std::string::npos) << r.message;
    EXPECT_EQ(f.text(), before);
  }
  // a ttl that is negative or not a number, and a negative id: refused, nothing recorded
  for (double ttl : {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    const auto r = s.submit({random_query(8, rng)}, 1, 3, ttl);
    EXPECT_FALSE(r.ok) << ttl;
    EXPECT_NE(r.message.find("ttl"), std::string::npos) << r.message;
  }
  const auto negative = s.submit({random_query(-3, rng)}, 1, 3, 0);
  EXPECT_FALSE(negative.ok);
  EXPECT_NE(negative.message.find("ids must be >= 0"), std::string::npos) << negative.message;
  EXPECT_EQ(f.text(), before);
  // expiry: the query leaves the book, an answer to it is refused, and it may be asked again under its id
  EXPECT_TRUE(s.expire(5.0).empty());
  const auto gone = s.expire(10.5);
  ASSERT_EQ(gone.size(), 1u);
  EXPECT_EQ(gone[0], 6);
  const auto late = s.answer(6, Answer::kFirst, "alice", 11);
  EXPECT_FALSE(late.ok);
  EXPECT_NE(late.message.find("expired"), std::string::npos);
  ASSERT_TRUE(s.submit({random_query(6, rng)}, 2, 12, 0).ok) << "an expired query can be re-asked";
  EXPECT_TRUE(s.answer(6, Answer::kEqual, "alice", 13).ok);
  const DatasetContents c = read_dataset(f.path);
  EXPECT_EQ(c.answers.size(), 3u);  // 5, the skip of 7, 6
  EXPECT_EQ(c.expired.size(), 1u);
}

TEST(PreferenceStore, ATornLastLineIsDroppedAndTheLogGoesOn) {
  TempFile f;
  Rng rng(3);
  {
    PreferenceStore s(f.path);
    ASSERT_TRUE(s.submit({random_query(0, rng), random_query(1, rng)}, 0, 0, 0).ok);
    ASSERT_TRUE(s.answer(0, Answer::kFirst, "a", 1).ok);
  }
  {  // a crash in the middle of a write
    std::ofstream out(f.path, std::ios::app);
    out << "A 1 SEC";
  }
  PreferenceStore s(f.path);
  EXPECT_EQ(s.pending().size(), 1u);
  ASSERT_TRUE(s.answer(1, Answer::kSecond, "a", 2).ok);
  const DatasetContents c = read_dataset(f.path);
  EXPECT_EQ(c.answers.size(), 2u);
  EXPECT_EQ(c.dropped_lines, 0) << "reopening cuts the torn record off";
  EXPECT_EQ(f.text().find("SEC\n"), std::string::npos);
}

TEST(PreferenceStore, AMalformedRecordInTheMiddleNamesTheLine) {
  TempFile f;
  {
    std::ofstream out(f.path);
    out << "hsbc_preferences 1\nQ 0 1 2\nA 0 FIRST a 1\n";
  }
  try {
    read_dataset(f.path);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  std::ofstream(f.path) << "something else\n";
  EXPECT_THROW(PreferenceStore s(f.path), std::runtime_error);
}

TEST(PreferenceStore, AnswerNamesParse) {
  Answer a;
  EXPECT_TRUE(parse_answer("first", a));
  EXPECT_EQ(a, Answer::kFirst);
  EXPECT_TRUE(parse_answer("SKIP", a));
  EXPECT_EQ(a, Answer::kSkip);
  EXPECT_FALSE(parse_answer("maybe", a));
}

TEST(PreferenceStore, SegmentsWithoutAGroundTruthStayWithoutOne) {
  // a task with no ground-truth reward: its segments carry no true rewards, and read back without any (not zeros)
  TempFile f;
  Rng rng(4);
  Query q = random_query(0, rng);
  q.first.true_reward.clear();
  q.second.true_reward.clear();
  {
    PreferenceStore store(f.path);
    ASSERT_TRUE(store.submit({q}, 0, 1.0, 0).ok);
    ASSERT_TRUE(store.answer(0, Answer::kSecond, "alice", 2.0).ok);
  }
  EXPECT_NE(f.text().find(" nan nan nan nan nan "), std::string::npos) << f.text();
  const DatasetContents c = read_dataset(f.path);
  ASSERT_EQ(c.answers.size(), 1u);
  EXPECT_TRUE(c.answers[0].query.first.true_reward.empty());
  EXPECT_TRUE(c.answers[0].query.second.true_reward.empty());
  EXPECT_EQ(c.answers[0].query.first.features, q.first.features);
  EXPECT_EQ(c.answers[0].query.second.qvel, q.second.qvel);
  EXPECT_EQ(c.dropped_lines, 0);
}
