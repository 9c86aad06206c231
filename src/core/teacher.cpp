#include "hsbc_alignment/core/teacher.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace hsbc {

namespace {
[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("teacher: " + what); }
bool is_labeller(const std::string& k) {
  return k == "oracle" || k == "stoc" || k == "stoc_mean" || k == "myopic";
}
double discounted(const Segment& s, double g) {
  double sum = 0, w = 1;
  for (int t = s.length() - 1; t >= 0; --t, w *= g) sum += w * s.true_reward[t];
  return sum;
}
}  // namespace

Teacher::Teacher(const std::string& spec, uint64_t seed) : spec_(spec), rng_(mix_seed(seed, 0x54454143)) {
  if (spec.empty()) bad("empty teacher specification");
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, '+')) {
    Stage st;
    const auto colon = item.find(':');
    st.kind = item.substr(0, colon);
    const bool has = colon != std::string::npos;
    if (has) {
      const std::string p = item.substr(colon + 1);
      char* end = nullptr;
      st.param = std::strtod(p.c_str(), &end);
      if (p.empty() || *end != '\0' || !std::isfinite(st.param)) bad("bad parameter '" + p + "' in '" + item + "'");
    }
    auto need = [&](double def) {
      if (!has) st.param = def;
    };
    if (st.kind == "oracle") {
      if (has) bad("oracle takes no parameter");
    } else if (st.kind == "stoc" || st.kind == "stoc_mean") {
      need(5.0);
      if (st.param <= 0) bad(st.kind + ":BETA needs BETA > 0");
    } else if (st.kind == "myopic") {
      need(0.98);
      if (st.param <= 0 || st.param > 1) bad("myopic:GAMMA needs GAMMA in (0, 1]");
    } else if (st.kind == "mistake") {
      need(0.2);
      if (st.param < 0 || st.param > 1) bad("mistake:EPS needs EPS in [0, 1]");
    } else if (st.kind == "flips") {
      if (!has || st.param < 0 || st.param != std::floor(st.param)) bad("flips:E needs a whole number E >= 0");
    } else if (st.kind == "equal" || st.kind == "skip") {
      need(0.1);
      if (st.param < 0) bad(st.kind + ":EPS needs EPS >= 0");
    } else if (st.kind == "equal_abs") {
      if (!has || st.param < 0) bad("equal_abs:DELTA needs DELTA >= 0");
    } else if (st.kind == "skip_abs") {
      if (!has) bad("skip_abs:THRESH needs a threshold");
    } else {
      bad("unknown stage '" + st.kind +
          "' (known: oracle, stoc, stoc_mean, myopic, mistake, flips, equal, skip, equal_abs, skip_abs)");
    }
    if (!stages_.empty() && is_labeller(st.kind)) bad("labeller '" + st.kind + "' must come first");
    if (stages_.empty() && !is_labeller(st.kind)) stages_.push_back(Stage{"oracle", 0});
    stages_.push_back(st);
  }
}

std::string Teacher::save_state() const {
  const Rng::State st = rng_.state();
  char b[320];
  std::snprintf(b, sizeof b, "teacher_state 1 %016llx %016llx %016llx %016llx %d %a %a %lld",
                static_cast<unsigned long long>(st.s[0]), static_cast<unsigned long long>(st.s[1]),
                static_cast<unsigned long long>(st.s[2]), static_cast<unsigned long long>(st.s[3]), st.has_spare ? 1 : 0,
                st.spare, seen_sum_, static_cast<long long>(seen_));
  return b;
}

void Teacher::restore_state(const std::string& line) {
  std::istringstream in(line);
  std::string tag, spare, sum;
  int version = 0, has_spare = -1;
  long long seen = -1;
  Rng::State st{};
  in >> tag >> version;
  if (tag != "teacher_state" || version != 1)
    throw std::invalid_argument("teacher state: expected 'teacher_state 1 ...', got '" + line.substr(0, 40) + "'");
  for (auto& w : st.s) {
    std::string hex;
    in >> hex;
    char* end = nullptr;
    w = std::strtoull(hex.c_str(), &end, 16);
    if (hex.empty() || hex.size() > 16 || *end != '\0') throw std::invalid_argument("teacher state: bad generator word '" + hex + "'");
  }
  in >> has_spare >> spare >> sum >> seen;
  auto number = [](const std::string& t, double& out) {
    char* end = nullptr;
    out = std::strtod(t.c_str(), &end);
    return !t.empty() && *end == '\0';
  };
  double spare_v = 0, sum_v = 0;
  std::string rest;
  if (!in || (has_spare != 0 && has_spare != 1) || !number(spare, spare_v) || !number(sum, sum_v) || !std::isfinite(sum_v) ||
      seen < 0 || (in >> rest))
    throw std::invalid_argument("teacher state: malformed line '" + line + "'");
  if ((st.s[0] | st.s[1] | st.s[2] | st.s[3]) == 0) throw std::invalid_argument("teacher state: an all-zero generator");
  st.has_spare = has_spare == 1;
  st.spare = spare_v;
  rng_.set_state(st);
  seen_sum_ = sum_v;
  seen_ = seen;
}

std::vector<Answer> Teacher::answer(const std::vector<Query>& batch) {
  std::vector<const Query*> p;
  for (const auto& q : batch) p.push_back(&q);
  return answer(p);
}

std::vector<Answer> Teacher::answer(const std::vector<const Query*>& batch) {
  const size_t n = batch.size();
  std::vector<Answer> out(n, Answer::kFirst);
  std::vector<double> r0(n), r1(n), g0(n), g1(n);  // mean rewards, returns
  for (size_t i = 0; i < n; ++i) {
    if (batch[i]->first.true_reward.size() != static_cast<size_t>(batch[i]->first.length()) ||
        batch[i]->second.true_reward.size() != static_cast<size_t>(batch[i]->second.length()))
      bad("query " + std::to_string(batch[i]->id) +
          " has no ground-truth rewards to answer from: its task has no task.true_reward (a synthetic teacher needs "
          "one; without it people answer)");
    r0[i] = batch[i]->first.mean_true_reward();
    r1[i] = batch[i]->second.mean_true_reward();
    g0[i] = std::accumulate(batch[i]->first.true_reward.begin(), batch[i]->first.true_reward.end(), 0.0);
    g1[i] = std::accumulate(batch[i]->second.true_reward.begin(), batch[i]->second.true_reward.end(), 0.0);
    seen_sum_ += g0[i] + g1[i];
    seen_ += 2;
  }
  const double gbar = seen_ > 0 ? seen_sum_ / static_cast<double>(seen_) : 0.0;
  auto flip = [](Answer& a) {
    if (a == Answer::kFirst)
      a = Answer::kSecond;
    else if (a == Answer::kSecond)
      a = Answer::kFirst;
  };
  for (const auto& st : stages_) {
    if (st.kind == "oracle") {
      for (size_t i = 0; i < n; ++i) out[i] = r0[i] >= r1[i] ? Answer::kFirst : Answer::kSecond;
    } else if (st.kind == "stoc" || st.kind == "stoc_mean") {
      const bool means = st.kind == "stoc_mean";
      for (size_t i = 0; i < n; ++i) {
        const double z = st.param * (means ? r0[i] - r1[i] : g0[i] - g1[i]);
        const double p = 1.0 / (1.0 + std::exp(-z));
        out[i] = rng_.bernoulli(p) ? Answer::kFirst : Answer::kSecond;
      }
    } else if (st.kind == "myopic") {
      for (size_t i = 0; i < n; ++i)
        out[i] = discounted(batch[i]->first, st.param) >= discounted(batch[i]->second, st.param) ? Answer::kFirst
                                                                                                 : Answer::kSecond;
    } else if (st.kind == "mistake") {
      for (size_t i = 0; i < n; ++i)
        if (rng_.bernoulli(st.param)) flip(out[i]);
    } else if (st.kind == "flips") {
      std::vector<size_t> idx;
      for (size_t i = 0; i < n; ++i)
        if (out[i] == Answer::kFirst || out[i] == Answer::kSecond) idx.push_back(i);
      const size_t e = std::min(idx.size(), static_cast<size_t>(st.param));
      for (size_t i = 0; i < e; ++i) std::swap(idx[i], idx[i + rng_.below(idx.size() - i)]);
      for (size_t i = 0; i < e; ++i) flip(out[idx[i]]);
    } else if (st.kind == "equal") {
      for (size_t i = 0; i < n; ++i)
        if (out[i] != Answer::kSkip && std::abs(g0[i] - g1[i]) < st.param * gbar) out[i] = Answer::kEqual;
    } else if (st.kind == "skip") {
      for (size_t i = 0; i < n; ++i)
        if (g0[i] <= st.param * gbar && g1[i] <= st.param * gbar) out[i] = Answer::kSkip;
    } else if (st.kind == "equal_abs") {
      for (size_t i = 0; i < n; ++i)
        if (out[i] != Answer::kSkip && std::abs(r0[i] - r1[i]) < st.param) out[i] = Answer::kEqual;
    } else if (st.kind == "skip_abs") {
      for (size_t i = 0; i < n; ++i)
        if (r0[i] < st.param && r1[i] < st.param) out[i] = Answer::kSkip;
    }
  }
  return out;
}

}  // namespace hsbc
