// Closed loop on cartpole with small settings: the learned reward's planner beats the random policy by a wide
// margin; the same seed reproduces the session whatever the thread count.
#include <gtest/gtest.h>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/session.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>

using namespace hsbc;

namespace {
SessionConfig small(int threads, const std::string& teacher, double gamma) {
  const std::string dir = HSBC_TEST_CONFIG_DIR;
  SessionConfig c = load_session(dir + "/session.yaml", {}, dir);
  c.threads = threads;
  c.output_dir.clear();
  c.teacher = teacher;
  c.gamma = gamma;
  c.members = 8;
  c.rounds = 10;
  c.max_rollouts_per_round = 4;
  c.task.random_rounds = 3;
  c.task.train_mppi.samples = 128;  // the planner needs about a one-second horizon to swing up
  c.task.train_mppi.horizon = 20;
  c.task.eval_mppi = c.task.train_mppi;
  c.task.eval_mppi.samples = 256;
  c.task.eval_mppi.sigma = 0.75;
  c.seed = 3;
  return c;
}
// small(), and shorter still: `rounds` rounds of 60-step rollouts (at most 3 a round), 20-step evaluations
SessionConfig few_rounds(int threads, const std::string& teacher, int rounds) {
  SessionConfig c = small(threads, teacher, 0.2);
  c.rounds = rounds;
  c.task.eval_length = 20;
  c.task.train_length = 60;
  c.max_rollouts_per_round = 3;
  return c;
}
}  // namespace

TEST(ClosedLoop, LearnedRewardBeatsTheRandomPolicy) {
  // The default session (M = 16, K = 256, H = 20, 20 % false labels, gamma 0.3), 30 rounds instead of 51, a
  // cheaper evaluation planner (K = 256, H = 20): about four minutes here.
  const std::string dir = HSBC_TEST_CONFIG_DIR;
  SessionConfig c = load_session(dir + "/session.yaml", {}, dir);
  c.output_dir.clear();
  c.rounds = 30;
  c.seed = 3;
  c.eval_oracle = false;
  c.task.eval_mppi.samples = 256;
  c.task.eval_mppi.horizon = 20;
  Session s(c);
  const SessionSummary sum = s.run();
  EXPECT_EQ(sum.rounds, 30);
  EXPECT_EQ(sum.labels, 300);
  // the random policy's return from the same start states
  MppiPlanner& p = s.planner();
  double random_return = 0;
  for (int i = 0; i < 3; ++i) {
    RolloutRequest r;
    r.mode = PolicyMode::kRandom;
    r.length = s.config().task.eval_length;
    r.seed = 1000 + i;
    random_return += p.rollout(r).true_return() / 3;
  }
  std::printf("closed loop: learned return %.1f, random policy %.1f (%.1fx), pearson %.2f\n", sum.learned_return,
              random_return, sum.learned_return / random_return, sum.pearson);
  EXPECT_GT(sum.learned_return, 4 * random_return) << "random " << random_return;
  EXPECT_GT(sum.pearson, 0.5);
}

TEST(ClosedLoop, SameSeedSameSessionWithOneOrTwoThreads) {
  SessionConfig c = few_rounds(1, "mistake:0.2", 5);
  c.task.random_rounds = 3;
  c.eval_oracle = false;
  Session a(c);
  c.threads = 2;
  Session b(c);
  for (int r = 0; r < 5; ++r) {
    const RoundRecord ra = a.run_round(), rb = b.run_round();
    EXPECT_EQ(ra.survivors, rb.survivors) << r;
    EXPECT_EQ(ra.answered, rb.answered) << r;
    EXPECT_EQ(ra.false_labels, rb.false_labels) << r;
  }
  ASSERT_EQ(a.learner().labels().size(), b.learner().labels().size());
  for (size_t i = 0; i < a.learner().labels().size(); ++i) {
    EXPECT_EQ(a.learner().labels()[i].answer, b.learner().labels()[i].answer);
    EXPECT_EQ(a.learner().labels()[i].query.first.start, b.learner().labels()[i].query.first.start);
  }
  EXPECT_EQ(a.learner().ensemble().all_params(), b.learner().ensemble().all_params());
}

// An answerer outside the session (a person, a teacher node) answers through the stages, in any order, with
// skips: the session is the same as run_round's with the same teacher.
TEST(ClosedLoop, OutsideAnswerersInAnyOrderGiveTheSameSession) {
  SessionConfig c = few_rounds(2, "stoc:0.5+equal:0.1", 4);
  c.eval_oracle = false;
  Session a(c), b(c);
  Teacher outside(c.teacher, Session::teacher_seed(c));
  for (int r = 0; r < 4; ++r) {
    const RoundRecord ra = a.run_round();
    b.begin_round();
    EXPECT_FALSE(b.give_answer(123456, Answer::kFirst, "x")) << "an id that was never asked is refused";
    while (!b.batch_complete()) {
      const auto ask = b.next_queries();
      ASSERT_FALSE(ask.empty());
      EXPECT_TRUE(b.next_queries().empty()) << "nothing more is handed out while the batch is covered";
      const auto ans = outside.answer(ask);
      for (size_t i = ask.size(); i-- > 0;) {  // answers arrive in reverse order
        std::string why;
        EXPECT_TRUE(b.give_answer(ask[i].id, ans[i], "teacher:" + c.teacher, &why)) << why;
        EXPECT_FALSE(b.give_answer(ask[i].id, ans[i], "again", &why)) << "a second answer is refused";
      }
    }
    const RoundRecord rb = b.end_round();
    EXPECT_EQ(ra.answered, rb.answered) << r;
    EXPECT_EQ(ra.asked, rb.asked) << r;
    EXPECT_EQ(ra.equal, rb.equal) << r;
    EXPECT_EQ(ra.survivors, rb.survivors) << r;
  }
  ASSERT_EQ(a.learner().labels().size(), b.learner().labels().size());
  for (size_t i = 0; i < a.learner().labels().size(); ++i) {
    EXPECT_EQ(a.learner().labels()[i].query.id, b.learner().labels()[i].query.id);
    EXPECT_EQ(a.learner().labels()[i].answer, b.learner().labels()[i].answer);
  }
  EXPECT_EQ(a.learner().ensemble().all_params(), b.learner().ensemble().all_params());
}

// new_pairs_first: the passing new-vs-buffer pairs are asked before any passing buffer-vs-buffer pair
// (buffer_resample), which only fill the batch; without it the two kinds are shuffled together.
TEST(ClosedLoop, NewPairsFirstAsksNewVsBufferPairsBeforeTheBufferPairs) {
  int out_of_order[2] = {0, 0}, buffer_asked[2] = {0, 0}, new_asked[2] = {0, 0};
  for (int first = 0; first < 2; ++first) {
    SessionConfig c = few_rounds(2, "flips:2", 6);
    c.eval_oracle = false;
    c.buffer_resample = 20;
    c.new_pairs_first = first == 1;
    Session s(c);
    Teacher teacher(c.teacher, Session::teacher_seed(c));
    for (int r = 0; r < c.rounds; ++r) {
      s.begin_round();
      bool seen_buffer_pair = false;
      while (!s.batch_complete()) {
        const auto ask = s.next_queries();
        ASSERT_FALSE(ask.empty());
        for (const Query& q : ask) {
          if (q.disagreement <= c.task.eta) continue;  // a fallback pair (too few passed): asked last, either kind
          if (q.buffer_pair) {
            seen_buffer_pair = true;
            ++buffer_asked[first];
          } else {
            ++new_asked[first];
            if (seen_buffer_pair) ++out_of_order[first];
          }
        }
        const auto ans = teacher.answer(ask);
        for (size_t i = 0; i < ask.size(); ++i) ASSERT_TRUE(s.give_answer(ask[i].id, ans[i], "t"));
      }
      s.end_round();
    }
  }
  std::printf("new_pairs_first: buffer pairs asked %d, new %d; shuffled: buffer %d, new %d, new after buffer %d\n",
              buffer_asked[1], new_asked[1], buffer_asked[0], new_asked[0], out_of_order[0]);
  EXPECT_EQ(out_of_order[1], 0) << "with new_pairs_first no new-vs-buffer pair is asked after a buffer pair";
  EXPECT_GT(buffer_asked[1], 0) << "buffer pairs should have filled some batches";
  EXPECT_GT(new_asked[1], 0);
  EXPECT_GT(out_of_order[0], 0) << "shuffled together, some new pairs come after buffer pairs";
  EXPECT_GT(buffer_asked[0], 0);
}

// Replaying a session's answered batches (as replay.launch does with a recorded dataset) rebuilds its ensemble.
TEST(ClosedLoop, ReplayingTheRecordedLabelsRebuildsTheEnsemble) {
  SessionConfig c = few_rounds(2, "flips:2", 4);
  c.eval_oracle = false;
  Session live(c);
  std::vector<std::vector<LabeledQuery>> batches;
  std::vector<int> survivors;
  for (int r = 0; r < c.rounds; ++r) {
    const size_t before = live.learner().labels().size();
    survivors.push_back(live.run_round().survivors);
    batches.emplace_back(live.learner().labels().begin() + before, live.learner().labels().end());
  }
  Session replay(c);
  for (int r = 0; r < c.rounds; ++r) {
    std::vector<LabeledQuery> b = batches[r];
    ASSERT_FALSE(b.empty());
    LabeledQuery skipped = b.front();
    skipped.answer = Answer::kSkip;  // a recorded skip is dropped, as when it was asked
    b.push_back(skipped);
    const RoundRecord rec = replay.replay_round(b);
    EXPECT_EQ(rec.survivors, survivors[r]) << r;
    EXPECT_EQ(rec.skipped, 1);
  }
  EXPECT_EQ(replay.learner().ensemble().all_params(), live.learner().ensemble().all_params());
  EXPECT_THROW(replay.replay_round(batches[0]), std::logic_error) << "every round is done";
}

namespace {
// Plans on its own planner (another Task object, one thread), the requests of a call in reverse order, and counts
// what it was asked: a stand-in for planner nodes elsewhere.
class ElsewhereProvider : public RolloutProvider {
 public:
  explicit ElsewhereProvider(const TaskSpec& spec) : planner_(std::make_shared<Task>(spec), 1) {}
  std::vector<Trajectory> plan(const std::vector<RolloutRequest>& reqs) override {
    calls.push_back(static_cast<int>(reqs.size()));
    std::vector<Trajectory> out(reqs.size());
    for (size_t i = reqs.size(); i-- > 0;) out[i] = planner_.rollout(reqs[i]);
    return out;
  }
  std::vector<int> calls;

 private:
  MppiPlanner planner_;
};
}  // namespace

// Rollouts planned elsewhere (as by planner nodes) give the same session as the session's own planner; a wave of
// parallel_rollouts requests is sent at once and all of it is used.
TEST(ClosedLoop, RolloutsPlannedElsewhereGiveTheSameSession) {
  SessionConfig c = few_rounds(2, "flips:2", 4);
  c.task.random_rounds = 2;
  for (int wave : {1, 2}) {
    c.parallel_rollouts = wave;
    Session own(c), other(c);
    auto provider = std::make_shared<ElsewhereProvider>(c.task);
    other.set_rollout_provider(provider);
    const SessionSummary so = own.run(), se = other.run();
    ASSERT_EQ(own.learner().labels().size(), other.learner().labels().size()) << wave;
    for (size_t i = 0; i < own.learner().labels().size(); ++i) {
      EXPECT_EQ(own.learner().labels()[i].query.first.traj_seed, other.learner().labels()[i].query.first.traj_seed);
      EXPECT_EQ(own.learner().labels()[i].answer, other.learner().labels()[i].answer);
    }
    EXPECT_EQ(own.learner().ensemble().all_params(), other.learner().ensemble().all_params()) << wave;
    EXPECT_EQ(so.learned_return, se.learned_return) << wave;
    EXPECT_EQ(so.oracle_return, se.oracle_return) << wave;
    // training waves, then one evaluation request with the learned and the oracle rollouts together
    ASSERT_GE(provider->calls.size(), 5u);
    EXPECT_EQ(provider->calls.back(), 2 * c.eval_rollouts);
    EXPECT_EQ(provider->calls.front(), wave);
    for (size_t i = 0; i + 1 < provider->calls.size(); ++i) EXPECT_LE(provider->calls[i], wave) << wave;
  }
}

TEST(ClosedLoop, AProviderThatLosesARolloutIsAnError) {
  struct Short : RolloutProvider {
    std::vector<Trajectory> plan(const std::vector<RolloutRequest>&) override { return {}; }
  };
  SessionConfig c = small(1, "flips:2", 0.2);
  Session s(c);
  s.set_rollout_provider(std::make_shared<Short>());
  try {
    s.run_round();
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("0 trajectories for 1 requests"), std::string::npos) << e.what();
  }
}

TEST(ClosedLoop, WalkerAndHumanoidSessionsRunEndToEnd) {
  const std::string dir = HSBC_TEST_CONFIG_DIR;
  for (const std::string task : {"walker", "humanoid"}) {
    SessionConfig c = load_session(dir + "/session.yaml",
                                   {"task=" + task, "members=4", "rounds=3", "threads=2", "output_dir=",
                                    "task_overrides.random_rounds=1", "task_overrides.train_length=60",
                                    "task_overrides.eval_length=20", "task_overrides.train_mppi.samples=16",
                                    "task_overrides.train_mppi.horizon=5", "task_overrides.eval_mppi.samples=16",
                                    "task_overrides.eval_mppi.horizon=5", "max_rollouts_per_round=3"},
                                   dir);
    Session s(c);
    const SessionSummary sum = s.run();
    EXPECT_EQ(sum.rounds, 3) << task;
    EXPECT_GT(sum.labels, 0) << task;
    EXPECT_TRUE(std::isfinite(sum.learned_return)) << task;
    EXPECT_TRUE(std::isfinite(sum.oracle_return)) << task;
    EXPECT_EQ(s.learner().ensemble().input_dim(), s.task().feature_dim()) << task;
  }
}

// A task without a ground-truth reward (the reacher example, its true_reward removed), answered from outside: the
// session runs; what needs a ground truth is NaN / null / empty, and a synthetic teacher is refused naming the key.
TEST(ClosedLoop, ATaskWithoutARewardRunsAnsweredFromOutside) {
  const std::string dir = HSBC_TEST_CONFIG_DIR;
  const std::string out = ::testing::TempDir() + "/no_reward_session";
  std::vector<std::string> ov{"task=reacher", "task_overrides.true_reward=~", "members=8", "rounds=3",
                              "max_rollouts_per_round=3", "task_overrides.random_rounds=1", "task_overrides.train_length=60",
                              "task_overrides.eval_length=30", "task_overrides.train_mppi.samples=32",
                              "task_overrides.eval_mppi.samples=32", "output_dir=" + out};
  {
    SessionConfig c = load_session(dir + "/session.yaml", ov, dir);  // the default teacher, flips:2
    try {
      Session s(c);
      ADD_FAILURE() << "a synthetic teacher on a task without a reward was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("task.true_reward: missing"), std::string::npos) << e.what();
    }
  }
  ov.push_back("teacher=none");
  const SessionConfig c = load_session(dir + "/session.yaml", ov, dir);
  Session s(c);
  EXPECT_FALSE(s.task().has_true_reward());
  EXPECT_THROW(s.run_round(), std::logic_error);
  for (int r = 0; r < c.rounds; ++r) {
    s.begin_round();
    while (!s.batch_complete()) {
      for (const Query& q : s.next_queries()) {  // a person who likes the elbow bent
        EXPECT_TRUE(q.first.true_reward.empty());
        EXPECT_TRUE(std::isnan(q.first.mean_true_reward()));
        const Answer a = q.first.qpos.row(1).mean() >= q.second.qpos.row(1).mean() ? Answer::kFirst : Answer::kSecond;
        ASSERT_TRUE(s.give_answer(q.id, a, "person"));
      }
    }
    const RoundRecord rec = s.end_round();
    EXPECT_EQ(rec.false_labels, -1);
    EXPECT_EQ(rec.answered, 10);
  }
  const SessionSummary sum = s.finish();
  EXPECT_FALSE(sum.ground_truth);
  EXPECT_TRUE(std::isnan(sum.learned_return));
  EXPECT_TRUE(std::isnan(sum.oracle_return));
  EXPECT_TRUE(std::isnan(sum.pearson));
  EXPECT_TRUE(std::isfinite(sum.learned_reward_return));
  EXPECT_GT(sum.label_agreement, 0.5);
  EXPECT_EQ(sum.answerers, std::vector<std::string>{"person"});
  ASSERT_EQ(s.last_evaluation().rollouts.size(), 1u);
  EXPECT_EQ(s.last_evaluation().rollouts[0].length(), 30);
  std::ifstream js(out + "/summary.json");
  const std::string text((std::istreambuf_iterator<char>(js)), std::istreambuf_iterator<char>());
  for (const char* k : {"\"oracle_return\": null", "\"pearson\": null", "\"learned_return\": null",
                        "\"learned_return_std\": null", "\"ground_truth\": false", "\"answerers\": [\"person\"]",
                        "\"teacher\": \"none\""})
    EXPECT_NE(text.find(k), std::string::npos) << k << " in\n" << text;
  std::ifstream rows(out + "/rounds.csv");
  std::string header, row;
  std::getline(rows, header);
  std::getline(rows, row);
  std::vector<std::string> cols;
  std::stringstream ss(row);
  for (std::string f; std::getline(ss, f, ',');) cols.push_back(f);
  while (cols.size() < 27) cols.push_back("");  // getline drops a last empty field
  EXPECT_EQ(cols[11], "");  // false_labels
  EXPECT_EQ(cols[24], "");  // eval_return
  EXPECT_EQ(cols[25], "");  // eval_pearson
}
