#include "hsbc_alignment/core/learner.hpp"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "hsbc_alignment/core/learner_math.hpp"

namespace hsbc {

namespace learner_math {

void pair_differences(const Eigen::Matrix<float, 1, Eigen::Dynamic>& out, int pairs, int L, std::vector<float>& diff) {
  diff.resize(pairs);
  const float inv = 1.f / static_cast<float>(L);
  for (int j = 0; j < pairs; ++j) {
    diff[j] = (out.segment(static_cast<Eigen::Index>(2 * j) * L, L).sum() -
               out.segment(static_cast<Eigen::Index>(2 * j + 1) * L, L).sum()) * inv;
  }
}

void indexed_differences(int pairs, int L, const int* idx, const float* r, std::vector<float>& diff) {
  diff.resize(pairs);
  for (int j = 0; j < pairs; ++j) {
    const int* a = idx + static_cast<std::ptrdiff_t>(2 * j) * L;
    const int* b = a + L;
    double s = 0;
    for (int t = 0; t < L; ++t) s += static_cast<double>(r[a[t]]) - r[b[t]];
    diff[j] = static_cast<float>(s / L);
  }
}

void check_segments(const LabeledQuery& l, int input_dim) {
  const auto& a = l.query.first.features;
  const auto& b = l.query.second.features;
  if (a.rows() != input_dim || b.rows() != input_dim)
    throw std::invalid_argument("query " + std::to_string(l.query.id) + ": segment feature dimension does not match the ensemble's " +
                                std::to_string(input_dim));
  if (a.cols() != b.cols() || a.cols() < 1)
    throw std::invalid_argument("query " + std::to_string(l.query.id) + ": segments must be non-empty and of equal length");
  if (!a.allFinite() || !b.allFinite())
    throw std::invalid_argument("query " + std::to_string(l.query.id) + ": a feature of the " +
                                (a.allFinite() ? "second" : "first") + " segment is not finite (NaN or infinite)");
}

}  // namespace learner_math

double PreferenceLearner::label_agreement() const {
  const RewardEnsemble& e = ensemble();
  MlpWorkspace ws;
  std::vector<float> r;
  int agree = 0, total = 0;
  for (const auto& l : labels_) {
    if (l.answer != Answer::kFirst && l.answer != Answer::kSecond) continue;
    const int L = l.query.first.length();
    r.resize(L);
    e.forward_mean(l.query.first.features, ws, r.data());
    double r0 = 0;
    for (float v : r) r0 += v;
    e.forward_mean(l.query.second.features, ws, r.data());
    double r1 = 0;
    for (float v : r) r1 += v;
    const bool first = r0 > r1;
    agree += (first == (l.answer == Answer::kFirst)) ? 1 : 0;
    ++total;
  }
  return total ? static_cast<double>(agree) / total : 1.0;
}

void PreferenceLearner::store_batch(const std::vector<LabeledQuery>& batch, int input_dim) {
  for (const auto& l : batch) {
    if (l.answer == Answer::kSkip) throw std::invalid_argument("batch: SKIP answers never enter a batch");
    learner_math::check_segments(l, input_dim);
  }
  for (const auto& l : batch) {
    labels_.push_back(l);
    labels_.back().batch = batches_;
  }
  ++batches_;
}

void PreferenceLearner::load_state(const std::string& bytes) {
  if (!bytes.empty())
    throw std::runtime_error("learner '" + method() + "': keeps no state between rounds, yet the checkpoint holds " +
                             std::to_string(bytes.size()) + " bytes of it");
}

// ---------------------------------------------------------------- settings by name

namespace {

// The shortest text that reads back as the same double.
std::string exact(double v) {
  char buf[40];
  for (int p = 1; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) return buf;
  }
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string trimmed(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

}  // namespace

LearnerParams& LearnerParams::add(const std::string& key, double& v, const std::string& doc) {
  double* p = &v;
  const std::string name = section_ + "." + key;
  slots_.push_back({{key, "number", doc},
                    [p, name](const std::string& text) {
                      const std::string t = trimmed(text);
                      char* end = nullptr;
                      errno = 0;
                      const double x = t.empty() ? 0.0 : std::strtod(t.c_str(), &end);
                      if (t.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(x))
                        throw std::invalid_argument(name + ": must be a finite number (got '" + text + "')");
                      *p = x;
                    },
                    [p] { return exact(*p); }});
  return *this;
}

LearnerParams& LearnerParams::add(const std::string& key, int& v, const std::string& doc) {
  int* p = &v;
  const std::string name = section_ + "." + key;
  slots_.push_back({{key, "integer", doc},
                    [p, name](const std::string& text) {
                      const std::string t = trimmed(text);
                      char* end = nullptr;
                      errno = 0;
                      const long x = t.empty() ? 0 : std::strtol(t.c_str(), &end, 10);
                      if (t.empty() || *end != '\0' || errno == ERANGE || x < INT_MIN || x > INT_MAX)
                        throw std::invalid_argument(name + ": must be an integer (got '" + text + "')");
                      *p = static_cast<int>(x);
                    },
                    [p] { return std::to_string(*p); }});
  return *this;
}

LearnerParams& LearnerParams::add(const std::string& key, bool& v, const std::string& doc) {
  bool* p = &v;
  const std::string name = section_ + "." + key;
  slots_.push_back({{key, "true/false", doc},
                    [p, name](const std::string& text) {
                      std::string t = trimmed(text);
                      std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
                      if (t == "true" || t == "yes" || t == "on" || t == "1") *p = true;
                      else if (t == "false" || t == "no" || t == "off" || t == "0") *p = false;
                      else throw std::invalid_argument(name + ": must be true or false (got '" + text + "')");
                    },
                    [p] { return std::string(*p ? "true" : "false"); }});
  return *this;
}

LearnerParams& LearnerParams::add(const std::string& key, std::string& v, const std::string& doc) {
  std::string* p = &v;
  slots_.push_back({{key, "text", doc}, [p](const std::string& text) { *p = trimmed(text); }, [p] { return *p; }});
  return *this;
}

LearnerParams& LearnerParams::retired(const std::string& key, const std::string& instead) {
  retired_[key] = instead;
  return *this;
}

const LearnerParams::Slot* LearnerParams::find(const std::string& key) const {
  for (const auto& s : slots_)
    if (s.field.key == key) return &s;
  return nullptr;
}

void LearnerParams::set(const std::string& key, const std::string& text) {
  const auto r = retired_.find(key);
  if (r != retired_.end()) throw std::invalid_argument(section_ + "." + key + ": retired; " + r->second);
  const Slot* s = find(key);
  if (!s) {
    std::string keys;
    for (const auto& sl : slots_) keys += (keys.empty() ? "" : ", ") + sl.field.key;
    throw std::invalid_argument(section_ + "." + key + ": unknown key (" + section_ + " takes " + keys + ")");
  }
  s->set(text);
}

std::vector<std::pair<std::string, std::string>> LearnerParams::values() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& s : slots_) out.emplace_back(section_ + "." + s.field.key, s.get());
  return out;
}

std::vector<LearnerParams::Field> LearnerParams::fields() const {
  std::vector<Field> out;
  for (const auto& s : slots_) out.push_back(s.field);
  return out;
}

// ---------------------------------------------------------------- the registry

namespace {
std::map<std::string, LearnerRegistration>& registry() {
  static std::map<std::string, LearnerRegistration> r;
  return r;
}
}  // namespace

bool register_learner(LearnerRegistration r) {
  if (r.name.empty() || !r.defaults) throw std::logic_error("register_learner: a learner needs a name and its defaults");
  const std::string name = r.name;
  if (!registry().emplace(name, std::move(r)).second)
    throw std::logic_error("register_learner: '" + name + "' is registered twice");
  return true;
}

const LearnerRegistration* find_learner(const std::string& name) {
  const auto it = registry().find(name);
  return it == registry().end() ? nullptr : &it->second;
}

std::vector<std::string> learner_names() {
  std::vector<std::string> out;
  for (const auto& kv : registry()) out.push_back(kv.first);
  return out;
}

std::string learner_list() {
  std::string names;
  for (const auto& n : learner_names()) names += (names.empty() ? "" : ", ") + n;
  return names;
}

std::unique_ptr<LearnerSettings> learner_settings(const std::string& method,
                                                  const std::map<std::string, std::string>& params) {
  const LearnerRegistration* r = find_learner(method);
  if (!r) throw std::invalid_argument("method: unknown method '" + method + "' (registered: " + learner_list() + ")");
  auto s = r->defaults();
  LearnerParams p(method);
  s->bind(p);
  for (const auto& kv : params) p.set(kv.first, kv.second);
  return s;
}

std::vector<std::pair<std::string, std::string>> learner_param_values(const std::string& method,
                                                                      const std::map<std::string, std::string>& params) {
  auto s = learner_settings(method, params);
  LearnerParams p(method);
  s->bind(p);
  return p.values();
}

std::string describe_learners() {
  std::ostringstream os;
  for (const auto& name : learner_names()) {
    const LearnerRegistration& r = *find_learner(name);
    auto s = r.defaults();
    LearnerParams p(name);
    s->bind(p);
    os << name << ": " << r.description << "\n";
    const auto values = p.values();
    const auto fields = p.fields();
    for (size_t i = 0; i < fields.size(); ++i) {
      os << "  " << values[i].first << " = " << values[i].second << "  (" << fields[i].type << ")";
      if (!fields[i].doc.empty()) os << "  " << fields[i].doc;
      os << "\n";
    }
  }
  return os.str();
}

}  // namespace hsbc
