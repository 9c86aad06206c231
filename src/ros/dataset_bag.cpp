#include "hsbc_alignment/ros/dataset_bag.hpp"

#include <rosbag/bag.h>
#include <rosbag/view.h>

#include <boost/make_shared.hpp>

#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <stdexcept>
#include <vector>

#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/Query.h>

#include "hsbc_alignment/ros/conversions.hpp"

namespace hsbc_ros {

bool is_bag_path(const std::string& p) { return p.size() > 4 && p.compare(p.size() - 4, 4, ".bag") == 0; }

namespace {
ros::Time bag_time(double t) { return t > ros::TIME_MIN.toSec() ? ros::Time(t) : ros::TIME_MIN; }

// Walks a serialized message's layout and checks that every array and string length fits in the bytes left. ROS's
// deserializer sizes an array from its length before it reads it, so one damaged length in a bag would first
// allocate (and zero) up to gigabytes; such a message is refused instead.
struct Cursor {
  const uint8_t* p;
  size_t left;
  bool ok = true;
  void skip(size_t n) {
    if (n > left) ok = false, n = left;
    p += n, left -= n;
  }
  void array(size_t elem) {  // uint32 length, then length elements of elem bytes
    uint32_t len = 0;
    if (left < 4) return skip(left + 1);
    std::memcpy(&len, p, 4);
    skip(4);
    if (static_cast<size_t>(len) > left / elem) return skip(left + 1);
    skip(static_cast<size_t>(len) * elem);
  }
};
void segment_layout(Cursor& c) {  // hsbc_alignment/Segment
  c.skip(8 + 4 + 4 + 4);  // traj_seed, start, length, feature_dim
  c.array(4);             // features
  c.array(8);             // true_reward
  c.skip(4 + 4);          // nq, nv
  c.array(8);             // qpos
  c.array(8);             // qvel
}
bool query_fits(const std::vector<uint8_t>& b) {  // hsbc_alignment/Query
  Cursor c{b.data(), b.size()};
  c.skip(8 + 4 + 8 + 8 + 8 + 8);  // id, round, group, disagreement, posted, expires
  segment_layout(c);
  segment_layout(c);
  return c.ok && c.left == 0;
}
bool answer_fits(const std::vector<uint8_t>& b) {  // hsbc_alignment/Answer
  Cursor c{b.data(), b.size()};
  c.skip(8 + 1);  // query_id, answer
  c.array(1);     // answerer
  c.skip(8);      // stamp
  return c.ok && c.left == 0;
}

// Checks the bag's record structure before rosbag reads it: rosbag follows the index without bounds checks, so a
// damaged length or index offset makes it read past its buffers. Every record must fit in the file; the records
// inside an uncompressed chunk must fit in the chunk; each index entry must point at a message record of its chunk
// and each chunk info at a chunk (entries of compressed chunks are left to rosbag). Throws std::runtime_error
// naming the byte.
class BagLayout {
 public:
  explicit BagLayout(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot open it");
    bytes_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  void check() {
    static const std::string kMagic = "#ROSBAG V2.0\n";
    if (bytes_.compare(0, kMagic.size(), kMagic) != 0) return;  // not a bag of version 2.0: rosbag says so
    std::set<size_t> chunks, messages;  // chunk record positions; message offsets in the last chunk
    bool last_compressed = false;
    for (size_t pos = kMagic.size(); pos < bytes_.size();) {
      Record r = record(pos, bytes_.size(), pos);
      const std::string op = field(r, "op", pos);
      if (op.size() != 1) fail(pos, "a record without a one-byte op");
      if (op[0] == 0x05) {  // chunk
        chunks.insert(pos);
        messages.clear();
        last_compressed = field(r, "compression", pos) != "none";
        if (!last_compressed)
          for (size_t in = r.data; in < r.data + r.data_len;) {
            const Record m = record(in, r.data + r.data_len, in);
            const std::string mop = field(m, "op", in);
            if (mop.size() == 1 && mop[0] == 0x02) messages.insert(in - r.data);
            in = m.data + m.data_len;
          }
      } else if (op[0] == 0x04 && !last_compressed) {  // index data of the chunk before: (time, offset) entries
        if (r.data_len % 12 != 0) fail(pos, "an index record of a partial entry");
        for (size_t e = r.data; e < r.data + r.data_len; e += 12)
          if (!messages.count(u32(e + 8))) fail(pos, "an index entry that points at no message of its chunk");
      } else if (op[0] == 0x06) {  // chunk info
        const std::string cp = field(r, "chunk_pos", pos);
        uint64_t at = 0;
        if (cp.size() != 8) fail(pos, "a chunk info without chunk_pos");
        std::memcpy(&at, cp.data(), 8);
        if (!chunks.count(static_cast<size_t>(at))) fail(pos, "a chunk info that points at no chunk");
      }
      pos = r.data + r.data_len;
    }
  }

 private:
  struct Record {
    size_t header = 0, header_len = 0, data = 0, data_len = 0;
  };
  [[noreturn]] static void fail(size_t at, const std::string& what) {
    throw std::runtime_error("damaged at byte " + std::to_string(at) + ": " + what);
  }
  uint32_t u32(size_t at) const {
    uint32_t v = 0;
    std::memcpy(&v, bytes_.data() + at, 4);
    return v;
  }
  Record record(size_t pos, size_t end, size_t where) const {  // header and data must end by `end`
    Record r;
    if (end - pos < 4) fail(where, "a record cut short");
    r.header = pos + 4, r.header_len = u32(pos);
    if (r.header_len > end - r.header || end - r.header - r.header_len < 4) fail(where, "a record header longer than its room");
    r.data = r.header + r.header_len + 4, r.data_len = u32(r.header + r.header_len);
    if (r.data_len > end - r.data) fail(where, "a record's data longer than its room");
    return r;
  }
  std::string field(const Record& r, const std::string& name, size_t where) const {
    for (size_t f = r.header; f < r.header + r.header_len;) {
      if (r.header + r.header_len - f < 4) fail(where, "a header field cut short");
      const uint32_t len = u32(f);
      if (len > r.header + r.header_len - f - 4) fail(where, "a header field longer than its header");
      const std::string kv = bytes_.substr(f + 4, len);
      const size_t eq = kv.find('=');
      if (eq == std::string::npos) fail(where, "a header field without '='");
      if (kv.compare(0, eq, name) == 0 && eq == name.size()) return kv.substr(eq + 1);
      f += 4 + len;
    }
    return "";
  }
  std::string bytes_;
};

// The message if the instance is one of type M whose layout fits its bytes (fits), null for another type; throws
// std::runtime_error for a damaged one.
template <class M>
boost::shared_ptr<M> checked_instance(const rosbag::MessageInstance& mi, bool (*fits)(const std::vector<uint8_t>&)) {
  if (mi.getDataType() != ros::message_traits::datatype<M>() || mi.getMD5Sum() != ros::message_traits::md5sum<M>())
    return nullptr;
  std::vector<uint8_t> bytes(mi.size());
  ros::serialization::OStream out(bytes.data(), static_cast<uint32_t>(bytes.size()));
  mi.write(out);
  if (!fits(bytes))
    throw std::runtime_error("a damaged " + mi.getDataType() + " message on " + mi.getTopic() + " at " +
                             std::to_string(mi.getTime().toSec()) + " s (an array longer than the message)");
  auto m = boost::make_shared<M>();
  ros::serialization::IStream in(bytes.data(), static_cast<uint32_t>(bytes.size()));
  ros::serialization::deserialize(in, *m);
  return m;
}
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
    BagLayout(bag_path).check();
    rosbag::Bag bag;  // opened apart from the constructor: if open() throws, ~Bag still frees what it read
    bag.open(bag_path, rosbag::bagmode::Read);
    rosbag::View view(bag);
    std::map<int64_t, size_t> index;  // query id -> position in d.queries
    // queries first: an answer may carry the same time stamp as its query, and the view orders by time only
    for (const rosbag::MessageInstance& mi : view) {
      if (auto q = checked_instance<hsbc_alignment::Query>(mi, query_fits)) {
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
      if (auto a = checked_instance<hsbc_alignment::Answer>(mi, answer_fits)) {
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
  } catch (const ros::Exception& e) {  // e.g. a message whose bytes end before its fields do
    throw std::runtime_error("bag '" + bag_path + "': " + e.what());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("bag '" + bag_path + "': " + e.what());
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("bag '" + bag_path + "': a malformed query: " + e.what());
  }
  return d;
}

}  // namespace hsbc_ros
