// hsbc_dataset: the preference dataset between its two forms.
//   hsbc_dataset to-bag  DATASET.log OUT.bag   a session's preferences.log as a bag (<ns>/queries, <ns>/answers)
//   hsbc_dataset to-log  IN.bag OUT.log        a bag of Query / Answer messages as a preferences.log
//   hsbc_dataset info    FILE                  queries, answers (by answer and answerer) of a .log or .bag
// Either form replays with replay.launch dataset:=FILE. No ROS master needed.
#include <sys/stat.h>

#include <cstdio>
#include <iostream>
#include <map>
#include <string>

#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/ros/dataset_bag.hpp"

namespace {
int usage() {
  std::cerr << "usage: hsbc_dataset to-bag DATASET.log OUT.bag | to-log IN.bag OUT.log | info FILE\n";
  return 2;
}
bool exists(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0;
}
hsbc::DatasetContents read_any(const std::string& p) {
  if (!exists(p)) throw std::runtime_error("'" + p + "': no such file");
  return hsbc_ros::is_bag_path(p) ? hsbc_ros::read_dataset_bag(p) : hsbc::read_dataset(p);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return usage();
  const std::string cmd = argv[1];
  try {
    if (cmd == "info" && argc == 3) {
      const hsbc::DatasetContents d = read_any(argv[2]);
      std::map<std::string, int> by;
      int counts[4] = {0, 0, 0, 0};
      for (const auto& a : d.answers) ++by[a.answerer], ++counts[static_cast<int>(a.answer)];
      std::printf("%s: %zu queries, %zu answers (first %d, second %d, equal %d, skip %d), %zu expired, %d dropped\n",
                  argv[2], d.queries.size(), d.answers.size(), counts[0], counts[1], counts[2], counts[3], d.expired.size(),
                  d.dropped_lines);
      for (const auto& kv : by) std::printf("  %s: %d\n", kv.first.c_str(), kv.second);
      return 0;
    }
    if (argc != 4) return usage();
    const std::string in = argv[2], out = argv[3];
    if (exists(out)) throw std::runtime_error("'" + out + "' exists; not overwriting it");
    if (cmd == "to-bag") {
      if (hsbc_ros::is_bag_path(in)) throw std::runtime_error("'" + in + "' is already a bag");
      if (!hsbc_ros::is_bag_path(out)) throw std::runtime_error("'" + out + "': a bag's name ends in .bag");
      const hsbc::DatasetContents d = read_any(in);
      hsbc_ros::write_dataset_bag(d, out);
      std::printf("wrote %s: %zu queries, %zu answers\n", out.c_str(), d.queries.size(), d.answers.size());
    } else if (cmd == "to-log") {
      if (!hsbc_ros::is_bag_path(in)) throw std::runtime_error("'" + in + "': a bag's name ends in .bag");
      const hsbc::DatasetContents d = read_any(in);
      hsbc::PreferenceStore store(out, /*sync=*/false);
      for (const auto& q : d.queries) {
        const auto r = store.submit({q.query}, q.group, q.posted, 0.0);
        if (!r.ok) throw std::runtime_error("query " + std::to_string(q.query.id) + ": " + r.message);
      }
      for (const auto& a : d.answers) {
        const auto r = store.answer(a.query.id, a.answer, a.answerer, 0.0);
        if (!r.ok) throw std::runtime_error("answer to query " + std::to_string(a.query.id) + ": " + r.message);
      }
      std::printf("wrote %s: %zu queries, %zu answers%s\n", out.c_str(), d.queries.size(), d.answers.size(),
                  d.dropped_lines ? (", " + std::to_string(d.dropped_lines) + " answers without their query skipped").c_str() : "");
    } else {
      return usage();
    }
  } catch (const std::exception& e) {
    std::cerr << "hsbc_dataset: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
