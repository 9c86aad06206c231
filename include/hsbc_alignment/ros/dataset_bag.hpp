#pragma once
// The preference dataset as a rosbag: hsbc_alignment/Query messages (every query asked) and hsbc_alignment/Answer
// messages (every answer), as the preference server publishes them on ~queries and ~answers. A bag recorded from a
// session (learn.launch bag:=FILE) or converted from a preferences.log (hsbc_dataset to-bag) replays like the
// dataset file (replay.launch dataset:=FILE.bag). Reading goes by message type, whatever the topics were called.
#include <memory>
#include <string>

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/Query.h>

#include "hsbc_alignment/core/preference_store.hpp"

namespace rosbag {
class Bag;
}

namespace hsbc_ros {

/// A bag of the dataset written as it grows (the preference server's ~bag): created anew (an existing file is
/// replaced), every record written at once, closed (indexed) by the destructor; a bag left open by a killed process
/// is repaired by `rosbag reindex`. Throws std::runtime_error naming the file when it cannot be written.
class DatasetBagWriter {
 public:
  explicit DatasetBagWriter(const std::string& bag_path, const std::string& ns = "/preference_server");
  ~DatasetBagWriter();
  DatasetBagWriter(const DatasetBagWriter&) = delete;
  DatasetBagWriter& operator=(const DatasetBagWriter&) = delete;
  /// The records of a dataset so far: each query once, stamped with its posting time, then the answers (stamped
  /// with their query's posting time).
  void write(const hsbc::DatasetContents& d);
  void write(const hsbc_alignment::Query& q);   // stamped with q.posted
  void write(const hsbc_alignment::Answer& a);  // stamped with a.stamp
  /// Writes the index and closes the file (throws naming it on failure); the destructor does it otherwise.
  void close();
  const std::string& path() const { return path_; }

 private:
  std::unique_ptr<rosbag::Bag> bag_;
  std::string path_, ns_;
};

/// Writes the queries and answers of a dataset to a new bag, on <ns>/queries and <ns>/answers, stamped with the
/// time each query was posted (answers: the posting time of their query). Expiry records are not kept.
void write_dataset_bag(const hsbc::DatasetContents& d, const std::string& bag_path,
                       const std::string& ns = "/preference_server");

/// Reads every Query and Answer message of a bag, in bag order: a query asked again (after it expired) is kept
/// once; an answer to a query the bag does not hold is skipped and counted in dropped_lines. Throws
/// std::runtime_error naming the file when it cannot be read.
hsbc::DatasetContents read_dataset_bag(const std::string& bag_path);

/// True when the path names a bag (ends in ".bag").
bool is_bag_path(const std::string& path);

}  // namespace hsbc_ros
