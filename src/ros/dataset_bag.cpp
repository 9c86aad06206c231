#include "hsbc_alignment/ros/dataset_bag.hpp"

#include <rosbag/bag.h>
#include <rosbag/view.h>

#include <map>
#include <set>
#include <stdexcept>

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/Query.h>

#include "hsbc_alignment/ros/conversions.hpp"

namespace hsbc_ros {

bool is_bag_path(const std::string& p) { return p.size() > 4 && p.compare(p.size() - 4, 4, ".bag") == 0; }

namespace {
ros::Time bag_time(double t) { return t > ros::TIME_MIN.toSec() ? ros::Time(t) : ros::TIME_MIN; }
}  // namespace

DatasetBagWriter::DatasetBagWriter(const std::string& bag_path, const std::string& ns)
    : bag_(std::make_unique<rosbag::Bag>()), path_(bag_path), ns_(ns) {
  try {
    bag_->open(bag_path, rosbag::bagmode::Write);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("bag '" + bag_path + "': " + e.what());
  }
}

void DatasetBagWriter::close() {
  try {
    if (bag_->isOpen()) bag_->close();
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("bag '" + path_ + "': " + e.what());
  }
}

DatasetBagWriter::~DatasetBagWriter() {
  try {
    if (bag_->isOpen()) bag_->close();
  } catch (const rosbag::BagException&) {  // nothing more to do in a destructor; the records written stay
  }
}

void DatasetBagWriter::write(const hsbc_alignment::Query& q) {
  try {
    bag_->write(ns_ + "/queries", bag_time(q.posted.toSec()), q);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("bag '" + path_ + "': " + e.what());
  }
}

void DatasetBagWriter::write(const hsbc_alignment::Answer& a) {
  try {
    bag_->write(ns_ + "/answers", bag_time(a.stamp.toSec()), a);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("bag '" + path_ + "': " + e.what());
  }
}

void DatasetBagWriter::write(const hsbc::DatasetContents& d) {
  std::map<int64_t, double> posted;
  for (const auto& q : d.queries) {
    posted.emplace(q.query.id, q.posted);
    write(to_msg(q));
  }
  for (const auto& a : d.answers) {
    hsbc_alignment::Answer m;
    m.query_id = a.query.id;
    m.answer = to_answer_code(a.answer);
    m.answerer = a.answerer;
    const auto it = posted.find(a.query.id);
    m.stamp = bag_time(it == posted.end() ? 0.0 : it->second);
    write(m);
  }
}

void write_dataset_bag(const hsbc::DatasetContents& d, const std::string& bag_path, const std::string& ns) {
  DatasetBagWriter w(bag_path, ns);
  w.write(d);
  w.close();
}

hsbc::DatasetContents read_dataset_bag(const std::string& bag_path) {
  hsbc::DatasetContents d;
  try {
    rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
    rosbag::View view(bag);
    std::map<int64_t, size_t> index;  // query id -> position in d.queries
    // queries first: an answer may carry the same time stamp as its query, and the view orders by time only
    for (const rosbag::MessageInstance& mi : view) {
      if (auto q = mi.instantiate<hsbc_alignment::Query>()) {
        if (index.count(q->id)) continue;  // asked again after it expired
        hsbc::PendingQuery p;
        p.query = from_msg(*q);
        p.group = q->group;
        p.posted = q->posted.toSec();
        p.expires = q->expires.toSec();
        index[q->id] = d.queries.size();
        d.queries.push_back(std::move(p));
      }
    }
    for (const rosbag::MessageInstance& mi : view) {
      if (auto a = mi.instantiate<hsbc_alignment::Answer>()) {
        const auto it = index.find(a->query_id);
        hsbc::LabeledQuery l;
        if (it == index.end() || !from_answer_code(a->answer, l.answer)) {
          ++d.dropped_lines;
          continue;
        }
        l.query = d.queries[it->second].query;
        l.answerer = a->answerer;
        d.answers.push_back(std::move(l));
      }
    }
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error("bag '" + bag_path + "': " + e.what());
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("bag '" + bag_path + "': a malformed query: " + e.what());
  }
  return d;
}

}  // namespace hsbc_ros
