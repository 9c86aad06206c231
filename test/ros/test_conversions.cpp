// Message converters and the dataset bag, without a master: core types survive a round trip through their messages
// (and a dataset through a bag and back) exactly, and a malformed message is refused naming the field.
#include <gtest/gtest.h>

#include "expect_trajectory.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/ros/conversions.hpp"
#include "hsbc_alignment/ros/dataset_bag.hpp"
#include "hsbc_alignment/ros/learner_node.hpp"
#include "hsbc_alignment/ros/launch_directory.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

using namespace hsbc_ros;

namespace {
hsbc::Segment segment(hsbc::Rng& rng, int L, int d) {
  hsbc::Segment s;
  s.features.resize(d, L);
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < d; ++i) s.features(i, t) = static_cast<float>(rng.normal());
  for (int t = 0; t < L; ++t) s.true_reward.push_back(rng.uniform());
  s.qpos = Eigen::MatrixXd::Random(3, L);
  s.qvel = Eigen::MatrixXd::Random(2, L);
  s.traj_seed = rng();
  s.start = 17;
  return s;
}
}  // namespace

TEST(Conversions, QueriesRoundTripExactly) {
  hsbc::Rng rng(4);
  hsbc::Query q;
  q.id = 42;
  q.round = 7;
  q.disagreement = 0.8125;
  q.first = segment(rng, 6, 4);
  q.second = segment(rng, 6, 4);
  const hsbc_alignment::Query m = to_msg(q, 40, 12.5, 20.0);
  EXPECT_EQ(m.group, 40);
  EXPECT_DOUBLE_EQ(m.posted.toSec(), 12.5);
  EXPECT_EQ(m.first.features.size(), 24u);
  EXPECT_EQ(m.first.features[1 * 4 + 2], q.first.features(2, 1)) << "features are step-major";
  const hsbc::Query back = from_msg(m);
  EXPECT_EQ(back.id, 42);
  EXPECT_EQ(back.round, 7);
  EXPECT_EQ(back.disagreement, q.disagreement);
  EXPECT_TRUE((back.first.features.array() == q.first.features.array()).all());
  EXPECT_TRUE((back.second.qpos.array() == q.second.qpos.array()).all());
  EXPECT_TRUE((back.second.qvel.array() == q.second.qvel.array()).all());
  EXPECT_EQ(back.first.true_reward, q.first.true_reward);
  EXPECT_EQ(back.second.traj_seed, q.second.traj_seed);
}

TEST(Conversions, MalformedSegmentsAreRefusedNamingTheField) {
  hsbc::Rng rng(5);
  hsbc_alignment::Segment m = to_msg(segment(rng, 5, 3));
  m.features.pop_back();
  try {
    from_msg(m);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("segment.features"), std::string::npos) << e.what();
  }
  m = to_msg(segment(rng, 5, 3));
  m.qvel.push_back(1.0);
  EXPECT_THROW(from_msg(m), std::invalid_argument);
  m = to_msg(segment(rng, 5, 3));
  m.length = 0;
  EXPECT_THROW(from_msg(m), std::invalid_argument);
}

TEST(Conversions, EnsemblesRoundTripAndPredictTheSame) {
  const hsbc::RewardEnsemble e(3, 6, 9);
  const hsbc_alignment::RewardEnsemble m = to_msg(e);
  EXPECT_EQ(m.members, 3);
  EXPECT_EQ(m.params.size(), static_cast<size_t>(3 * e.num_params()));
  const hsbc::RewardEnsemble back = from_msg(m);
  hsbc::MatrixXf x = hsbc::MatrixXf::Random(6, 10);
  hsbc::MatrixXf a, b;
  hsbc::MlpWorkspace ws;
  e.forward_all(x, ws, a);
  back.forward_all(x, ws, b);
  EXPECT_TRUE((a.array() == b.array()).all());
  hsbc_alignment::RewardEnsemble bad = m;
  bad.num_params += 1;
  EXPECT_THROW(from_msg(bad), std::invalid_argument);
  bad = m;
  bad.params.pop_back();
  EXPECT_THROW(from_msg(bad), std::invalid_argument);
}

TEST(Conversions, AnswerCodes) {
  hsbc::Answer a;
  for (hsbc::Answer x : {hsbc::Answer::kFirst, hsbc::Answer::kSecond, hsbc::Answer::kEqual, hsbc::Answer::kSkip}) {
    ASSERT_TRUE(from_answer_code(to_answer_code(x), a));
    EXPECT_EQ(a, x);
  }
  EXPECT_EQ(to_answer_code(hsbc::Answer::kSecond), hsbc_alignment::Answer::SECOND);
  EXPECT_FALSE(from_answer_code(4, a));
  EXPECT_FALSE(from_answer_code(255, a));
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}

TEST(Conversions, TrajectoriesRoundTripExactly) {
  hsbc::Rng rng(6);
  hsbc::Trajectory t;
  t.task = "cartpole";
  t.seed = rng();
  t.dt = 0.05;
  const int T = 7;
  t.features = hsbc::MatrixXf::Random(6, T);
  for (int i = 0; i < T; ++i) t.true_reward.push_back(rng.uniform());
  t.qpos = Eigen::MatrixXd::Random(2, T);
  t.qvel = Eigen::MatrixXd::Random(2, T);
  t.actions = Eigen::MatrixXd::Random(1, T);
  t.dropped_samples = 3;
  t.unstable = true;
  const hsbc_alignment::Trajectory m = to_msg(t, "abc");
  EXPECT_EQ(m.task_fingerprint, "abc");
  EXPECT_EQ(m.qpos[3 * 2 + 1], t.qpos(1, 3)) << "step-major";
  const hsbc::Trajectory b = from_msg(m);
  expect_same_steps(b, t);
  EXPECT_EQ(b.task, t.task);
  EXPECT_EQ(b.dt, t.dt);
  EXPECT_EQ(b.dropped_samples, 3);
  EXPECT_TRUE(b.unstable);
  hsbc_alignment::Trajectory bad = m;
  bad.actions.pop_back();
  try {
    from_msg(bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("trajectory.actions"), std::string::npos) << e.what();
  }
}

TEST(Conversions, RolloutRequestsRoundTripThroughGoals) {
  hsbc::RewardEnsemble ens(3, 5, 9);
  hsbc::RolloutRequest r;
  r.ensemble = &ens;
  r.mppi = {100, 12, 0.9, 0.02, 8};
  r.length = 33;
  r.seed = 1234567890123ull;
  r.exploration_noise = 0.15;
  r.random_hold = 4;
  auto g = to_goal(r, "fp");
  EXPECT_EQ(g.reward, hsbc_alignment::PlanTrajectoryGoal::ENSEMBLE);
  EXPECT_EQ(g.task_fingerprint, "fp");
  std::unique_ptr<hsbc::RewardEnsemble> held;
  const hsbc::RolloutRequest b = from_goal(g, held);
  ASSERT_TRUE(held);
  EXPECT_EQ(b.ensemble, held.get());
  EXPECT_EQ(held->all_params(), ens.all_params());
  EXPECT_EQ(b.mode, hsbc::PolicyMode::kMppi);
  EXPECT_EQ(b.mppi.samples, 100);
  EXPECT_EQ(b.mppi.horizon, 12);
  EXPECT_EQ(b.mppi.sigma, 0.9);
  EXPECT_EQ(b.mppi.lambda, 0.02);
  EXPECT_EQ(b.mppi.samples_per_chunk, 8);
  EXPECT_EQ(b.length, 33);
  EXPECT_EQ(b.seed, r.seed);
  EXPECT_EQ(b.exploration_noise, 0.15);
  EXPECT_EQ(b.random_hold, 4);
  EXPECT_EQ(b.mppi.method, "mppi");
  r.mppi.method = "spline";  // the planner travels with the goal
  r.mppi.knots = 5;
  const hsbc::RolloutRequest s = from_goal(to_goal(r, "fp"), held);
  EXPECT_EQ(s.mppi.method, "spline");
  EXPECT_EQ(s.mppi.knots, 5);
  r.mppi.method = "mppi";
  r.ensemble = nullptr;
  EXPECT_EQ(to_goal(r, "").reward, hsbc_alignment::PlanTrajectoryGoal::GROUND_TRUTH);
  EXPECT_EQ(from_goal(to_goal(r, ""), held).ensemble, nullptr);
  EXPECT_FALSE(held);
  r.mode = hsbc::PolicyMode::kRandom;
  EXPECT_EQ(from_goal(to_goal(r, ""), held).mode, hsbc::PolicyMode::kRandom);
  g = to_goal(r, "");
  g.start_qpos = {1.0};
  EXPECT_THROW(from_goal(g, held), std::invalid_argument) << "a start qpos without qvel";
}

namespace {
// A file in a new directory under gtest's TempDir() (TEST_TMPDIR: scripts/run_tests.sh removes it after the run).
std::string temp_path(const std::string& name) {
  std::string dir = ::testing::TempDir() + "hsbc_bag_XXXXXX";
  const char* d = mkdtemp(&dir[0]);
  return std::string(d ? d : "/tmp") + "/" + name;
}
void expect_same_dataset(const hsbc::DatasetContents& a, const hsbc::DatasetContents& b) {
  ASSERT_EQ(a.queries.size(), b.queries.size());
  for (size_t i = 0; i < a.queries.size(); ++i) {
    EXPECT_EQ(a.queries[i].query.id, b.queries[i].query.id);
    EXPECT_EQ(a.queries[i].query.round, b.queries[i].query.round);
    EXPECT_EQ(a.queries[i].group, b.queries[i].group);
    EXPECT_EQ(a.queries[i].query.disagreement, b.queries[i].query.disagreement);
    EXPECT_TRUE(a.queries[i].query.first.features == b.queries[i].query.first.features);
    EXPECT_TRUE(a.queries[i].query.second.qpos == b.queries[i].query.second.qpos);
    EXPECT_EQ(a.queries[i].query.second.true_reward, b.queries[i].query.second.true_reward);
  }
  ASSERT_EQ(a.answers.size(), b.answers.size());
  for (size_t i = 0; i < a.answers.size(); ++i) {
    EXPECT_EQ(a.answers[i].query.id, b.answers[i].query.id);
    EXPECT_EQ(a.answers[i].answer, b.answers[i].answer);
    EXPECT_EQ(a.answers[i].answerer, b.answers[i].answerer);
    EXPECT_TRUE(a.answers[i].query.first.features == b.answers[i].query.first.features);
  }
}
}  // namespace

// A dataset goes into a bag and back unchanged (expiry records aside), also through the hsbc_dataset tool; a query
// asked again after it expired is read once; an answer without its query is skipped and counted.
TEST(DatasetBag, ADatasetRoundTripsThroughABag) {
  hsbc::Rng rng(8);
  const std::string log = temp_path("preferences.log");
  {
    hsbc::PreferenceStore store(log);
    std::vector<hsbc::Query> qs;
    for (int i = 0; i < 4; ++i) {
      hsbc::Query q;
      q.id = i;
      q.round = i / 2;
      q.disagreement = rng.uniform();
      q.first = segment(rng, 5, 3);
      q.second = segment(rng, 5, 3);
      qs.push_back(q);
    }
    ASSERT_TRUE(store.submit({qs[0], qs[1]}, 0, 100.0, 0.0).ok);
    ASSERT_TRUE(store.submit({qs[2], qs[3]}, 2, 101.0, 5.0).ok);
    ASSERT_TRUE(store.answer(0, hsbc::Answer::kFirst, "teacher:flips:2", 100.5).ok);
    ASSERT_TRUE(store.answer(1, hsbc::Answer::kEqual, "alice", 100.6).ok);
    ASSERT_TRUE(store.answer(2, hsbc::Answer::kSkip, "bob", 101.5).ok);
    ASSERT_EQ(store.expire(200.0), std::vector<int64_t>{3});
    ASSERT_TRUE(store.submit({qs[3]}, 3, 201.0, 0.0).ok);  // asked again
    ASSERT_TRUE(store.answer(3, hsbc::Answer::kSecond, "alice", 202.0).ok);
  }
  const hsbc::DatasetContents d = hsbc::read_dataset(log);
  ASSERT_EQ(d.queries.size(), 5u) << "the re-asked query is recorded twice in the log";
  const std::string bag = temp_path("labels.bag");
  write_dataset_bag(d, bag);
  const hsbc::DatasetContents b = read_dataset_bag(bag);
  EXPECT_EQ(b.dropped_lines, 0);
  hsbc::DatasetContents once = d;  // what a bag keeps: each query once
  once.queries.pop_back();
  expect_same_dataset(once, b);

  // and through the command-line tool, back to a log
  const std::string log2 = temp_path("back.log");
  const std::string cmd = std::string(HSBC_DATASET_EXE) + " to-log " + bag + " " + log2 + " >/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  expect_same_dataset(once, hsbc::read_dataset(log2));
  EXPECT_NE(std::system(cmd.c_str()), 0) << "an existing output is not overwritten";

  // an answer whose query the bag lacks is skipped, and counted
  hsbc::DatasetContents partial = d;
  partial.queries.erase(partial.queries.begin());
  const std::string bag2 = temp_path("partial.bag");
  write_dataset_bag(partial, bag2);
  const hsbc::DatasetContents p = read_dataset_bag(bag2);
  EXPECT_EQ(p.dropped_lines, 1);
  EXPECT_EQ(p.answers.size(), d.answers.size() - 1);
}

TEST(DatasetBag, AFileThatIsNoBagIsAnErrorNamingIt) {
  const std::string notbag = temp_path("not.bag");
  std::ofstream(notbag) << "hsbc_preferences 1\n";
  try {
    read_dataset_bag(notbag);
    FAIL() << "read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(notbag), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_dataset_bag("/nonexistent/x.bag"), std::runtime_error);
  EXPECT_TRUE(is_bag_path("a/b.bag"));
  EXPECT_FALSE(is_bag_path("a/preferences.log"));
  EXPECT_FALSE(is_bag_path(".bag"));
}

TEST(DatasetBag, MutatedBagsAreReadOrRefusedWithAMessage) {
  // a real dataset bag, then 400 seeded mutants (bits flipped, bytes replaced or inserted, truncation; 1-3 edits):
  // each must be read or refused with a std::exception, never crash (also run under the sanitizers: ros suite)
  hsbc::Rng rng(21);
  hsbc::DatasetContents d;
  for (int i = 0; i < 6; ++i) {
    hsbc::PendingQuery p;
    p.query.id = i;
    p.query.round = i / 3;
    p.query.first = segment(rng, 5, 3);
    p.query.second = segment(rng, 5, 3);
    p.group = i / 3;
    p.posted = 100.0 + i;
    d.queries.push_back(p);
    hsbc::LabeledQuery l;
    l.query = p.query;
    l.answer = i % 2 ? hsbc::Answer::kFirst : hsbc::Answer::kSecond;
    l.answerer = "alice";
    d.answers.push_back(l);
  }
  const std::string bag = temp_path("fuzz_source.bag");
  write_dataset_bag(d, bag);
  std::ifstream in(bag, std::ios::binary);
  const std::string src((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(src.size(), 500u);
  const std::string path = temp_path("fuzz.bag");
  int loaded = 0, refused = 0;
  for (int n = 0; n < 400; ++n) {
    std::string s = src;
    const int edits = 1 + static_cast<int>(rng.below(3));
    for (int e = 0; e < edits && !s.empty(); ++e) {
      const size_t at = rng.below(s.size());
      switch (rng.below(4)) {
        case 0: s[at] = static_cast<char>(s[at] ^ (1 << rng.below(8))); break;
        case 1: s[at] = static_cast<char>(rng.below(256)); break;
        case 2: s.insert(at, 1, static_cast<char>(rng.below(256))); break;
        default: s.resize(at);
      }
    }
    std::ofstream(path, std::ios::binary | std::ios::trunc) << s;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      const hsbc::DatasetContents r = read_dataset_bag(path);
      ++loaded;
      EXPECT_LE(r.queries.size(), d.queries.size()) << n;
    } catch (const std::exception& e) {
      ++refused;
      EXPECT_FALSE(std::string(e.what()).empty()) << n;
    }
    // a damaged length must not make the reader allocate and fill gigabytes first (one mutant took 130 s so)
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0) << "mutant " << n;
  }
  std::printf("mutated bags: %d read, %d refused with a message\n", loaded, refused);
  EXPECT_GT(refused, 0);
}

// roslaunch runs nodes in ROS_HOME; a node there moves to the directory of the roslaunch that started it, so that
// task:=robot.yaml or session_dir:=s1 mean that directory; a node started anywhere else stays where it is.
TEST(LaunchDirectory, ANodeInRosHomeMovesToWhereRoslaunchRan) {
  namespace fs = std::filesystem;
  const fs::path top = fs::path(::testing::TempDir()) / ("launch_dir_" + std::to_string(::getpid()));
  const fs::path ros_home = top / "ros_home", user = top / "user dir", other = top / "other";
  for (const auto& d : {ros_home, user, other, top / "home" / ".ros", user / "rel_home"}) fs::create_directories(d);
  const std::string rh = ros_home.string(), u = user.string();
  EXPECT_EQ(launch_directory_for(rh, rh, "", u), u);
  EXPECT_EQ(launch_directory_for(rh, rh + "/", "", u), u) << "ROS_HOME with a trailing slash";
  EXPECT_EQ(launch_directory_for(other.string(), rh, "", u), "") << "not in ROS_HOME (rosrun, a shell, cwd=node)";
  EXPECT_EQ(launch_directory_for(rh, rh, "", ""), "") << "no roslaunch among the ancestors";
  EXPECT_EQ(launch_directory_for(rh, rh, "", rh), "") << "roslaunch ran in ROS_HOME itself";
  EXPECT_EQ(launch_directory_for(rh, rh, "", (top / "gone").string()), "");
  EXPECT_EQ(launch_directory_for((top / "home" / ".ros").string(), "", (top / "home").string(), u), u)
      << "ROS_HOME unset: ~/.ros";
  EXPECT_EQ(launch_directory_for((user / "rel_home").string(), "rel_home", "", u), u)
      << "a relative ROS_HOME is taken from roslaunch's directory";
  // this test is not run by roslaunch: it stays where it is
  const fs::path before = fs::current_path();
  EXPECT_EQ(launcher_directory(), "");
  EXPECT_EQ(use_launch_directory(), "");
  EXPECT_EQ(fs::current_path(), before);
  fs::remove_all(top);
}

// A ROS session's resume compares its learner_args.txt with the new arguments, but for what a resume may change:
// the thread count, the evaluation's settings, whether the evaluation is rendered (eval_clip) and how the directory
// is named.
TEST(LearnerArgs, AResumeMayChangeThreadsTheEvaluationAndTheDirectorysName) {
  const std::string was = "config /c/session.yaml\ntask=cartpole\nseed=7\nthreads=2\n"
                          "task_overrides.eval_mppi.samples=64\ntask_overrides.train_mppi.samples=32\noutput_dir=/tmp/s\n";
  EXPECT_EQ(resume_relevant_args(was), "config /c/session.yaml\ntask=cartpole\nseed=7\ntask_overrides.train_mppi.samples=32\n");
  EXPECT_EQ(resume_relevant_args(was),
            resume_relevant_args("config /c/session.yaml\ntask=cartpole\nseed=7\nthreads=1\neval_rollouts=3\neval_clip=false\n"
                                 "task_overrides.eval_length=99\ntask_overrides.train_mppi.samples=32\noutput_dir=s\n"));
  for (const std::string now : {"config /c/session.yaml\ntask=cartpole\nseed=8\ntask_overrides.train_mppi.samples=32\n",
                                "config /c/session.yaml\ntask=cartpole\nseed=7\ntask_overrides.train_mppi.samples=64\n",
                                "config /c/other.yaml\ntask=cartpole\nseed=7\ntask_overrides.train_mppi.samples=32\n",
                                "config /c/session.yaml\ntask=cartpole\nseed=7\n"})
    EXPECT_NE(resume_relevant_args(was), resume_relevant_args(now)) << now;
}
