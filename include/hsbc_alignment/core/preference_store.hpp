#pragma once
// The preference dataset and the pending-query book of a session, ROS-free.
//
// The dataset is an append-only text log (one record per line, so a crash loses at most a partial last line,
// which loading ignores):
//   hsbc_preferences 1                                  header
//   Q <id> <round> <group> <disagreement> <seg> <seg>  a query as asked (segments in full: replayable)
//   A <id> <FIRST|SECOND|EQUAL|SKIP> <answerer> <time>  an accepted answer (answerer %-escaped)
//   X <id> <time>                                      a query that expired unanswered (it may be asked again)
// seg = <traj_seed> <start> <L> <d> <nq> <nv>, then d*L features, L true rewards, nq*L qpos, nv*L qvel
// (column by column; floats %.9g and doubles %.17g, so values round-trip exactly).
// Every record is written with one write() before the call returns (flushed to the OS, so it survives the process
// being killed); with sync = true it is also fdatasync'ed (survives a power cut, much slower).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

/// Parses FIRST / SECOND / EQUAL / SKIP (case-insensitive); returns false for anything else.
bool parse_answer(const std::string& s, Answer& out);

struct PendingQuery {
  Query query;
  int64_t group = 0;       // queries submitted together (a teacher answers a group as one batch)
  double posted = 0;       // seconds, the caller's clock
  double expires = 0;      // 0: never
};

/// What a dataset file holds, in file order.
struct DatasetContents {
  std::vector<PendingQuery> queries;            // every Q record
  std::vector<LabeledQuery> answers;            // every A record, with its query (batch = -1)
  std::vector<int64_t> expired;                 // every X record
  int dropped_lines = 0;                        // malformed lines skipped (a torn last line after a crash)
};
/// Reads a dataset file; throws std::runtime_error naming the file and line for a record that cannot be parsed
/// anywhere but the last line.
DatasetContents read_dataset(const std::string& path);

class PreferenceStore {
 public:
  struct Result {
    bool ok = false;
    std::string message;
  };
  struct StoredAnswer {
    Answer answer = Answer::kFirst;
    std::string answerer;
  };
  /// Opens (creating, or appending to) the dataset at path; queries already in it that were neither answered nor
  /// expired become pending again. Throws std::runtime_error naming the path when it cannot be opened.
  explicit PreferenceStore(const std::string& path, bool sync = false);
  ~PreferenceStore();
  PreferenceStore(const PreferenceStore&) = delete;
  PreferenceStore& operator=(const PreferenceStore&) = delete;

  /// Adds queries to the pending book (and the dataset). Refused as a whole, with a message, when an id is already
  /// answered or pending with another pair, a segment is empty or the two segments differ in shape. A query
  /// submitted again while pending (a learner that crashed mid-call) is accepted and not recorded twice.
  Result submit(const std::vector<Query>& queries, int64_t group, double now, double ttl);
  /// Takes one answer. Refused, changing nothing, for an unknown id, an id already answered or expired, or an
  /// empty answerer. On success the record is on disk when this returns.
  Result answer(int64_t id, Answer a, const std::string& answerer, double now);
  /// Moves pending queries whose deadline has passed to expired (recorded); returns their ids.
  std::vector<int64_t> expire(double now);
  /// Pending queries in id order.
  std::vector<const PendingQuery*> pending() const;
  const PendingQuery* find_pending(int64_t id) const;
  bool is_answered(int64_t id) const { return answered_.count(id) > 0; }
  /// The accepted answer to a query, or null (not answered, or unknown).
  const StoredAnswer* find_answer(int64_t id) const;
  size_t answered_count() const { return answered_.size(); }
  const std::string& path() const { return path_; }

 private:
  void append(const std::string& line);
  std::string path_;
  bool sync_;
  int fd_ = -1;
  std::map<int64_t, PendingQuery> pending_;
  std::map<int64_t, StoredAnswer> answered_;
  std::map<int64_t, int> expired_;
};

/// One line of the log for a query / an answer (exposed for tests and tools).
std::string format_query_record(const PendingQuery& q);
std::string format_answer_record(int64_t id, Answer a, const std::string& answerer, double t);

}  // namespace hsbc
