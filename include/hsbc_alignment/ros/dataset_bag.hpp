#pragma once
// The preference dataset as a rosbag: hsbc_alignment/Query messages (every query asked) and hsbc_alignment/Answer
// messages (every answer), as the preference server publishes them on ~queries and ~answers. A bag recorded from a
// session (learn.launch bag:=FILE) or converted from a preferences.log (hsbc_dataset to-bag) replays like the
// dataset file (replay.launch dataset:=FILE.bag). Reading goes by message type, whatever the topics were called.
#include <string>

#include "hsbc_alignment/core/preference_store.hpp"

namespace hsbc_ros {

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
