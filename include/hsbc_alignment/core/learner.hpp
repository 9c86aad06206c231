#pragma once
// Reward learners as plug-ins: the interface every learner implements, its settings by name, and the registry a
// session's `method` is looked up in. The session, the config loader, the nodes and the launch files only ever
// pass the method's name and its settings section through; they never name a learner.
//
// Adding a learner (e.g. "surf"; src/core/learners/rime.cpp is one with state of its own):
//   1. src/core/learners/surf.cpp: a class derived from PreferenceLearner; a settings struct derived from
//      LearnerSettings whose bind() names its keys (its YAML section `surf:` and the overrides `surf.KEY=VALUE`
//      take exactly these), whose validate() names a bad field ("surf.KEY: ...") and whose make() builds the
//      learner; at the end of the file `HSBC_REGISTER_LEARNER(surf, "one line for hsbc_session --learners",
//      SurfSettings)`.
//   2. add the file to hsbc_core's sources in CMakeLists.txt.
// Then `method: surf` works everywhere a method is taken (hsbc_session, learn.launch method:=surf, bench/table.py),
// its settings are checked, listed by `hsbc_session --learners` and compared by checkpoints, and the session saves
// and restores whatever save_state() returns, so resumes stay exact.
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/core/thread_pool.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc {

/// What one update did (per round).
struct UpdateStats {
  double loss = 0;              // summed over members, at the end of training
  int steps_run = 0;            // Adam steps, summed over members
  int survivors = 0;            // members meeting every cut (HSBC) / members (BT)
  bool densified = false;
  double train_seconds = 0;
  /// HSBC: the gamma in force (gamma auto: allowed misfits / labels of the latest batch, which changes with the
  /// estimate); NaN for learners without a cut.
  double gamma = std::numeric_limits<double>::quiet_NaN();
  /// HSBC gamma auto: the estimated share of false labels and its upper bound (learners/gamma_auto.md); NaN
  /// otherwise.
  double noise_estimate = std::numeric_limits<double>::quiet_NaN();
  double noise_upper = std::numeric_limits<double>::quiet_NaN();
};

class PreferenceLearner {
 public:
  virtual ~PreferenceLearner() = default;
  /// Adds one answered batch (FIRST/SECOND cut; EQUAL kept for learners that model ties; SKIP refused), appending
  /// its labels to labels_ in order with .batch set to the batch's index (batches_, then ++batches_; -1 for a label
  /// that is kept but cuts nothing): checkpoints hand the labels back through add_batch grouped by that index.
  virtual void add_batch(const std::vector<LabeledQuery>& batch) = 0;
  /// Trains on everything so far (and, for HSBC, filters and densifies). round: the session's round, for seeding.
  virtual UpdateStats update(int round) = 0;
  virtual const RewardEnsemble& ensemble() const = 0;
  virtual RewardEnsemble& mutable_ensemble() = 0;
  virtual std::string method() const = 0;
  /// Fraction of the non-tie labels so far whose preferred segment has the higher ensemble-mean return.
  /// (This generic version scores every stored segment; HSBC scores its table of distinct states once.)
  virtual double label_agreement() const;
  /// Members the learner stands behind now (HSBC: those meeting every cut); the session's final_survivors.
  virtual int final_survivors() const { return ensemble().members(); }
  /// State between rounds beyond the ensemble's parameters and the labels (both restored by the session before
  /// load_state, the labels through add_batch in their order): e.g. a sample-selection threshold that grows with
  /// training. Saved in every checkpoint; a learner whose update depends only on (seed, round, labels, ensemble)
  /// keeps the default (nothing).
  virtual std::string save_state() const { return {}; }
  /// Restores save_state()'s bytes; std::runtime_error (naming the learner) for bytes it cannot take.
  virtual void load_state(const std::string& bytes);
  const std::vector<LabeledQuery>& labels() const { return labels_; }
  int batches() const { return batches_; }

 protected:
  /// For learners that keep every answer of a batch as one batch (BT, RIME): refuses SKIP answers and segments of
  /// the wrong shape or with a feature that is not finite (std::invalid_argument naming the query, nothing stored),
  /// then appends the labels with .batch = batches_ and counts the batch.
  void store_batch(const std::vector<LabeledQuery>& batch, int input_dim);
  std::vector<LabeledQuery> labels_;
  int batches_ = 0;
};

/// The defaults of what the session gives every learner (SessionSettings and LearnerContext start from them; a
/// learner's settings start from them too, so a learner made without a session is made as a session would make it).
inline constexpr int kDefaultMembers = 16;   // M
inline constexpr double kDefaultGamma = 0.3;

/// What the session gives every learner: the reward input size, the ensemble size M, the session's gamma (a user
/// setting of the session, which HSBC's cut takes: a number, or auto), the task (e.g. its beta and
/// bt_temperature), the session's seed and its thread pool.
struct LearnerContext {
  int input_dim = 0;
  int members = kDefaultMembers;
  double gamma = kDefaultGamma;
  bool gamma_auto = false;      // gamma: auto (then gamma is unused)
  const TaskSpec* task = nullptr;
  uint64_t seed = 1;
  std::shared_ptr<ThreadPool> pool;
};

/// A learner's settings keys, bound once to the fields of its settings struct: reading the YAML section and the
/// overrides, listing them (hsbc_session --learners) and comparing them in checkpoints all go through it.
class LearnerParams {
 public:
  struct Field {
    std::string key;          // without the section
    std::string type;         // number | integer | true/false | text
    std::string doc;
  };
  explicit LearnerParams(std::string section) : section_(std::move(section)) {}
  const std::string& section() const { return section_; }
  LearnerParams& add(const std::string& key, double& v, const std::string& doc);
  LearnerParams& add(const std::string& key, int& v, const std::string& doc);
  LearnerParams& add(const std::string& key, bool& v, const std::string& doc);
  LearnerParams& add(const std::string& key, std::string& v, const std::string& doc);
  /// A key of earlier versions: set() refuses it, saying what to use instead.
  LearnerParams& retired(const std::string& key, const std::string& instead);
  /// Sets a key from its text ("0.5", "true", "12", "reference"); std::invalid_argument "SECTION.KEY: ..." for an
  /// unknown or retired key or a value of the wrong type.
  void set(const std::string& key, const std::string& text);
  /// Every key with its current value ("SECTION.KEY", text; numbers exact: the shortest text that reads back
  /// bit for bit).
  std::vector<std::pair<std::string, std::string>> values() const;
  std::vector<Field> fields() const;

 private:
  struct Slot {
    Field field;
    std::function<void(const std::string&)> set;
    std::function<std::string()> get;
  };
  const Slot* find(const std::string& key) const;
  std::string section_;
  std::vector<Slot> slots_;
  std::map<std::string, std::string> retired_;
};

/// A learner's own settings (one struct per learner; its YAML section is the learner's registered name).
class LearnerSettings {
 public:
  virtual ~LearnerSettings() = default;
  /// Names every key of the learner's section (with a line of documentation each).
  virtual void bind(LearnerParams& p) = 0;
  /// Throws std::invalid_argument naming the field ("SECTION.KEY: ..."), with the session's context applied.
  virtual void validate(const LearnerContext& c) const = 0;
  virtual std::unique_ptr<PreferenceLearner> make(const LearnerContext& c) const = 0;
};

struct LearnerRegistration {
  std::string name;          // the method's name and its settings section
  std::string description;   // one line
  std::function<std::unique_ptr<LearnerSettings>()> defaults;
};

/// Adds a learner (HSBC_REGISTER_LEARNER does it at load time); std::logic_error for a name taken twice.
bool register_learner(LearnerRegistration r);
/// nullptr for a name that is not registered.
const LearnerRegistration* find_learner(const std::string& name);
/// Registered names, sorted.
std::vector<std::string> learner_names();
/// The same, joined by ", " (for messages).
std::string learner_list();
/// A method's settings: its defaults with `params` (key -> text, keys without the section) applied.
/// std::invalid_argument "method: unknown method 'x' (registered: bt, hsbc)" or "SECTION.KEY: ..." (not yet
/// validated against a context: LearnerSettings::validate does that).
std::unique_ptr<LearnerSettings> learner_settings(const std::string& method,
                                                  const std::map<std::string, std::string>& params = {});
/// The method's settings keys with their values after `params` ("SECTION.KEY", text), e.g. for checkpoints.
std::vector<std::pair<std::string, std::string>> learner_param_values(const std::string& method,
                                                                      const std::map<std::string, std::string>& params);
/// Every registered learner with its keys, defaults and documentation, for `hsbc_session --learners`.
std::string describe_learners();

#define HSBC_LEARNER_CONCAT2(a, b) a##b
#define HSBC_LEARNER_CONCAT(a, b) HSBC_LEARNER_CONCAT2(a, b)
/// Registers SettingsType (default-constructible, derived from LearnerSettings) as the learner NAME.
#define HSBC_REGISTER_LEARNER(NAME, DESCRIPTION, SettingsType)                                              \
  namespace {                                                                                                \
  const bool HSBC_LEARNER_CONCAT(hsbc_registered_learner_, NAME) = ::hsbc::register_learner(               \
      {#NAME, DESCRIPTION, [] { return std::unique_ptr<::hsbc::LearnerSettings>(new SettingsType()); }});  \
  }

}  // namespace hsbc
