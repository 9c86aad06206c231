// Training on a fixed recorded dataset: the active-set, early-stopping trainer leaves the same members meeting
// the cuts as the reference's full 500-step training; the BT baseline fits its labels.
#include <gtest/gtest.h>

#include <cstdio>
#include <set>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/learners/bt.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/query.hpp"
#include "hsbc_alignment/core/teacher.hpp"

using namespace hsbc;

namespace {
// Random-policy cartpole segment pairs in batches of 10, labelled by a teacher; deterministic ("recorded").
std::vector<std::vector<LabeledQuery>> dataset(int batches, const std::string& teacher_spec, uint64_t seed) {
  auto task = std::make_shared<const Task>(load_task_file(std::string(HSBC_TEST_CONFIG_DIR) + "/tasks/cartpole.yaml"));
  MppiPlanner planner(task, 1);
  QueryGenerator gen(QuerySettings{});
  RewardEnsemble probe(4, task->feature_dim(), seed);
  Rng rng(seed);
  std::vector<Query> pool;
  for (int r = 0; static_cast<int>(pool.size()) < batches * 10; ++r) {
    RolloutRequest req;
    req.mode = PolicyMode::kRandom;
    req.length = task->spec().train_length;
    req.seed = mix_seed(seed, r);
    auto t = std::make_shared<Trajectory>(planner.rollout(req));
    for (auto& q : gen.add_trajectory(t, probe, rng)) pool.push_back(std::move(q));
  }
  Teacher teacher(teacher_spec, seed);
  std::vector<std::vector<LabeledQuery>> out;
  for (int b = 0; b < batches; ++b) {
    std::vector<Query> qs(pool.begin() + 10 * b, pool.begin() + 10 * b + 10);
    const auto ans = teacher.answer(qs);
    std::vector<LabeledQuery> batch;
    for (int i = 0; i < 10; ++i) {
      LabeledQuery l;
      l.query = qs[i];
      l.query.id = 10 * b + i;
      l.answer = ans[i];
      batch.push_back(l);
    }
    out.push_back(batch);
  }
  return out;
}

std::vector<char> train_and_filter(const std::vector<std::vector<LabeledQuery>>& data, bool early, double gamma,
                                   int* steps) {
  HsbcSettings s;
  s.members = 8;
  s.gamma = gamma;
  s.beta = 10;
  s.trainer = early ? "active_set" : "reference";
  HsbcLearner l(6, s, 21, std::make_shared<ThreadPool>(2));
  for (const auto& b : data) l.add_batch(b);
  const UpdateStats st = l.train(0);
  if (steps) *steps = st.steps_run;
  return l.survivors();
}
}  // namespace

TEST(Training, EarlyStoppingLeavesTheSameMembersMeetingTheCutsAsTheFullVersion) {
  for (const auto& c : {std::make_pair(std::string("flips:1"), 0.2), std::make_pair(std::string("flips:2"), 0.2),
                        std::make_pair(std::string("flips:3"), 0.3)}) {
    const auto data = dataset(3, c.first, 4);
    int fast_steps = 0, full_steps = 0;
    const auto fast = train_and_filter(data, true, c.second, &fast_steps);
    const auto full = train_and_filter(data, false, c.second, &full_steps);
    EXPECT_EQ(fast, full) << c.first << " gamma " << c.second;
    EXPECT_EQ(full_steps, 8 * 500);
    EXPECT_LT(fast_steps, full_steps / 2) << "the early-stopping trainer should do far fewer steps";
    int alive = 0;
    for (char a : fast) alive += a;
    EXPECT_GT(alive, 0) << c.first;
  }
}

// The session's situation: a history trained round by round (filter and densify included), then one new batch.
// From the same state, the active-set trainer in its full-objective mode (met batches' gradient kept, the session
// default) and the reference's 500 full-history steps leave as many members meeting every cut. Exact membership
// is not compared here: near the boundary of a cut, which members end up inside depends on the path of the
// optimiser (the test above compares membership where both start from scratch), and that path changes with the
// rounding: with the blocking Eigen chose for a Zen 5's caches (before the core fixed the cache sizes) one case came
// out 3 below the reference and another 3 above, the totals equal (41 and 41), where every case was within 2 with
// the Zen 4's blocking (the one fixed now); another instruction set (the portable build) rounds differently again.
// So the count is compared over all six cases, and each case only has to keep at least half the reference's members.
TEST(Training, ActiveSetTrainerKeepsAsManyMembersAsTheReferenceOnGrowingHistories) {
  int fast_total = 0, ref_total = 0, fast_steps = 0, ref_steps = 0, cases = 0;
  for (int ds : {6, 8, 10}) {
    for (const auto& c : {std::make_pair(std::string("flips:2"), 0.2), std::make_pair(std::string("flips:3"), 0.3)}) {
      const auto data = dataset(7, c.first, ds);
      HsbcSettings s;  // the defaults: full-objective active-set training
      s.members = 8;
      s.gamma = c.second;
      s.beta = 10;
      auto pool = std::make_shared<ThreadPool>(2);
      HsbcLearner fast(6, s, 31, pool);
      for (size_t b = 0; b + 1 < data.size(); ++b) {
        fast.add_batch(data[b]);
        fast.update(static_cast<int>(b));
      }
      HsbcLearner ref = fast;
      ref.mutable_settings().trainer = "reference";
      fast.add_batch(data.back());
      ref.add_batch(data.back());
      fast_steps += fast.train(6).steps_run;
      ref_steps += ref.train(6).steps_run;
      int af = 0, ar = 0;
      for (char a : fast.survivors()) af += a;
      for (char a : ref.survivors()) ar += a;
      std::printf("[   info   ] %s dataset %d: %d members meet every cut after the active-set trainer, %d after the reference\n",
                  c.first.c_str(), ds, af, ar);
      EXPECT_GE(2 * af, ar) << c.first << " dataset " << ds;  // per case only a floor: see the comment above
      fast_total += af;
      ref_total += ar;
      ++cases;
    }
  }
  EXPECT_GE(fast_total, ref_total - cases / 3) << "fast " << fast_total << " reference " << ref_total;
  EXPECT_LT(ref_total, 8 * cases) << "the datasets should make some members fail";
  EXPECT_GT(ref_total, 0);
  EXPECT_LT(fast_steps, ref_steps / 3);
}

// Training evaluates each distinct stored state once: overlapping segments share their states, and every batch's
// return differences and votes through the state table equal those computed on the batch's own columns.
TEST(Training, DistinctStateTableIsExact) {
  const auto data = dataset(6, "flips:2", 5);
  HsbcSettings s;
  s.members = 4;
  HsbcLearner l(6, s, 7, nullptr);
  for (const auto& b : data) l.add_batch(b);
  Eigen::Index stored = 0;
  for (const auto& b : l.packed()) {
    stored += b.x.cols();
    ASSERT_EQ(static_cast<Eigen::Index>(b.state.size()), b.x.cols());
    for (Eigen::Index c = 0; c < b.x.cols(); ++c) ASSERT_TRUE((l.states().col(b.state[c]).array() == b.x.col(c).array()).all());
  }
  EXPECT_LT(l.states().cols(), stored / 2) << "segments of a few trajectories overlap";
  // no two table columns are equal
  std::set<std::vector<float>> seen;
  for (Eigen::Index u = 0; u < l.states().cols(); ++u)
    seen.insert(std::vector<float>(l.states().col(u).data(), l.states().col(u).data() + l.states().rows()));
  EXPECT_EQ(static_cast<Eigen::Index>(seen.size()), l.states().cols());
  l.update(0);  // train a little so the members differ
  // the label agreement from the table is the one from every stored segment
  EXPECT_DOUBLE_EQ(l.label_agreement(), l.PreferenceLearner::label_agreement());
  EXPECT_GT(l.label_agreement(), 0.0);
  EXPECT_LT(l.label_agreement(), 1.0);
  MlpWorkspace ws;
  const auto alive = l.survivors();
  for (int m = 0; m < 4; ++m) {
    bool meets = true;
    for (const auto& b : l.packed()) meets = meets && hard_votes(l.ensemble(), m, b, ws) >= b.cut;
    EXPECT_EQ(alive[m] != 0, meets) << "member " << m;
  }
}

TEST(Training, TrainingMakesMembersMeetTheCuts) {
  const auto data = dataset(3, "oracle", 8);
  HsbcSettings s;
  s.members = 8;
  s.gamma = 0.1;
  HsbcLearner l(6, s, 3, nullptr);
  for (const auto& b : data) l.add_batch(b);
  const auto before = l.survivors();
  const double agree_before = l.label_agreement();
  l.update(0);
  const auto after = l.survivors();
  int nb = 0, na = 0;
  for (int m = 0; m < 8; ++m) nb += before[m], na += after[m];
  EXPECT_GT(na, nb);
  EXPECT_EQ(na, 8);
  EXPECT_GE(l.label_agreement(), 0.9);
  EXPECT_GT(l.label_agreement(), agree_before);
}

TEST(Training, BradleyTerryFitsItsLabels) {
  const auto data = dataset(4, "oracle", 9);
  BtSettings s;
  s.members = 4;
  s.temperature = 10;
  s.steps = 200;
  BtLearner l(6, s, 5, std::make_shared<ThreadPool>(2));
  for (const auto& b : data) l.add_batch(b);
  const double before = l.label_agreement();
  const UpdateStats st = l.update(0);
  EXPECT_EQ(st.survivors, 4);  // no filtering
  EXPECT_GT(l.label_agreement(), before);
  EXPECT_GE(l.label_agreement(), 0.85);
}

TEST(Training, SameResultWithOneOrTwoThreads) {
  const auto data = dataset(3, "flips:2", 6);
  AlignedFloats params[2];
  for (int threads : {1, 2}) {
    HsbcSettings s;
    s.members = 6;
    HsbcLearner l(6, s, 2, std::make_shared<ThreadPool>(threads));
    for (const auto& b : data) {
      l.add_batch(b);
      l.update(0);
    }
    params[threads - 1] = l.ensemble().all_params();
  }
  EXPECT_EQ(params[0], params[1]);
}
