// Exact checkpoints, without ROS: a session stopped after a round and resumed from its checkpoint (once or twice)
// ends bit for bit as the uninterrupted one (ensemble, labels, rounds.csv but its timing columns, labels.csv,
// summary.json but its wall time); a checkpoint of other settings, another version or build, every truncation and
// random byte flips of a real checkpoint are refused with the reason, changing no file; resume_rounds lengthens or
// ends the session as one of that length; recorded answers
// (RecordedAnswers) and replayed rounds (recorded_rounds) rebuild a session exactly; hsbc_session stops
// (stop_after), resumes (resume=true) and refuses like the core.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "session_testing.hpp"

using namespace hsbc;

namespace {
using hsbc_test::slurp;
using hsbc_test::spit;
SessionConfig small(const std::string& dir, std::vector<std::string> more = {}) {
  return hsbc_test::small_session(dir, more);
}
std::string tmpdir(const std::string& name) { return hsbc_test::fresh_dir("hsbc_ckpt", name); }
// rounds.csv without its timing columns (t_rollout .. t_round)
std::string untimed_rounds(const std::string& dir) {
  std::istringstream in(slurp(dir + "/rounds.csv"));
  std::string out, line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) f.push_back(c);
    for (size_t i = 0; i < f.size(); ++i)
      if (i < 19 || i > 23) out += f[i] + ",";
    out += "\n";
  }
  return out;
}
// summary.json without the wall time and the thread count
std::string untimed_summary(const std::string& json) {
  std::string s = json.substr(0, json.find("\"wall_seconds\""));
  const size_t t = s.find("\"threads\"");
  return t == std::string::npos ? s : s.erase(t, s.find('\n', t) - t);
}
std::vector<float> params(const Session& s) {
  const RewardEnsemble& e = s.learner().ensemble();
  std::vector<float> p;
  for (int m = 0; m < e.members(); ++m) p.insert(p.end(), e.params(m), e.params(m) + e.num_params());
  return p;
}
bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}
// Runs cfg's session, stopping after each round in `stops` (the Session destroyed, as if killed) and resuming
// (with resume_threads threads when > 0).
std::vector<float> run_with_stops(const SessionConfig& cfg, const std::vector<int>& stops, SessionSummary* sum,
                                  int resume_threads = 0) {
  auto s = std::make_unique<Session>(cfg);
  SessionConfig again = cfg;
  if (resume_threads > 0) again.threads = resume_threads;
  for (int stop : stops) {
    while (s->rounds_done() < stop) s->run_round();
    s.reset();
    std::string note;
    s = Session::resume(again, &note);
    EXPECT_EQ(s->rounds_done(), stop) << note;
  }
  while (s->rounds_done() < cfg.rounds) s->run_round();
  *sum = s->finish();
  return params(*s);
}
void expect_same_session(const std::string& a, const std::string& b) {
  EXPECT_EQ(slurp(a + "/ensemble.txt"), slurp(b + "/ensemble.txt"));
  EXPECT_EQ(slurp(a + "/labels.csv"), slurp(b + "/labels.csv"));
  EXPECT_EQ(untimed_rounds(a), untimed_rounds(b));
  EXPECT_EQ(untimed_summary(slurp(a + "/summary.json")), untimed_summary(slurp(b + "/summary.json")));
}
// a refused resume changes no file of the session
void expect_refused(const SessionConfig& cfg, const std::string& why_part, const std::string& what, int rounds = 0) {
  const std::string ck = slurp(Session::checkpoint_path(cfg.output_dir)), csv = slurp(cfg.output_dir + "/rounds.csv");
  const std::string summary = slurp(cfg.output_dir + "/summary.json");
  try {
    Session::resume(cfg, nullptr, rounds);
    ADD_FAILURE() << what << ": accepted";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find(why_part), std::string::npos) << what << ": " << e.what();
  }
  EXPECT_EQ(slurp(Session::checkpoint_path(cfg.output_dir)), ck) << what;
  EXPECT_EQ(slurp(cfg.output_dir + "/rounds.csv"), csv) << what;
  EXPECT_EQ(slurp(cfg.output_dir + "/summary.json"), summary) << what;
}
}  // namespace

TEST(Checkpoint, ResumedSessionsEndAsTheUninterruptedOneBitForBit) {
  for (const std::string method : {"hsbc", "bt", "hsbc_auto", "rime"}) {
    SCOPED_TRACE(method);
    // evaluated every 2 rounds; BT over 5 rounds with another teacher, whose EQUAL threshold follows the returns it
    // has seen (teacher state that a resume must restore); HSBC with gamma auto, whose probe and estimate are the
    // learner's own state, and RIME, whose trust statistics are
    std::vector<std::string> m{method == "hsbc_auto" ? "method=hsbc" : "method=" + method,
                               method == "bt" ? "teacher=mistake:0.2+equal:0.1" : "teacher=flips:2",
                               method == "bt" ? "rounds=5" : "rounds=6", "eval_every=2"};
    if (method == "hsbc_auto") m.push_back("gamma=auto");
    const SessionConfig a = small(tmpdir("a" + method), m);
    SessionSummary sa, sb, sc;
    const std::vector<float> pa = run_with_stops(a, {}, &sa);
    // stopped after round 3; and after rounds 1 and 4 (a resumed session resumed again) with one thread instead
    // of two (not part of the session: a checkpoint resumes with any thread count)
    SessionConfig b = small(tmpdir("b" + method), m);
    const std::vector<float> pb = run_with_stops(b, {3}, &sb);
    SessionConfig c = small(tmpdir("c" + method), m);
    const std::vector<float> pc = run_with_stops(c, {1, 4}, &sc, 1);
    EXPECT_TRUE(same_bits(pa, pb));
    EXPECT_TRUE(same_bits(pa, pc));
    expect_same_session(a.output_dir, b.output_dir);
    expect_same_session(a.output_dir, c.output_dir);
    EXPECT_EQ(sb.labels, sa.labels);
    EXPECT_EQ(sb.learned_return, sa.learned_return);
    EXPECT_EQ(sb.oracle_return, sa.oracle_return);
    // wall time counts the rounds before the stop too
    std::istringstream rounds(slurp(b.output_dir + "/rounds.csv"));
    double t_rounds = 0;
    std::string line;
    std::getline(rounds, line);
    while (std::getline(rounds, line)) {
      std::vector<std::string> f;
      std::stringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
      t_rounds += std::stod(f[23]);
    }
    EXPECT_GE(sb.wall_seconds, t_rounds * 0.999);
  }
}

// Everything a checkpoint holds comes back: the checkpoint of a session just resumed is, byte for byte, the one it
// was resumed from (the teacher's returns seen included, which few answers depend on).
TEST(Checkpoint, AResumedSessionsCheckpointIsTheOneItResumedFrom) {
  for (const std::string teacher : {"teacher=mistake:0.2+equal:0.1", "teacher=stoc:0.5+skip:0.5"}) {
    const SessionConfig c = small(tmpdir("same"), {"method=bt", teacher, "rounds=5"});
    auto s = std::make_unique<Session>(c);
    while (s->rounds_done() < 3) s->run_round();
    const std::string before = encode_checkpoint(s->checkpoint());
    EXPECT_EQ(slurp(Session::checkpoint_path(c.output_dir)), before);
    s.reset();
    s = Session::resume(c);
    const SessionCheckpoint again = s->checkpoint();
    EXPECT_GT(again.teacher_seen, 0) << teacher;
    EXPECT_TRUE(encode_checkpoint(again) == before) << teacher;
  }
}

TEST(Checkpoint, WithoutACheckpointResumeStartsAtTheFirstRound) {
  const SessionConfig c = small(tmpdir("none"));
  std::string note;
  auto s = Session::resume(c, &note);
  EXPECT_EQ(s->rounds_done(), 0);
  EXPECT_NE(note.find("no checkpoint"), std::string::npos) << note;
  EXPECT_TRUE(Session::holds_session(c.output_dir));  // rounds.csv, written when it started
  EXPECT_FALSE(Session::holds_session(c.output_dir + "/nothing"));
  EXPECT_EQ(Session::resume(small(tmpdir("none4")), nullptr, 4)->config().rounds, 4) << "resume_rounds from the start";
}

TEST(Checkpoint, OtherSettingsVersionsAndBuildsAreRefusedWithTheReason) {
  const SessionConfig c = small(tmpdir("other"), {"rounds=3"});
  {
    Session s(c);
    s.run_round();
    s.run_round();
  }
  SessionConfig other = small(c.output_dir, {"rounds=3", "seed=8", "gamma=0.25"});
  expect_refused(other, "seed: 7 in the checkpoint, 8 now", "another seed");
  expect_refused(other, "gamma: 0.20000000000000001 in the checkpoint, 0.25 now", "another gamma");
  expect_refused(small(c.output_dir, {"rounds=3", "task_overrides.train_mppi.samples=65"}),
                 "task.train_mppi.samples: 64 in the checkpoint, 65 now", "another planner");
  expect_refused(small(c.output_dir, {"rounds=3", "method=bt"}), "method: hsbc in the checkpoint, bt now", "another method");

  const std::string path = Session::checkpoint_path(c.output_dir), good = slurp(path);
  std::string bad = good;
  bad[8] = static_cast<char>(kCheckpointVersion + 1);  // a later format version
  spit(path, bad);
  expect_refused(c, "format version " + std::to_string(kCheckpointVersion + 1) + "; this build reads version " +
                        std::to_string(kCheckpointVersion), "another version");
  bad = good;
  bad[0] = 'X';
  spit(path, bad);
  expect_refused(c, "not a checkpoint", "bad magic");
  SessionCheckpoint ck = decode_checkpoint(good.data(), good.size());
  ck.build = "compiler 1.0; simd none";
  spit(path, encode_checkpoint(ck));
  expect_refused(c, "another build (compiler 1.0; simd none; this build: " + checkpoint_build() + ")", "another build");
  // another version of the code: a setting it did not have yet, one it no longer has
  ck = decode_checkpoint(good.data(), good.size());
  ASSERT_EQ(ck.settings.back().first.rfind("hsbc.", 0), 0u) << ck.settings.back().first;
  const std::string newer = ck.settings.back().first;
  ck.settings.back().first = "hsbc.retired_knob";
  spit(path, encode_checkpoint(ck));
  expect_refused(c, newer + ": not in the checkpoint", "a setting added since");
  expect_refused(c, "hsbc.retired_knob: " + ck.settings.back().second + " in the checkpoint, unknown now", "a setting retired");
  expect_refused(c, "another version of hsbc_alignment wrote it; resume it with the build that started the session",
                 "the hint");

  spit(path, good);
  auto s = Session::resume(c);  // and the good one is taken
  EXPECT_EQ(s->rounds_done(), 2);
  // the checkpoint of the round before is kept beside it
  const std::string prev = slurp(c.output_dir + "/checkpoint.prev.bin");
  EXPECT_EQ(decode_checkpoint(prev.data(), prev.size()).round, 1);
}

// The evaluation never feeds back into learning, so a session resumed with other evaluation settings goes on as
// before and is evaluated with the new ones: a finished session resumed with another evaluation planner and length
// ends exactly as a session run with those from the start (ensemble, rounds, summary).
TEST(Checkpoint, OtherEvaluationSettingsReevaluateTheSameSession) {
  const std::vector<std::string> eval_b{"rounds=3", "task_overrides.eval_mppi.samples=32",
                                        "task_overrides.eval_mppi.method=spline", "task_overrides.eval_length=40"};
  const SessionConfig a = small(tmpdir("eval_a"), {"rounds=3"});
  {
    Session s(a);
    s.run();
  }
  SessionConfig b = small(a.output_dir, eval_b);
  std::string note;
  SessionSummary resumed;
  std::vector<float> resumed_params;
  {
    auto s = Session::resume(b, &note);
    EXPECT_EQ(s->rounds_done(), 3);
    EXPECT_NE(note.find("evaluation settings changed (task.eval_length: 30 -> 40"), std::string::npos) << note;
    EXPECT_NE(note.find("task.eval_mppi.method: mppi -> spline"), std::string::npos) << note;
    resumed = s->finish();
    resumed_params = params(*s);
  }
  const SessionConfig fresh = small(tmpdir("eval_b"), eval_b);
  Session f(fresh);
  const SessionSummary direct = f.run();
  EXPECT_TRUE(same_bits(resumed_params, params(f)));
  EXPECT_EQ(resumed.learned_return, direct.learned_return);
  EXPECT_EQ(resumed.oracle_return, direct.oracle_return) << "the oracle evaluated again, with the new settings";
  EXPECT_EQ(resumed.pearson, direct.pearson);
  EXPECT_EQ(untimed_summary(slurp(b.output_dir + "/summary.json")), untimed_summary(slurp(fresh.output_dir + "/summary.json")));
  EXPECT_EQ(untimed_rounds(b.output_dir), untimed_rounds(fresh.output_dir));
  // the summary names the evaluation it ran, the earlier end's (kept in ended_round3/) the one before
  const std::string evaluation = "\"evaluation\": {\"method\": \"spline\", \"samples\": 32, \"horizon\": 10";
  EXPECT_NE(slurp(b.output_dir + "/summary.json").find(evaluation), std::string::npos) << slurp(b.output_dir + "/summary.json");
  EXPECT_NE(slurp(b.output_dir + "/summary.json").find("\"knots\": 3, \"length\": 40, \"rollouts\": 1, \"oracle\": true}"), std::string::npos);
  EXPECT_NE(slurp(b.output_dir + "/ended_round3/summary.json").find("\"evaluation\": {\"method\": \"mppi\", \"samples\": 64"),
            std::string::npos) << slurp(b.output_dir + "/ended_round3/summary.json");
  // the same evaluation again moves nothing and writes the same summary; the first one again keeps the second's end
  const std::string second = untimed_summary(slurp(b.output_dir + "/summary.json"));
  Session::resume(b)->finish();
  EXPECT_EQ(untimed_summary(slurp(b.output_dir + "/summary.json")), second);
  EXPECT_NE(::access((b.output_dir + "/ended_round3-2").c_str(), F_OK), 0) << "nothing moved";
  Session::resume(small(a.output_dir, {"rounds=3"}))->finish();
  EXPECT_EQ(untimed_summary(slurp(b.output_dir + "/ended_round3-2/summary.json")), second);
  EXPECT_EQ(untimed_summary(slurp(a.output_dir + "/summary.json")),
            untimed_summary(slurp(b.output_dir + "/ended_round3/summary.json")));
  // another number of evaluation rollouts alone is another evaluation too
  const std::string first = untimed_summary(slurp(a.output_dir + "/summary.json"));
  Session::resume(small(a.output_dir, {"rounds=3", "eval_rollouts=2"}))->finish();
  EXPECT_EQ(untimed_summary(slurp(a.output_dir + "/ended_round3-3/summary.json")), first);
  EXPECT_NE(slurp(a.output_dir + "/summary.json").find("\"rollouts\": 2, \"oracle\": true}"), std::string::npos);
  // a summary that does not name its evaluation (an earlier build's) is kept whenever it would be written anew
  std::string old_style = slurp(a.output_dir + "/summary.json");
  const size_t at = old_style.find("  \"evaluation\": ");
  ASSERT_NE(at, std::string::npos);
  old_style.erase(at, old_style.find('\n', at) + 1 - at);
  std::ofstream(a.output_dir + "/summary.json") << old_style;
  Session::resume(small(a.output_dir, {"rounds=3", "eval_rollouts=2"}))->finish();
  EXPECT_EQ(slurp(a.output_dir + "/ended_round3-4/summary.json"), old_style);
  // a setting of the learning is still refused
  expect_refused(small(a.output_dir, {"rounds=3", "task_overrides.eval_length=40", "hsbc.kappa=4"}),
                 "hsbc.kappa: 3 in the checkpoint, 4 now", "another kappa beside another evaluation");
}

// No round depends on how many follow it, so a resume may set the session's length anew (resume_rounds): a finished
// session taken further ends as one run with the longer count from the start, bit for bit (the files of its earlier
// end kept in ended_roundR/); one stopped early and given the rounds it has done is evaluated there, as a session
// of that length, and taken on from there to the rounds first planned ends as the session of those. Without
// resume_rounds another `rounds` is refused as before; fewer rounds than done are refused, and another setting
// beside a new length still is.
TEST(Checkpoint, ResumeRoundsSetsTheSessionsLength) {
  const SessionConfig a = small(tmpdir("len_a"), {"rounds=3", "eval_every=2"});
  {
    Session s(a);
    s.run();
  }
  const std::string summary3 = slurp(a.output_dir + "/summary.json"), ensemble3 = slurp(a.output_dir + "/ensemble.txt");
  spit(a.output_dir + "/evaluation.gif", "GIF of round 3");  // as hsbc_session and the learner write beside them
  spit(a.output_dir + "/learning_curve.png", "PNG of round 3");
  expect_refused(small(a.output_dir, {"rounds=5", "eval_every=2"}),
                 "rounds: 3 in the checkpoint, 5 now: resume_rounds=N sets a session's length anew",
                 "another rounds without resume_rounds");
  std::string note;
  {
    auto s = Session::resume(a, &note, 5);
    EXPECT_EQ(s->rounds_done(), 3);
    EXPECT_EQ(s->config().rounds, 5);
    EXPECT_NE(note.find("rounds: 3 -> 5 (it goes on to round 5)"), std::string::npos) << note;
    EXPECT_NE(note.find("moved to " + a.output_dir + "/ended_round3"), std::string::npos) << note;
    EXPECT_EQ(slurp(a.output_dir + "/ended_round3/summary.json"), summary3);
    EXPECT_EQ(slurp(a.output_dir + "/ended_round3/ensemble.txt"), ensemble3);
    EXPECT_EQ(slurp(a.output_dir + "/ended_round3/evaluation.gif"), "GIF of round 3");
    EXPECT_EQ(slurp(a.output_dir + "/ended_round3/learning_curve.png"), "PNG of round 3");
    EXPECT_FALSE(std::ifstream(a.output_dir + "/evaluation.gif").good());
    EXPECT_FALSE(std::ifstream(a.output_dir + "/summary.json").good()) << "a summary beside a running session";
    s->run();
  }
  const SessionConfig b = small(tmpdir("len_b"), {"rounds=5", "eval_every=2"});
  {
    Session s(b);
    s.run();
  }
  expect_same_session(a.output_dir, b.output_dir);  // evaluated after rounds 2 and 4 in both
  EXPECT_NE(slurp(a.output_dir + "/summary.json").find("\"rounds\": 5,"), std::string::npos);
  // its checkpoints hold the new length: resumed again, it is the session's own
  EXPECT_EQ(Session::resume(small(a.output_dir, {"rounds=5", "eval_every=2"}))->rounds_done(), 5);

  // planned for 5, stopped after 3, ended there: the session of 3 rounds above, evaluated where it is
  const SessionConfig c = small(tmpdir("len_c"), {"rounds=5", "eval_every=2"});
  {
    Session s(c);
    while (s.rounds_done() < 3) s.run_round();
  }
  {
    auto s = Session::resume(c, &note, 3);
    EXPECT_NE(note.find("rounds: 5 -> 3 (it ends here: the final evaluation follows)"), std::string::npos) << note;
    s->run();
  }
  EXPECT_EQ(untimed_summary(slurp(c.output_dir + "/summary.json")), untimed_summary(summary3));
  EXPECT_FALSE(std::ifstream(c.output_dir + "/ended_round3").good()) << "nothing to keep: it had not ended";

  expect_refused(c, "resume_rounds: 2, but the session has done 3 rounds: give 3 to end it where it is, or more to go on",
                 "fewer rounds than done", 2);
  expect_refused(small(c.output_dir, {"rounds=5", "eval_every=2", "seed=8"}), "seed: 7 in the checkpoint, 8 now",
                 "another seed beside another length", 8);
  {  // then on to the 5 it was planned for, its checkpoint's own rounds: the early end's files are kept
    auto s = Session::resume(c, &note);
    EXPECT_NE(note.find("ended_round3"), std::string::npos) << note;
    EXPECT_EQ(untimed_summary(slurp(c.output_dir + "/ended_round3/summary.json")), untimed_summary(summary3));
    s->run();
  }
  expect_same_session(c.output_dir, b.output_dir);
  {  // taken on to 6, then twice back to round 5 through the checkpoint before it (as docs/sessions.md tells): each
     // end's files keep the name of the end they describe, none over another
    Session::resume(c, &note, 6)->run();
    EXPECT_NE(note.find("ended_round5"), std::string::npos) << note;
    for (const std::string kept : {"ended_round6", "ended_round6-2"}) {
      spit(Session::checkpoint_path(c.output_dir), slurp(c.output_dir + "/checkpoint.prev.bin"));
      auto s = Session::resume(c, &note, 6);
      EXPECT_EQ(s->rounds_done(), 5);
      EXPECT_NE(note.find("moved to " + c.output_dir + "/" + kept), std::string::npos) << note;
      s->run();
    }
    EXPECT_TRUE(std::ifstream(c.output_dir + "/ended_round5/summary.json").good());
    EXPECT_EQ(slurp(c.output_dir + "/ended_round6/summary.json").substr(0, 200),
              slurp(c.output_dir + "/ended_round6-2/summary.json").substr(0, 200));
    // and ended at round 5 through the checkpoint before: the end after round 6 is kept, not overwritten
    spit(Session::checkpoint_path(c.output_dir), slurp(c.output_dir + "/checkpoint.prev.bin"));
    Session::resume(c, &note, 5)->run();
    EXPECT_NE(note.find("moved to " + c.output_dir + "/ended_round6-3"), std::string::npos) << note;
    EXPECT_NE(slurp(c.output_dir + "/summary.json").find("\"rounds\": 5,"), std::string::npos);
  }
}

TEST(Checkpoint, EveryTruncationIsRefused) {
  // a real checkpoint after one small round (every byte length below it decoded), then on disk at a stride
  const SessionConfig c = small(tmpdir("trunc"), {"rounds=2", "members=2", "buffer_size=3", "batch_size=3"});
  {
    Session s(c);
    s.run_round();
  }
  const std::string good = slurp(Session::checkpoint_path(c.output_dir));
  ASSERT_GT(good.size(), 1000u);
  EXPECT_EQ(decode_checkpoint(good.data(), good.size()).round, 1);
  size_t refused = 0;
  for (size_t n = 0; n < good.size(); ++n) {
    try {
      decode_checkpoint(good.data(), n);
    } catch (const CheckpointError& e) {
      ++refused;
      if (n >= 8) {
        EXPECT_EQ(std::string(e.what()).rfind("truncated: ", 0), 0u) << n << ": " << e.what();
      }
    }
  }
  EXPECT_EQ(refused, good.size());
  EXPECT_THROW(decode_checkpoint((good + "x").data(), good.size() + 1), CheckpointError);  // a byte too many
  const std::string path = Session::checkpoint_path(c.output_dir);
  for (size_t n = 0; n < good.size(); n += n < 64 ? 7 : good.size() / 23) {
    spit(path, good.substr(0, n));
    expect_refused(c, "truncated", "truncated to " + std::to_string(n) + " bytes");
  }
}

TEST(Checkpoint, RandomByteFlipsAreRefused) {
  const SessionConfig c = small(tmpdir("flip"), {"rounds=4"});
  {
    Session s(c);
    for (int r = 0; r < 3; ++r) s.run_round();
  }
  const std::string path = Session::checkpoint_path(c.output_dir), good = slurp(path);
  Rng rng(20261216);
  for (int i = 0; i < 200; ++i) {
    std::string bad = good;
    const size_t at = rng.below(bad.size());
    bad[at] = static_cast<char>(bad[at] ^ static_cast<char>(1 + rng.below(255)));
    EXPECT_THROW(decode_checkpoint(bad.data(), bad.size()), CheckpointError) << "byte " << at;
    if (i % 20 == 0) {
      spit(path, bad);
      expect_refused(c, "refused: ", "byte " + std::to_string(at) + " changed");
    }
  }
  spit(path, good);
  EXPECT_EQ(Session::resume(c)->rounds_done(), 3);
}

TEST(Checkpoint, RecordedAnswersAndReplayedRoundsRebuildTheSession) {
  // the dataset of a whole session: every query as asked, every answer
  const SessionConfig a = small(tmpdir("rec_a"), {"rounds=4"});
  Session sa(a);
  sa.run();
  DatasetContents ds;
  for (const auto& l : sa.learner().labels()) {
    PendingQuery q;
    q.query = l.query;
    ds.queries.push_back(q);
    ds.answers.push_back(l);
  }
  // resumed after round 2 (and from nothing), the rounds left take the recorded answers: nothing is asked
  for (int stop : {0, 2}) {
    const SessionConfig b = small(tmpdir("rec_b" + std::to_string(stop)), {"rounds=4"});
    {
      Session s(b);
      while (s.rounds_done() < stop) s.run_round();
    }
    auto s = stop ? Session::resume(b) : std::make_unique<Session>(b);
    RecordedAnswers rec(ds);
    EXPECT_EQ(rec.answered(), ds.answers.size());
    while (s->rounds_done() < b.rounds) {
      s->begin_round();
      while (!s->batch_complete()) EXPECT_TRUE(rec.give(*s, s->next_queries()).empty());
      s->end_round();
    }
    s->finish();
    EXPECT_TRUE(same_bits(params(*s), params(sa))) << stop;
  }
  // a recorded query that is not the one asked is an error
  DatasetContents wrong = ds;
  wrong.queries[0].query.first.start += 1;
  Session s(small(""));
  s.begin_round();
  RecordedAnswers rec(wrong);
  EXPECT_THROW(rec.give(s, s.next_queries()), std::runtime_error);
  // replay: the dataset's rounds, in order, rebuild the ensemble
  const auto rounds = recorded_rounds(ds);
  ASSERT_EQ(static_cast<int>(rounds.size()), a.rounds);
  Session r(small(""));
  for (const auto& kv : rounds) {
    for (size_t i = 1; i < kv.second.size(); ++i) EXPECT_LT(kv.second[i - 1].query.id, kv.second[i].query.id);
    r.replay_round(kv.second);
  }
  EXPECT_TRUE(same_bits(params(r), params(sa)));
}

TEST(Checkpoint, HsbcSessionResumesAndRefuses) {
  // the executable: stop_after, a fresh start over a session refused, a corrupted checkpoint refused, resume=true
  const std::string dir = tmpdir("exe"), cd = HSBC_TEST_CONFIG_DIR;
  const std::string args = " --config " + cd + "/session.yaml task=cartpole seed=7 rounds=4 threads=2 members=8 "
                           "max_rollouts_per_round=3 eval_oracle=false task_overrides.random_rounds=2 "
                           "task_overrides.train_length=60 task_overrides.eval_length=30 "
                           "task_overrides.train_mppi.samples=64 task_overrides.train_mppi.horizon=10 "
                           "task_overrides.eval_mppi.samples=64 task_overrides.eval_mppi.horizon=10 output_dir=" + dir;
  auto run = [&](const std::string& more, std::string* out) {
    FILE* p = popen((std::string(HSBC_SESSION_EXE) + args + " " + more + " 2>&1").c_str(), "r");
    char buf[512];
    out->clear();
    while (p && fgets(buf, sizeof buf, p)) *out += buf;
    const int st = p ? pclose(p) : -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  };
  std::string out;
  ASSERT_EQ(run("stop_after=2", &out), 0) << out;
  EXPECT_NE(out.find("stopped after round 2"), std::string::npos) << out;
  EXPECT_EQ(run("", &out), 1) << out;
  EXPECT_NE(out.find("already holds a session"), std::string::npos) << out;
  const std::string path = Session::checkpoint_path(dir), good = slurp(path);
  std::string bad = good;
  bad[bad.size() / 2] ^= 0x10;
  spit(path, bad);
  EXPECT_EQ(run("resume=true", &out), 1) << out;
  EXPECT_NE(out.find("corrupted: the checksum does not match"), std::string::npos) << out;
  EXPECT_EQ(slurp(path), bad);
  spit(path, good);
  ASSERT_EQ(run("resume=true", &out), 0) << out;
  EXPECT_NE(out.find("resumed from '" + path + "' after round 2"), std::string::npos) << out;
  // the same as the session run in one go
  std::vector<std::string> ov;
  std::istringstream is(args);
  for (std::string a; is >> a;)
    if (a.find('=') != std::string::npos) ov.push_back(a);
  ov.back() = "output_dir=" + tmpdir("exe_ref");
  const SessionConfig c = load_session(cd + "/session.yaml", ov, cd);
  Session(c).run();
  expect_same_session(c.output_dir, dir);

  // resume_rounds: only with resume=true, a round count; taken on to 5, counted and looped to 5
  EXPECT_EQ(run("resume_rounds=5", &out), 1) << out;
  EXPECT_NE(out.find("resume_rounds: sets a resumed session's length; give resume=true too"), std::string::npos) << out;
  EXPECT_EQ(run("resume=true resume_rounds=0", &out), 2) << out;
  EXPECT_NE(out.find("resume_rounds must be a round count >= 1, not '0'"), std::string::npos) << out;
  ASSERT_EQ(run("resume=true resume_rounds=5", &out), 0) << out;
  EXPECT_NE(out.find("rounds: 4 -> 5 (it goes on to round 5)"), std::string::npos) << out;
  EXPECT_NE(out.find("rounds=5 "), std::string::npos) << out;
  EXPECT_NE(out.find("round   5/5 "), std::string::npos) << out;
  EXPECT_EQ(out.find("round   4/"), std::string::npos) << "a done round run again: " << out;
  EXPECT_NE(slurp(dir + "/ended_round4/summary.json").find("\"rounds\": 4,"), std::string::npos) << "the earlier end's";
  EXPECT_NE(slurp(dir + "/summary.json").find("\"rounds\": 5,"), std::string::npos);
}

// The teacher node's state file is written this way: the whole new file or the old one, no temporary left, nothing
// else beside it; a directory that is not there is named.
TEST(Checkpoint, AFileWrittenAtomicallyReplacesTheOldOneWhole) {
  const std::string dir = tmpdir("atomic");
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/teacher.state";
  write_file_atomically(path, "first\n");
  EXPECT_EQ(slurp(path), "first\n");
  write_file_atomically(path, "second, longer\n");
  EXPECT_EQ(slurp(path), "second, longer\n");
  EXPECT_FALSE(std::ifstream(path + ".tmp").good());
  EXPECT_FALSE(std::ifstream(dir + "/teacher.state.prev.bin").good());
  try {
    write_file_atomically(dir + "/missing/teacher.state", "x");
    FAIL() << "no error for a missing directory";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/missing/teacher.state.tmp"), std::string::npos) << e.what();
  }
}

// What a resume may change: the evaluation's settings, which a checkpoint holds and reports, and the settings a
// checkpoint does not hold because they never change what is learnt (threads, output_dir, eval_clip); a ROS resume
// without a checkpoint compares the rest of its arguments.
TEST(Checkpoint, AResumeMayChangeTheEvaluationAndWhatCheckpointsDoNotHold) {
  for (const std::string k : {"threads", "output_dir", "eval_clip", "eval_rollouts", "eval_oracle", "task.eval_length",
                              "task.eval_mppi.samples"})
    EXPECT_TRUE(resume_may_change(k)) << k;
  for (const std::string k : {"seed", "rounds", "teacher", "gamma", "task.train_mppi.samples", "hsbc.max_steps", "eval_every"})
    EXPECT_FALSE(resume_may_change(k)) << k;
  const SessionConfig c = small(tmpdir("may_change"));
  const Session s(c);
  for (const auto& kv : checkpoint_settings(c, s.task()))
    EXPECT_EQ(resume_may_change(kv.first), is_evaluation_setting(kv.first))
        << kv.first << ": a setting the checkpoint holds may change on resume only if it is the evaluation's";
}
