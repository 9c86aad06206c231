// Bad input, fuzzed: the readers of a preference dataset, a task file and its MJCF are fed real files mutated by a
// seeded loop (bytes flipped, replaced or inserted, lines cut, duplicated or dropped, values replaced by NaN, huge,
// negative or wrongly typed ones). Each mutant must either load or be refused with a std::exception and its
// message; nothing crashes (the sanitizer build, scripts/sanitize_tests.sh, also checks memory and undefined
// behaviour on every mutant). The checkpoint reader is fuzzed in test_checkpoint.cpp (test_core_planning: it needs
// sessions); here only its empty-field case, so that the sanitized unit suite in CI reads one.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/checkpoint.hpp"
#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/task.hpp"

using namespace hsbc;

namespace {
const std::string kConfig = HSBC_TEST_CONFIG_DIR;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
std::string tmp(const std::string& name) { return ::testing::TempDir() + "hsbc_fuzz_" + std::to_string(::getpid()) + name; }

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}
std::string joined(const std::vector<std::string>& ls) {
  std::string s;
  for (const auto& l : ls) s += l + "\n";
  return s;
}

// One seeded mutation of a text file.
std::string mutate(const std::string& src, Rng& rng) {
  static const char* kValues[] = {"nan", "-nan", "inf", "-1", "0", "1e309", "-1e309", "99999999999999999999", "[",
                                  "{", "]", "\"", ":", "x", "", "  ", "\t", "1.5", "-0", "true", "[1, 2]", "{a: 1}"};
  std::string s = src;
  const int edits = 1 + static_cast<int>(rng.below(3));
  for (int e = 0; e < edits && !s.empty(); ++e) {
    const size_t at = rng.below(s.size());
    switch (rng.below(8)) {
      case 0: s[at] = static_cast<char>(s[at] ^ (1 << rng.below(8))); break;            // a bit flipped
      case 1: s[at] = static_cast<char>(rng.below(256)); break;                          // a byte replaced
      case 2: s.insert(at, 1, static_cast<char>(rng.below(256))); break;                 // a byte inserted
      case 3: s.resize(at); break;                                                        // truncated
      case 4: {                                                                           // a number replaced
        size_t b = at;
        while (b < s.size() && !(std::isdigit(static_cast<unsigned char>(s[b])))) ++b;
        size_t end = b;
        while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '.' || s[end] == 'e' ||
                                  s[end] == '-'))
          ++end;
        if (b < s.size()) s.replace(b, end - b, kValues[rng.below(sizeof kValues / sizeof *kValues)]);
        break;
      }
      default: {                                                                          // lines dropped / doubled / swapped
        auto ls = lines_of(s);
        if (ls.empty()) break;
        const size_t i = rng.below(ls.size()), j = rng.below(ls.size());
        const int op = static_cast<int>(rng.below(3));
        if (op == 0) ls.erase(ls.begin() + static_cast<std::ptrdiff_t>(i));
        else if (op == 1) ls.insert(ls.begin() + static_cast<std::ptrdiff_t>(i), ls[j]);
        else std::swap(ls[i], ls[j]);
        s = joined(ls);
      }
    }
  }
  return s;
}

struct Tally {
  int loaded = 0, refused = 0;
  std::set<std::string> sample;  // a few of the messages, for the log
  void refuse(const std::string& why) {
    ++refused;
    if (sample.size() < 4) sample.insert(why.substr(0, 120));
  }
};
// Runs f on each of n mutants of src written to path; every outcome must be a load or a std::exception.
template <class F>
Tally fuzz(const std::string& src, const std::string& path, int n, uint64_t seed, F&& f) {
  Rng rng(seed);
  Tally t;
  for (int i = 0; i < n; ++i) {
    const std::string m = mutate(src, rng);
    std::ofstream(path, std::ios::binary) << m;
    try {
      f(path);
      ++t.loaded;
    } catch (const std::exception& e) {
      EXPECT_GT(std::string(e.what()).size(), 5u) << "a refusal says why (mutant " << i << ")";
      t.refuse(e.what());
    } catch (...) {
      ADD_FAILURE() << "mutant " << i << ": something other than a std::exception was thrown";
    }
  }
  std::remove(path.c_str());
  std::printf("[   info   ] %d mutants: %d loaded, %d refused; e.g. %s\n", n, t.loaded, t.refused,
              t.sample.empty() ? "-" : t.sample.begin()->c_str());
  return t;
}

Segment segment(Rng& rng, int L, int d) {
  Segment s;
  s.features.resize(d, L);
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < d; ++i) s.features(i, t) = static_cast<float>(rng.normal());
  for (int t = 0; t < L; ++t) s.true_reward.push_back(rng.uniform());
  s.qpos.resize(2, L);
  s.qvel.resize(2, L);
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < 2; ++i) s.qpos(i, t) = rng.normal(), s.qvel(i, t) = rng.normal();
  s.traj_seed = rng();
  s.start = 3;
  return s;
}
}  // namespace

TEST(Fuzz, DatasetReaderLoadsOrRefusesEveryMutant) {
  const std::string path = tmp("_dataset.log");
  std::remove(path.c_str());
  {
    PreferenceStore store(path);
    Rng rng(5);
    std::vector<Query> qs;
    for (int i = 0; i < 4; ++i) {
      Query q;
      q.id = i, q.round = 1, q.disagreement = 0.5;
      q.first = segment(rng, 4, 3), q.second = segment(rng, 4, 3);
      qs.push_back(q);
    }
    ASSERT_TRUE(store.submit(qs, 1, 0.0, 0.0).ok);
    ASSERT_TRUE(store.answer(0, Answer::kFirst, "alice", 1.0).ok);
    ASSERT_TRUE(store.answer(2, Answer::kEqual, "bob", 2.0).ok);
  }
  const std::string good = slurp(path);
  ASSERT_EQ(read_dataset(path).answers.size(), 2u);
  const Tally t = fuzz(good, tmp("_mutant.log"), 1500, 11, [](const std::string& p) {
    const DatasetContents c = read_dataset(p);
    for (const auto& a : c.answers) (void)a.query.first.features.sum();  // what was read is usable
  });
  EXPECT_GT(t.refused, 100) << "the mutations should break most files";
  EXPECT_GT(t.loaded, 10) << "a torn or harmless edit still loads";
  // the store itself: reopening a mutant either works or is refused, never half-opened
  const Tally s = fuzz(good, tmp("_store.log"), 300, 12, [](const std::string& p) { PreferenceStore st(p); });
  EXPECT_GT(s.refused + s.loaded, 0);
  std::remove(path.c_str());
}

TEST(Fuzz, TaskFileReaderLoadsOrRefusesEveryMutant) {
  std::string good = slurp(kConfig + "/tasks/cartpole.yaml");
  const std::string rel = "model_file: ../../models/cartpole.xml";
  ASSERT_NE(good.find(rel), std::string::npos);
  good.replace(good.find(rel), rel.size(), "model_file: " + kConfig + "/../models/cartpole.xml");
  ASSERT_NO_THROW(Task(load_task_file([&] {
    std::ofstream(tmp("_good.yaml")) << good;
    return tmp("_good.yaml");
  }())));
  const Tally t = fuzz(good, tmp("_task.yaml"), 600, 21, [](const std::string& p) {
    Task task(load_task_file(p));
    auto d = task.make_data();
    Rng rng(1);
    task.reset(d.get(), rng);  // a task that loads can start an episode
  });
  EXPECT_GT(t.refused, 100);
  std::remove(tmp("_good.yaml").c_str());
}

TEST(Fuzz, MjcfReaderLoadsOrRefusesEveryMutant) {
  const std::string model = slurp(kConfig + "/../models/cartpole.xml");
  ASSERT_FALSE(model.empty());
  const std::string xml = tmp("_model.xml");
  TaskSpec spec = load_task_file(kConfig + "/tasks/cartpole.yaml");
  spec.model_file = xml;
  const Tally t = fuzz(model, xml, 300, 31, [&](const std::string&) {
    Task task(spec);
    auto d = task.make_data();
    Rng rng(1);
    task.reset(d.get(), rng);
  });
  EXPECT_GT(t.refused, 50);
}

TEST(Fuzz, CheckpointWithEmptyFieldsRoundTripsExactly) {
  // no parameters, labels, buffer or records, an empty learner state: every vector and matrix of length 0 (an empty
  // vector's data() may be null, which memcpy must not be given, even for 0 bytes: UBSan reports it)
  SessionCheckpoint c;
  c.build = checkpoint_build();
  c.settings = {{"seed", "1"}};
  const std::string bytes = encode_checkpoint(c);
  const SessionCheckpoint back = decode_checkpoint(bytes.data(), bytes.size());
  EXPECT_TRUE(back.params.empty());
  EXPECT_TRUE(back.labels.empty());
  EXPECT_EQ(back.settings, c.settings);
  EXPECT_TRUE(encode_checkpoint(back) == bytes);
  for (size_t n : {size_t{0}, size_t{8}, bytes.size() - 1})
    EXPECT_THROW(decode_checkpoint(bytes.data(), n), CheckpointError) << n << " bytes";
}
