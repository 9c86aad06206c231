#include "hsbc_alignment/core/preference_store.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace hsbc {

namespace {
const char* kHeader = "hsbc_preferences 1";

std::string escape(const std::string& s) {
  std::string o;
  for (unsigned char c : s) {
    if (c <= 0x20 || c == '%' || c >= 0x7f) {
      char b[4];
      std::snprintf(b, sizeof b, "%%%02X", c);
      o += b;
    } else {
      o += static_cast<char>(c);
    }
  }
  return o.empty() ? "%00" : o;
}
std::string unescape(const std::string& s) {
  std::string o;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() + 1 && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
        i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      const int v = std::stoi(s.substr(i + 1, 2), nullptr, 16);
      if (v != 0) o += static_cast<char>(v);
      i += 2;
    } else {
      o += s[i];
    }
  }
  return o;
}

void put_segment(std::ostringstream& os, const Segment& s) {
  const int L = s.length(), d = static_cast<int>(s.features.rows());
  const int nq = static_cast<int>(s.qpos.rows()), nv = static_cast<int>(s.qvel.rows());
  os << ' ' << s.traj_seed << ' ' << s.start << ' ' << L << ' ' << d << ' ' << nq << ' ' << nv;
  char b[40];
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < d; ++i) {
      std::snprintf(b, sizeof b, " %.9g", static_cast<double>(s.features(i, t)));
      os << b;
    }
  auto put_d = [&](double v) {
    std::snprintf(b, sizeof b, " %.17g", v);
    os << b;
  };
  if (s.true_reward.empty()) {  // no ground truth: "nan" each
    for (int t = 0; t < L; ++t) os << " nan";
  } else {
    for (int t = 0; t < L; ++t) put_d(t < static_cast<int>(s.true_reward.size()) ? s.true_reward[t] : 0.0);
  }
  for (int t = 0; t < s.qpos.cols(); ++t)
    for (int i = 0; i < nq; ++i) put_d(s.qpos(i, t));
  for (int t = 0; t < s.qvel.cols(); ++t)
    for (int i = 0; i < nv; ++i) put_d(s.qvel(i, t));
}

bool get_segment(std::istringstream& is, Segment& s) {
  int L, d, nq, nv;
  if (!(is >> s.traj_seed >> s.start >> L >> d >> nq >> nv) || L < 1 || d < 1 || nq < 0 || nv < 0) return false;
  s.features.resize(d, L);
  for (int t = 0; t < L; ++t)
    for (int i = 0; i < d; ++i) {
      double v;
      if (!(is >> v) || !std::isfinite(static_cast<float>(v))) return false;  // a feature must be a finite float
      s.features(i, t) = static_cast<float>(v);
    }
  s.true_reward.resize(L);
  int missing = 0;  // "nan": the task had no ground truth
  for (auto& v : s.true_reward) {
    std::string tok;
    if (!(is >> tok)) return false;
    if (tok == "nan") {
      v = std::numeric_limits<double>::quiet_NaN();
      ++missing;
      continue;
    }
    char* end = nullptr;
    v = std::strtod(tok.c_str(), &end);
    if (end != tok.c_str() + tok.size()) return false;
  }
  if (missing == L) s.true_reward.clear();
  s.qpos.resize(nq, nq ? L : 0);
  s.qvel.resize(nv, nv ? L : 0);
  for (int t = 0; t < s.qpos.cols(); ++t)
    for (int i = 0; i < nq; ++i)
      if (!(is >> s.qpos(i, t))) return false;
  for (int t = 0; t < s.qvel.cols(); ++t)
    for (int i = 0; i < nv; ++i)
      if (!(is >> s.qvel(i, t))) return false;
  return true;
}
}  // namespace

bool parse_answer(const std::string& s, Answer& out) {
  std::string u;
  for (char c : s) u += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (u == "FIRST") out = Answer::kFirst;
  else if (u == "SECOND") out = Answer::kSecond;
  else if (u == "EQUAL") out = Answer::kEqual;
  else if (u == "SKIP") out = Answer::kSkip;
  else return false;
  return true;
}

std::string format_query_record(const PendingQuery& q) {
  std::ostringstream os;
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", q.query.disagreement);
  os << "Q " << q.query.id << ' ' << q.query.round << ' ' << q.group << ' ' << b;
  put_segment(os, q.query.first);
  put_segment(os, q.query.second);
  return os.str();
}

std::string format_answer_record(int64_t id, Answer a, const std::string& answerer, double t) {
  char b[40];
  std::snprintf(b, sizeof b, "%.6f", t);
  return "A " + std::to_string(id) + ' ' + answer_name(a) + ' ' + escape(answerer) + ' ' + b;
}

DatasetContents read_dataset(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("dataset: cannot open '" + path + "'");
  DatasetContents c;
  std::map<int64_t, size_t> by_id;
  std::string line;
  int lineno = 0;
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  // a line without its newline at the end of the file is a torn write
  in.clear();
  for (size_t k = 0; k < lines.size(); ++k) {
    lineno = static_cast<int>(k) + 1;
    const std::string& l = lines[k];
    const bool last = k + 1 == lines.size();
    auto malformed = [&](const std::string& what) {
      if (last) {
        ++c.dropped_lines;
        return;
      }
      throw std::runtime_error("dataset '" + path + "' line " + std::to_string(lineno) + ": " + what);
    };
    if (k == 0) {
      if (l != kHeader) throw std::runtime_error("dataset '" + path + "': not a preference dataset (no '" + kHeader + "' header)");
      continue;
    }
    if (l.empty()) continue;
    std::istringstream is(l);
    std::string tag;
    is >> tag;
    if (tag == "Q") {
      PendingQuery q;
      if (!(is >> q.query.id >> q.query.round >> q.group >> q.query.disagreement) || !get_segment(is, q.query.first) ||
          !get_segment(is, q.query.second)) {
        malformed("malformed query record");
        continue;
      }
      std::string rest;
      if (is >> rest) {
        malformed("trailing data in query record");
        continue;
      }
      by_id[q.query.id] = c.queries.size();
      c.queries.push_back(std::move(q));
    } else if (tag == "A") {
      int64_t id;
      std::string a, who;
      double t;
      Answer ans;
      if (!(is >> id >> a >> who >> t) || !parse_answer(a, ans)) {
        malformed("malformed answer record");
        continue;
      }
      auto it = by_id.find(id);
      if (it == by_id.end()) {
        malformed("answer to query " + std::to_string(id) + ", which the file never asked");
        continue;
      }
      LabeledQuery lq;
      lq.query = c.queries[it->second].query;
      lq.answer = ans;
      lq.answerer = unescape(who);
      c.answers.push_back(std::move(lq));
    } else if (tag == "X") {
      int64_t id;
      if (!(is >> id)) {
        malformed("malformed expiry record");
        continue;
      }
      c.expired.push_back(id);
    } else {
      malformed("unknown record '" + tag + "'");
    }
  }
  return c;
}

PreferenceStore::PreferenceStore(const std::string& path, bool sync) : path_(path), sync_(sync) {
  for (size_t slash = path.find('/', 1); slash != std::string::npos; slash = path.find('/', slash + 1)) {
    const std::string dir = path.substr(0, slash);  // the session directory may not exist yet
    if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST)
      throw std::runtime_error("dataset: cannot create directory '" + dir + "': " + std::strerror(errno));
  }
  bool fresh = true;
  {
    std::ifstream probe(path);
    fresh = !probe || probe.peek() == std::ifstream::traits_type::eof();
  }
  if (!fresh) {
    const DatasetContents c = read_dataset(path);
    for (const auto& q : c.queries) {
      pending_[q.query.id] = q;
      expired_.erase(q.query.id);
    }
    for (const auto& a : c.answers) {
      answered_[a.query.id] = StoredAnswer{a.answer, a.answerer};
      pending_.erase(a.query.id);
    }
    for (int64_t id : c.expired)
      if (pending_.erase(id)) expired_[id] = 1;
    for (auto& kv : pending_) kv.second.expires = 0;  // deadlines of an earlier run mean nothing now
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("dataset: cannot open '" + path + "' for appending: " + std::strerror(errno));
  if (fresh) {
    append(kHeader);
  } else {  // a record torn by a crash (never acknowledged: no newline) is cut off, so the log stays well formed
    std::ifstream probe(path, std::ios::binary);
    const std::string all((std::istreambuf_iterator<char>(probe)), std::istreambuf_iterator<char>());
    const size_t keep = all.rfind('\n') + 1;  // npos + 1 == 0
    if (keep < all.size() && ::ftruncate(fd_, static_cast<off_t>(keep)) != 0)
      throw std::runtime_error("dataset '" + path_ + "': cannot cut a torn last record: " + std::strerror(errno));
  }
}

PreferenceStore::~PreferenceStore() {
  if (fd_ >= 0) ::close(fd_);
}

void PreferenceStore::append(const std::string& line) {
  const std::string l = line + '\n';
  size_t off = 0;
  while (off < l.size()) {
    const ssize_t n = ::write(fd_, l.data() + off, l.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("dataset '" + path_ + "': write failed: " + std::strerror(errno));
    }
    off += static_cast<size_t>(n);
  }
  if (sync_ && ::fdatasync(fd_) != 0)
    throw std::runtime_error("dataset '" + path_ + "': fdatasync failed: " + std::strerror(errno));
}

PreferenceStore::Result PreferenceStore::submit(const std::vector<Query>& queries, int64_t group, double now, double ttl) {
  Result r;
  std::map<int64_t, int> seen;
  auto same_segment = [](const Segment& a, const Segment& b) {
    return a.traj_seed == b.traj_seed && a.start == b.start && a.features.rows() == b.features.rows() &&
           a.features.cols() == b.features.cols() && (a.features.array() == b.features.array()).all() &&
           a.true_reward == b.true_reward;
  };
  auto same_pair = [&](const Query& a, const Query& b) {
    return same_segment(a.first, b.first) && same_segment(a.second, b.second);
  };
  std::vector<const Query*> fresh;
  for (const auto& q : queries) {
    const std::string who = "query " + std::to_string(q.id);
    if (q.id < 0) return {false, who + ": ids must be >= 0"};
    auto p = pending_.find(q.id);
    if (p != pending_.end() && !seen.count(q.id) && same_pair(p->second.query, q)) {  // a repeated submission
      seen[q.id] = 1;
      continue;
    }
    if (pending_.count(q.id) || answered_.count(q.id) || seen.count(q.id))
      return {false, who + ": id already " + (answered_.count(q.id) ? "answered" : "pending")};
    seen[q.id] = 1;
    if (q.first.length() < 1 || q.second.length() < 1) return {false, who + ": empty segment"};
    if (q.first.features.rows() != q.second.features.rows() || q.first.length() != q.second.length())
      return {false, who + ": the two segments differ in shape"};
    if (!q.first.features.allFinite() || !q.second.features.allFinite())
      return {false, who + ": a feature of the " + (q.first.features.allFinite() ? "second" : "first") +
                         " segment is not finite (NaN or infinite)"};
    if (!(ttl >= 0) || !std::isfinite(ttl)) return {false, "ttl must be >= 0 (0: never expires)"};
    fresh.push_back(&q);
  }
  for (const Query* qp : fresh) {
    const Query& q = *qp;
    PendingQuery p;
    p.query = q;
    p.group = group;
    p.posted = now;
    p.expires = ttl > 0 ? now + ttl : 0;
    append(format_query_record(p));
    expired_.erase(q.id);
    pending_[q.id] = std::move(p);
  }
  return {true, "submitted " + std::to_string(fresh.size()) + " queries" +
                    (fresh.size() < queries.size() ? " (" + std::to_string(queries.size() - fresh.size()) + " already pending)" : "")};
}

PreferenceStore::Result PreferenceStore::answer(int64_t id, Answer a, const std::string& answerer, double now) {
  const std::string who = "query " + std::to_string(id);
  if (const auto it = answered_.find(id); it != answered_.end())
    return {false, who + (it->second.answer == Answer::kSkip ? " was skipped (by " + it->second.answerer +
                                                                   "): another query was asked in its place"
                                                             : " is already answered (by " + it->second.answerer + ")")};
  if (expired_.count(id)) return {false, who + " expired before it was answered"};
  if (!pending_.count(id)) return {false, who + " is unknown"};
  if (answerer.empty()) return {false, "answerer must not be empty"};
  if (a != Answer::kFirst && a != Answer::kSecond && a != Answer::kEqual && a != Answer::kSkip)
    return {false, "invalid answer value"};
  append(format_answer_record(id, a, answerer, now));  // on disk before it is acknowledged
  pending_.erase(id);
  answered_[id] = StoredAnswer{a, answerer};
  return {true, who + ": " + answer_name(a) + " recorded"};
}

std::vector<int64_t> PreferenceStore::expire(double now) {
  std::vector<int64_t> out;
  for (auto it = pending_.begin(); it != pending_.end();) {
    if (it->second.expires > 0 && it->second.expires <= now) {
      char b[40];
      std::snprintf(b, sizeof b, "%.6f", now);
      append("X " + std::to_string(it->first) + ' ' + b);
      expired_[it->first] = 1;
      out.push_back(it->first);
      it = pending_.erase(it);
    } else {
      ++it;
    }
  }
  return out;
}

std::vector<const PendingQuery*> PreferenceStore::pending() const {
  std::vector<const PendingQuery*> out;
  for (const auto& kv : pending_) out.push_back(&kv.second);
  return out;
}

const PreferenceStore::StoredAnswer* PreferenceStore::find_answer(int64_t id) const {
  auto it = answered_.find(id);
  return it == answered_.end() ? nullptr : &it->second;
}

const PendingQuery* PreferenceStore::find_pending(int64_t id) const {
  auto it = pending_.find(id);
  return it == pending_.end() ? nullptr : &it->second;
}

}  // namespace hsbc
