// rostest: crash and resume. The learner is started, killed with SIGKILL in the middle of the session, and started
// again with resume: it continues from the checkpoint of the last completed round (its first round planned is the
// one after it: no round is run again), no answered label is lost or asked twice (the dataset has no gap and no
// duplicate), and the session ends as the uninterrupted ROS-free session does, bit for bit (ensemble, labels.csv,
// rounds.csv but its timing columns, summary.json but its wall time). Resumed again with resume_rounds, the finished
// session goes on to them as the ROS-free session of that length (its earlier end's files kept); fewer rounds than
// done are refused, touching no file.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <hsbc_alignment/LearningStatus.h>
#include <hsbc_alignment/RewardEnsemble.h>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/session.hpp"

namespace {
pid_t start_learner(const std::string& dir, const std::string& args, bool resume, int resume_rounds = 0) {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string a1 = "_session_dir:=" + dir, a2 = "_args:=" + args, a3 = std::string("_resume:=") + (resume ? "true" : "false");
    const std::string a4 = "_resume_rounds:=" + std::to_string(resume_rounds);
    execl(HSBC_LEARNER_EXE, HSBC_LEARNER_EXE, "__name:=learner", a1.c_str(), a2.c_str(), a3.c_str(), a4.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}
std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
// rounds.csv without its timing columns (t_rollout .. t_round)
std::string untimed_rounds(const std::string& dir) {
  std::istringstream in(slurp(dir + "/rounds.csv"));
  std::string out, line;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    int i = 0;
    for (std::string c; std::getline(ls, c, ','); ++i)
      if (i < 19 || i > 23) out += c + ",";
    out += "\n";
  }
  return out;
}
std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  std::string t;
  while (is >> t) out.push_back(t);
  return out;
}
}  // namespace

TEST(RosResume, AKilledLearnerResumesWithoutLosingOrRepeatingALabel) {
  ros::NodeHandle nh, pnh("~");
  std::string dir, args;
  ASSERT_TRUE(pnh.getParam("session_dir", dir));
  ASSERT_TRUE(pnh.getParam("args", args));
  hsbc_alignment::LearningStatus last, first_resumed;  // the first status of the resumed learner, whatever its stage
  bool resumed = false;
  hsbc_alignment::RewardEnsemble ens;
  auto s1 = nh.subscribe<hsbc_alignment::LearningStatus>("/learner/status", 100,
                                                         [&](const hsbc_alignment::LearningStatus::ConstPtr& m) {
                                                           last = *m;
                                                           if (resumed && first_resumed.state.empty()) first_resumed = *m;
                                                         });
  auto s2 = nh.subscribe<hsbc_alignment::RewardEnsemble>("/learner/ensemble", 10,
                                                         [&](const hsbc_alignment::RewardEnsemble::ConstPtr& m) { ens = *m; });
  auto spin_until = [&](auto pred, double seconds) {
    const ros::WallTime t0 = ros::WallTime::now();
    while (ros::ok() && !pred() && (ros::WallTime::now() - t0).toSec() < seconds) {
      ros::spinOnce();
      ros::WallDuration(0.005).sleep();
    }
    return pred();
  };

  // resumes the session and waits for its end; true when the learner says "done" and exits 0
  int st = 0;
  auto resume_to_end = [&](int resume_rounds, const std::string& how_dir = "", const std::string& how_args = "") {
    last = hsbc_alignment::LearningStatus();
    const pid_t p = start_learner(how_dir.empty() ? dir : how_dir, how_args.empty() ? args : how_args, true, resume_rounds);
    const bool ended = spin_until([&] { return last.state == "done" || last.state == "failed"; }, 200);
    waitpid(p, &st, 0);
    return ended && last.state == "done" && WIFEXITED(st) && WEXITSTATUS(st) == 0;
  };

  pid_t pid = start_learner(dir, args, false);
  ASSERT_GT(pid, 0);
  // kill it in the middle of round 4, after three completed rounds
  ASSERT_TRUE(spin_until([&] { return last.round >= 3 && last.state != "starting"; }, 120)) << last.state;
  kill(pid, SIGKILL);
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st));
  for (int i = 0; i < 20; ++i) {  // what the killed learner had sent
    ros::spinOnce();
    ros::WallDuration(0.01).sleep();
  }
  const int killed_after = last.round;
  ASSERT_LT(killed_after, 6) << "the session ended before the kill";

  // a fresh start in the same directory is refused (it would overwrite the session)
  pid = start_learner(dir, args, false);
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) != 0) << "starting over an existing session must fail";

  // the rounds completed before the kill, as rounds.csv has them (with their times): a resume that ran them again
  // would write other times
  std::string done_rows;
  {
    std::istringstream rows(slurp(dir + "/rounds.csv"));
    std::string line;
    for (int i = 0; i <= killed_after && std::getline(rows, line); ++i) done_rows += line + "\n";
  }
  // a resume with other settings is refused, touching no file
  auto with = [&](const std::string& from, const std::string& to) {
    std::string a = args;
    const size_t at = a.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? a : a.replace(at, from.size(), to);
  };
  // and so is a resume of a directory that holds no session (a misspelt session_dir would otherwise start over)
  pid = start_learner(dir + "_nothing", args, true);
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) != 0) << "a resume of an empty directory must be refused";
  EXPECT_FALSE(std::ifstream(dir + "_nothing/rounds.csv").good());
  const std::string rows_before = slurp(dir + "/rounds.csv");
  pid = start_learner(dir, with("seed=7", "seed=8"), true);
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) != 0) << "a resume with another seed must be refused";
  EXPECT_EQ(slurp(dir + "/rounds.csv"), rows_before);

  // resumed with another thread count, the directory named another way (as hsbc_session's
  // resume allows: the session is the same)
  resumed = true;
  ASSERT_TRUE(resume_to_end(0, dir + "/", with("threads=2", "threads=1")))
      << last.state << ": " << last.message;
  EXPECT_EQ(last.round, 6);
  // resumed from the checkpoint of the last round completed before the kill (or of the one it was ending), without
  // running a completed round again
  EXPECT_FALSE(first_resumed.state.empty());
  EXPECT_GE(first_resumed.round, killed_after) << "the resumed learner ran completed rounds again";
  EXPECT_LE(first_resumed.round, killed_after + 1);
  EXPECT_EQ(slurp(dir + "/rounds.csv").substr(0, done_rows.size()), done_rows) << "completed rounds were run again";

  // the dataset: every query asked once, answered once, ids without a gap
  const hsbc::DatasetContents ds = hsbc::read_dataset(dir + "/preferences.log");
  std::map<int64_t, hsbc::Answer> answers;
  std::set<int64_t> asked;
  for (const auto& q : ds.queries) EXPECT_TRUE(asked.insert(q.query.id).second) << "query " << q.query.id << " asked twice";
  for (const auto& a : ds.answers) {
    EXPECT_EQ(answers.count(a.query.id), 0u) << "query " << a.query.id << " answered twice";
    answers[a.query.id] = a.answer;
  }
  ASSERT_FALSE(answers.empty());
  EXPECT_EQ(answers.begin()->first, 0);
  EXPECT_EQ(answers.rbegin()->first, static_cast<int64_t>(answers.size()) - 1) << "a gap in the answered ids";
  EXPECT_EQ(answers.size(), asked.size());

  // the same session without ROS and without a crash
  auto ov = split(args);
  for (auto& o : ov)
    if (o == "threads=2") o = "threads=1";  // as the resume ran (summary.json names it); the session is the same
  const std::string ref_dir = dir + "_uninterrupted";
  std::system(("rm -rf '" + ref_dir + "'").c_str());
  ov.push_back("output_dir=" + ref_dir);
  const hsbc::SessionConfig cfg = hsbc::load_session(hsbc::default_config_dir() + "/session.yaml", ov, hsbc::default_config_dir());
  hsbc::Session ref(cfg);
  for (int r = 0; r < cfg.rounds; ++r) ref.run_round();
  ref.finish();
  EXPECT_EQ(slurp(dir + "/ensemble.txt"), slurp(ref_dir + "/ensemble.txt"));
  EXPECT_EQ(slurp(dir + "/labels.csv"), slurp(ref_dir + "/labels.csv"));
  EXPECT_EQ(untimed_rounds(dir), untimed_rounds(ref_dir));
  const std::string js = slurp(dir + "/summary.json"), ref_js = slurp(ref_dir + "/summary.json");
  EXPECT_EQ(js.substr(0, js.find("\"wall_seconds\"")), ref_js.substr(0, ref_js.find("\"wall_seconds\"")));
  ASSERT_EQ(ref.learner().labels().size(), answers.size());
  for (const auto& l : ref.learner().labels()) EXPECT_EQ(answers[l.query.id], l.answer) << "query " << l.query.id;
  ASSERT_TRUE(spin_until([&] { return ens.round == 6; }, 5));
  std::vector<float> ref_params;
  for (int m = 0; m < cfg.members; ++m)
    ref_params.insert(ref_params.end(), ref.learner().ensemble().params(m),
                      ref.learner().ensemble().params(m) + ref.learner().ensemble().num_params());
  EXPECT_EQ(ens.params, ref_params) << "the resumed session ends where the uninterrupted one does";

  // the finished session taken two rounds further (resume_rounds), with the session's own arguments; fewer rounds
  // than done are refused, touching no file
  // (with threads=2, where learner_args.txt now says threads=1: arguments that pass, and are not written either)
  const std::string args_file = slurp(dir + "/learner_args.txt"), ck = slurp(dir + "/checkpoint.bin");
  ASSERT_NE(args_file.find("threads=1\n"), std::string::npos) << args_file;
  pid = start_learner(dir, args, true, 5);
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) != 0) << "5 rounds after 6 done must be refused";
  EXPECT_EQ(slurp(dir + "/summary.json"), js);
  EXPECT_EQ(slurp(dir + "/learner_args.txt"), args_file);
  EXPECT_EQ(slurp(dir + "/checkpoint.bin"), ck);
  ASSERT_TRUE(resume_to_end(8)) << last.state << ": " << last.message;
  EXPECT_EQ(last.round, 8);
  EXPECT_EQ(last.rounds, 8);
  EXPECT_EQ(slurp(dir + "/ended_round6/summary.json"), js) << "the files of the session's earlier end, kept";
  // as the ROS-free session of 8 rounds
  ov.back() = "output_dir=" + ref_dir + "8";
  std::system(("rm -rf '" + ref_dir + "8'").c_str());
  for (auto& o : ov)
    if (o == "rounds=6") o = "rounds=8";
  hsbc::Session ref8(hsbc::load_session(hsbc::default_config_dir() + "/session.yaml", ov, hsbc::default_config_dir()));
  ref8.run();
  EXPECT_EQ(slurp(dir + "/ensemble.txt"), slurp(ref_dir + "8/ensemble.txt"));
  EXPECT_EQ(slurp(dir + "/labels.csv"), slurp(ref_dir + "8/labels.csv"));
  EXPECT_EQ(untimed_rounds(dir), untimed_rounds(ref_dir + "8"));
  // given the rounds it has done, it ends there at once: evaluated again, nothing moved
  const std::string js8 = slurp(dir + "/summary.json");
  ASSERT_TRUE(resume_to_end(8)) << last.state << ": " << last.message;
  EXPECT_EQ(last.round, 8);
  const std::string again = slurp(dir + "/summary.json");
  EXPECT_EQ(again.substr(0, again.find("\"wall_seconds\"")), js8.substr(0, js8.find("\"wall_seconds\"")));
  EXPECT_FALSE(std::ifstream(dir + "/ended_round8").good());
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_ros_resume");
  return RUN_ALL_TESTS();
}
