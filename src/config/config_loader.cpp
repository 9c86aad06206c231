#include "hsbc_alignment/config/config_loader.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <stdexcept>
#include <system_error>
#include <utility>
#include <vector>

#ifndef HSBC_SOURCE_CONFIG_DIR
#define HSBC_SOURCE_CONFIG_DIR "config"
#endif

namespace hsbc {

namespace {

// Where the values being read came from, for messages: a file, and the keys set on top of it from elsewhere (a
// command line's key=value overrides, a session's task_overrides) with what to say for them.
struct Source {
  Source(std::string f) : file(std::move(f)) {}  // NOLINT: a plain file converts
  std::string file;  // relative model paths of a task start from its folder
  std::vector<std::pair<std::string, std::string>> given;  // dotted key -> "from the override 'k=v'"
  // What was given for a key that is a given one, inside it or above it; nullptr for a key of the file.
  const std::string* given_for(const std::string& key) const {
    auto within = [](const std::string& inner, const std::string& outer) {
      return inner.size() > outer.size() && inner.compare(0, outer.size(), outer) == 0 &&
             (inner[outer.size()] == '.' || inner[outer.size()] == '[');
    };
    for (const auto& [k, w] : given)
      if (key == k || within(key, k) || within(k, key)) return &w;
    return nullptr;
  }
  // The key's origin: "in FILE", or what was given for it.
  std::string where(const std::string& key) const {
    const std::string* g = given_for(key);
    return g ? *g : "in " + file;
  }
  // An error of a validate() ("key: what") with the origin of its key added.
  [[noreturn]] void rethrow(const std::invalid_argument& e) const {
    const std::string msg = e.what();
    throw std::invalid_argument(msg + " (" + where(msg.substr(0, msg.find(':'))) + ")");
  }
};

[[noreturn]] void bad(const Source& src, const std::string& key, const std::string& what) {
  throw std::invalid_argument(key + ": " + what + " (" + src.where(key) + ")");
}

std::string dir_of(const std::string& path) {
  const auto s = path.find_last_of('/');
  return s == std::string::npos ? "." : path.substr(0, s);
}

bool file_exists(const std::string& p) {  // a file that opens: not a directory
  std::error_code ec;
  if (std::filesystem::is_directory(p, ec)) return false;
  std::ifstream f(p);
  return static_cast<bool>(f);
}

YAML::Node load_yaml(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw std::invalid_argument("config: '" + path + "' is a directory, not a YAML file");
  if (!file_exists(path)) throw std::invalid_argument("config: cannot open '" + path + "'");
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument("config: malformed YAML in '" + path + "': " + e.what());
  }
}

// Reads the keys of a map one by one, refusing unknown ones.
class Reader {
 public:
  Reader(const YAML::Node& n, Source file, std::string prefix) : n_(n), file_(std::move(file)), prefix_(std::move(prefix)) {
    if (n_ && !n_.IsNull() && !n_.IsMap()) bad(file_, prefix_.empty() ? "config" : prefix_, "must be a mapping");
  }
  template <class T>  // what: what the value must be, for the message (default: its type's)
  void get(const std::string& key, T& out, bool required = false, const std::string& what = "") {
    seen_.insert(key);
    const YAML::Node v = n_ ? n_[key] : YAML::Node();
    if (!v || v.IsNull()) {
      if (required) bad(file_, full(key), "missing");
      return;
    }
    try {
      out = v.as<T>();
    } catch (const YAML::Exception&) {
      bad(file_, full(key), "must be " + (what.empty() ? value_kind<T>() : what) + " ('" + YAML::Dump(v) + "')");
    }
  }
  template <class T>
  void get(const std::string& key, std::optional<T>& out) {  // left unset when the key is absent or null
    const YAML::Node v = n_ ? n_[key] : YAML::Node();
    T value{};
    get(key, value);
    if (v && !v.IsNull()) out = value;
  }
  YAML::Node child(const std::string& key) {
    seen_.insert(key);
    return n_ ? n_[key] : YAML::Node();
  }
  void finish() {
    if (!n_ || !n_.IsMap()) return;
    for (const auto& kv : n_) {
      const std::string k = kv.first.as<std::string>();
      if (!seen_.count(k)) bad(file_, full(k), "unknown key");
    }
  }
  std::string full(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }

 private:
  YAML::Node n_;
  Source file_;
  std::string prefix_;
  std::set<std::string> seen_;
};

void read_mppi(const YAML::Node& n, const Source& file, const std::string& prefix, MppiSettings& m) {
  Reader r(n, file, prefix);
  r.get("samples", m.samples);
  r.get("horizon", m.horizon);
  r.get("sigma", m.sigma);
  r.get("lambda", m.lambda);
  r.get("samples_per_chunk", m.samples_per_chunk);
  r.get("method", m.method);
  r.get("knots", m.knots);
  r.finish();
}

// A learner's settings section ({max_steps: 200, trainer: reference}) as text by key; `field` names it in errors.
void read_learner_section(const YAML::Node& sec, const Source& file, const std::string& field,
                          std::map<std::string, std::string>& params) {
  if (!sec.IsMap()) bad(file, field, "must be a mapping of the learner's settings");
  for (const auto& kv : sec) {
    const std::string k = kv.first.as<std::string>();
    if (!kv.second.IsScalar()) bad(file, field + "." + k, "must be a number, true/false or a word");
    params[k] = kv.second.Scalar();
  }
}

RewardExpressionSpec reward_from_node(const YAML::Node& n, const Source& file, const std::string& prefix) {
  RewardExpressionSpec e;
  Reader d(n, file, prefix);
  d.get("expression", e.expression, true);
  d.get("quantities", e.quantities);
  const YAML::Node cs = d.child("constants");  // key by key, so that a bad value is named
  if (cs && !cs.IsNull()) {
    if (!cs.IsMap()) bad(file, prefix + ".constants", "must map names to numbers");
    Reader c(cs, file, prefix + ".constants");
    for (const auto& kv : cs) c.get(kv.first.as<std::string>(), e.constants[kv.first.as<std::string>()]);
  }
  d.finish();
  return e;
}

namespace {
// a task file's path as provenance names it: absolute, links resolved
std::string absolute_task_path(const std::string& path) {
  std::error_code ec;
  const std::filesystem::path p = std::filesystem::weakly_canonical(path, ec);
  return ec ? path : p.string();
}
}  // namespace

TaskSpec task_from_node(const YAML::Node& root, const Source& file) {
  TaskSpec t;
  t.source_file = absolute_task_path(file.file);
  Reader r(root, file, "task");
  r.get("name", t.name, true);
  r.get("model_file", t.model_file, true);
  if (!t.model_file.empty() && t.model_file[0] != '/') t.model_file = dir_of(file.file) + "/" + t.model_file;
  r.get("timestep", t.timestep);
  r.get("frame_skip", t.frame_skip);
  r.get("integrator", t.integrator);
  r.get("disable_contacts", t.disable_contacts);
  {
    Reader s(r.child("start"), file, "task.start");
    const YAML::Node q = s.child("qpos");
    if (q && !q.IsNull()) {
      if (!q.IsMap()) bad(file, "task.start.qpos", "must map joint names to lists of values");
      for (const auto& kv : q) {
        JointValue jv;
        jv.joint = kv.first.as<std::string>();
        try {
          jv.values = kv.second.IsSequence() ? kv.second.as<std::vector<double>>()
                                             : std::vector<double>{kv.second.as<double>()};
        } catch (const YAML::Exception&) {
          bad(file, "task.start.qpos." + jv.joint, "must be a number or a list of numbers");
        }
        t.start_qpos.push_back(jv);
      }
    }
    s.get("qpos_noise", t.start_qpos_noise);
    s.get("qvel_noise", t.start_qvel_noise);
    s.get("settle_steps", t.settle_steps);
    s.finish();
  }
  const YAML::Node feats = r.child("features");
  if (!feats || !feats.IsSequence()) bad(file, "task.features", "missing or not a list");
  for (size_t i = 0; i < feats.size(); ++i) {
    FeatureSpec f;
    Reader fr(feats[i], file, "task.features[" + std::to_string(i) + "]");
    fr.get("type", f.type, true);
    fr.get("names", f.names);
    fr.get("exclude", f.exclude);
    fr.get("clip", f.clip);
    fr.get("scale", f.scale);
    fr.finish();
    t.features.push_back(f);
  }
  {
    // a registered reward's name, or a declared one: {expression, quantities (short names), constants}
    const YAML::Node tr = r.child("true_reward");
    if (tr && tr.IsScalar()) {
      t.true_reward = tr.as<std::string>();
    } else if (tr && tr.IsMap()) {
      t.true_reward_expression = reward_from_node(tr, file, "task.true_reward");
    } else if (tr && !tr.IsNull()) {
      bad(file, "task.true_reward", "must be a registered reward's name or a mapping with an expression");
    }
  }
  r.get("train_length", t.train_length);
  r.get("eval_length", t.eval_length);
  r.get("segment_length", t.segment_length);
  read_mppi(r.child("train_mppi"), file, "task.train_mppi", t.train_mppi);
  read_mppi(r.child("eval_mppi"), file, "task.eval_mppi", t.eval_mppi);
  r.get("beta", t.beta);
  r.get("bt_temperature", t.bt_temperature);
  r.get("eta", t.eta);
  r.get("random_rounds", t.random_rounds);
  r.get("segment_pairs_per_traj", t.segment_pairs_per_traj);
  {
    Reader c(r.child("camera"), file, "task.camera");
    c.get("camera", t.camera.camera);
    c.get("track_body", t.camera.track_body);
    c.get("lookat", t.camera.lookat);
    c.get("distance", t.camera.distance);
    c.get("azimuth", t.camera.azimuth);
    c.get("elevation", t.camera.elevation);
    c.finish();
  }
  {  // this task's defaults for learners' settings, e.g. {hsbc: {patience: 0}}; a session's own settings win
    const YAML::Node ld = r.child("learner_defaults");
    if (ld && !ld.IsNull()) {
      if (!ld.IsMap()) bad(file, "task.learner_defaults", "must map learners' names to their settings");
      for (const auto& sec : ld) {
        const std::string name = sec.first.as<std::string>();
        read_learner_section(sec.second, file, "task.learner_defaults." + name, t.learner_defaults[name]);
      }
    }
  }
  r.finish();
  try {
    t.validate();
  } catch (const std::invalid_argument& e) {
    file.rethrow(e);
  }
  return t;
}

// Applies "a.b.c=value" onto the YAML tree.
void apply_override(YAML::Node root, const std::string& ov) {
  const auto eq = ov.find('=');
  if (eq == std::string::npos || eq == 0) throw std::invalid_argument("override '" + ov + "': expected key=value");
  const std::string key = ov.substr(0, eq), value = ov.substr(eq + 1);
  std::vector<std::string> parts;
  size_t s = 0;
  for (size_t i = 0; i <= key.size(); ++i)
    if (i == key.size() || key[i] == '.') {
      parts.push_back(key.substr(s, i - s));
      s = i + 1;
    }
  YAML::Node cur = root;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    if (!cur[parts[i]] || !cur[parts[i]].IsMap()) cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
    cur.reset(cur[parts[i]]);  // rebinds (operator= would overwrite the parent's content)
  }
  try {
    cur[parts.back()] = YAML::Load(value);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument("override '" + ov + "': malformed value: " + e.what());
  }
}

}  // namespace

std::string default_config_dir() {
  const char* env = std::getenv("HSBC_CONFIG_DIR");
  return env && *env ? std::string(env) : std::string(HSBC_SOURCE_CONFIG_DIR);
}

TaskSpec load_task_file(const std::string& path) { return task_from_node(load_yaml(path), path); }

RewardExpressionSpec load_declared_reward(const std::string& path, const std::string& name) {
  const YAML::Node root = load_yaml(path);
  if (!root.IsMap() || !root[name]) bad(path, name, "no declared reward of that name");
  return reward_from_node(root[name], path, name);
}

std::string resolve_task(const std::string& name_or_path, const std::string& config_dir) {
  const std::string ext = std::filesystem::path(name_or_path).extension().string();
  if (name_or_path.find('/') != std::string::npos || ext == ".yaml" || ext == ".yml") {
    if (file_exists(name_or_path)) return name_or_path;
    std::error_code ec;
    if (std::filesystem::is_directory(name_or_path, ec))
      throw std::invalid_argument("task: '" + name_or_path + "' is a directory, not a task file");
    std::string where;
    if (name_or_path.front() != '/')
      where = " (a relative path, taken from the working directory " + std::filesystem::current_path(ec).string() + ")";
    throw std::invalid_argument("task: cannot open task file '" + name_or_path + "'" + where);
  }
  const std::string p = config_dir + "/tasks/" + name_or_path + ".yaml";
  if (!file_exists(p)) {
    std::vector<std::string> known;  // the task files beside it
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(config_dir + "/tasks", ec))
      if (e.path().extension() == ".yaml") known.push_back(e.path().stem().string());
    std::sort(known.begin(), known.end());
    std::string list;
    for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
    throw std::invalid_argument("task: unknown task '" + name_or_path + "' (no " + p + "; known: " +
                                (list.empty() ? "none" : list) + "; or give a task file's path)");
  }
  return p;
}

SessionConfig load_session(const std::string& path, const std::vector<std::string>& overrides,
                           const std::string& config_dir) {
  YAML::Node root = path.empty() ? YAML::Node(YAML::NodeType::Map) : load_yaml(path);
  if (!root.IsMap()) throw std::invalid_argument("config: '" + path + "' must be a mapping");
  std::vector<std::string> own_task_keys;  // the file's own task_overrides, before the command line adds to them
  if (const YAML::Node to = static_cast<const YAML::Node&>(root)["task_overrides"]; to && to.IsMap())
    for (const auto& kv : to) own_task_keys.push_back(kv.first.as<std::string>());
  for (const auto& ov : overrides) apply_override(root, ov);
  // messages name the override a key came from, else the file; task keys likewise, through task_overrides
  Source file(path.empty() ? "<overrides>" : path);
  Source task_source("");
  for (const auto& ov : overrides) {
    const std::string key = ov.substr(0, ov.find('=')), from = "from the override '" + ov + "'";
    file.given.emplace_back(key, from);
    if (key.rfind("task_overrides.", 0) == 0) task_source.given.emplace_back("task" + key.substr(14), from);
  }
  for (const auto& k : own_task_keys) task_source.given.emplace_back("task." + k, "from task_overrides in " + file.file);
  SessionConfig c;
  Reader r(root, file, "");
  std::string task = "cartpole";
  r.get("task", task);
  const std::string task_file = resolve_task(task, config_dir);
  c.task = load_task_file(task_file);
  task_source.file = task_file;
  // Task fields may be overridden from the session: task_overrides.<key> (same keys as the task file).
  {
    const YAML::Node to = r.child("task_overrides");
    if (to && !to.IsNull()) {
      YAML::Node t = YAML::Clone(YAML::LoadFile(task_file));
      if (!to.IsMap()) bad(file, "task_overrides", "must be a mapping");
      for (const auto& kv : to) {
        const std::string k = kv.first.as<std::string>();
        if (kv.second.IsMap() && t[k].IsMap()) {  // merged one level deep (e.g. train_mppi.samples)
          for (const auto& kv2 : kv.second) t[k][kv2.first.as<std::string>()] = kv2.second;
        } else {
          t[k] = kv.second;
        }
      }
      c.task = task_from_node(t, task_source);
    }
  }
  r.get("method", c.method);
  r.get("teacher", c.teacher);
  {  // gamma: a number, or auto
    const YAML::Node g = r.child("gamma");
    if (g && g.IsScalar() && g.Scalar() == "auto")
      c.gamma_auto = true;
    else
      r.get("gamma", c.gamma, false, "a number or auto");
  }
  r.get("seed", c.seed);
  r.get("rounds", c.rounds);
  r.get("threads", c.threads);
  r.get("output_dir", c.output_dir);
  r.get("members", c.members);
  r.get("batch_size", c.batch_size);
  r.get("buffer_size", c.buffer_size);
  r.get("max_rollouts_per_round", c.max_rollouts_per_round);
  r.get("parallel_rollouts", c.parallel_rollouts);
  r.get("buffer_resample", c.buffer_resample);
  r.get("new_pairs_first", c.new_pairs_first);
  r.get("eval_every", c.eval_every);
  r.get("eval_rollouts", c.eval_rollouts);
  r.get("eval_oracle", c.eval_oracle);
  r.get("eval_clip", c.eval_clip);
  {
    Reader n(r.child("noise"), file, "noise");
    n.get("start", c.noise_start);
    n.get("decay", c.noise_decay);
    n.get("floor", c.noise_floor);
    n.finish();
  }
  // every registered learner's section (e.g. hsbc:, bt:): its keys are the learner's own (learner.hpp)
  for (const auto& name : learner_names()) {
    const YAML::Node sec = r.child(name);
    if (!sec || sec.IsNull()) continue;
    auto& params = c.learner_params[name];
    read_learner_section(sec, file, name, params);
    try {
      learner_settings(name, params);
    } catch (const std::invalid_argument& e) {
      file.rethrow(e);
    }
  }
  r.finish();
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {  // a value given by an override is named as such
    const std::string msg = e.what();
    if (!file.given_for(msg.substr(0, msg.find(':')))) throw;  // a default or a file's value: as it was
    file.rethrow(e);
  }
  return c;
}

}  // namespace hsbc
