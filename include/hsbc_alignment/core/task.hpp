#pragma once
// A task: an MJCF model, its timing, start-state distribution, action bounds, reward-input features, an optional
// ground-truth reward and default planner / session settings. Plain structs; Task binds a spec to a loaded model.
#include <mujoco/mujoco.h>

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "hsbc_alignment/core/reward_expression.hpp"
#include "hsbc_alignment/core/rng.hpp"

namespace hsbc {

/// One group of reward-input features. Vocabulary (see docs/own_robot.md):
///   qpos      joint coordinates of `names` (all joints when empty, minus `exclude`); "joint[a:b]" picks coords
///   qvel      joint velocities of `names` (as qpos), clipped to +-clip when clip > 0
///   sincos    sin and cos of the hinge joints in `names`
///   ctrl      the applied controls (all actuators when `names` is empty)
///   act       the activations of the actuators in `names` that have one (muscles, dyntype integrator or filter; all
///             of those when empty)
///   body_z    world height of the bodies in `names`
///   body_vel  world linear velocity (x, y, z) of the bodies' centres of mass, clipped when clip > 0
///   body_upright  z-z entry of the bodies' rotation matrices (1 when upright)
///   sensor    the values of the model's sensors in `names` (all sensors when empty; "sensor[a:b]" picks values),
///             clipped when clip > 0; position- and velocity-stage sensors only (features are taken after mj_step1)
/// Every group's values are multiplied by `scale` (after clipping): the reward networks take features as they are,
/// so a group of much larger values than the rest (joint velocities in rad/s beside heights in m) is brought to
/// their size by a scale below 1.
struct FeatureSpec {
  std::string type;
  std::vector<std::string> names;
  std::vector<std::string> exclude;
  double clip = 0.0;
  double scale = 1.0;
};

/// One start-state assignment: qpos coordinates of a joint (all its coordinates, in order).
struct JointValue {
  std::string joint;
  std::vector<double> values;
};

/// The sampling planner. "mppi" (the reference): K action sequences of H steps, each step's action sampled around
/// the nominal plan. "spline": each sample is a few knots (`knots`, spread evenly over the horizon, actions between
/// them linearly interpolated) perturbed around the nominal knots, with the nominal itself kept as sample 0; the
/// weighted mean of the knots is the next nominal (with a small lambda, close to keeping the best sample: MuJoCo
/// MPC's predictive sampling). Far fewer samples plan as well, so a control step costs far fewer mj_steps.
struct MppiSettings {
  int samples = 256;        // K
  int horizon = 20;         // H, control steps
  double sigma = 1.0;       // sampling std
  double lambda = 0.01;     // temperature
  int samples_per_chunk = 16;  // work unit of the thread pool (fixed: results never depend on thread count)
  std::string method = "mppi";  // mppi | spline
  int knots = 3;            // spline: knots over the horizon (2..horizon)
  void validate(const std::string& prefix) const;
};

/// How the task is filmed for people (rendered query clips; rviz's markers take their left-to-right from it). Either
/// a camera of the model (`camera`), or a free camera looking at `lookat` (world) or following a body (`track_body`,
/// e.g. a walker's torso) from `distance`, `azimuth` and `elevation` (degrees). A field left unset frames the model as
/// MuJoCo's viewer does (mjv_defaultFreeCamera): its centre at qpos0 (mjModel::stat.center), 1.5 times its extent
/// (stat.extent) away, at the azimuth and elevation of its <visual><global> (MuJoCo's defaults: 90 and -45 degrees).
struct CameraSpec {
  std::string camera;               // a named camera of the model ("" : the free camera below)
  std::string track_body;           // "" : fixed at lookat
  std::vector<double> lookat;       // 3 values; empty: the model's centre (unused while tracking a body)
  std::optional<double> distance, azimuth, elevation;  // metres, degrees, degrees
  void validate() const;            // throws std::invalid_argument naming the field
  /// The free or tracking camera's settings, every unset field taken from the model.
  struct View {
    double lookat[3];
    double distance, azimuth, elevation;
  };
  View view(const mjModel* m) const;
};

/// A task's defaults for what its learners take from it (TaskSpec and the learners' settings start from them).
inline constexpr double kDefaultBeta = 5.0;
inline constexpr double kDefaultBtTemperature = 3.0;

struct TaskSpec {
  std::string name;
  std::string source_file;          // the task file it was loaded from ("" when made in code); provenance only
  std::string model_file;           // absolute, or relative to the directory of the file that named it
  double timestep = 0.0;            // overrides the model's option timestep when > 0 (0: the model's)
  int frame_skip = 1;               // mj_steps per control step
  std::string integrator;           // "", "euler", "rk4", "implicit" ("" keeps the model's)
  bool disable_contacts = false;
  std::vector<JointValue> start_qpos;  // overrides of qpos0 before noise
  double start_qpos_noise = 0.0;    // std of Gaussian noise added to every qpos coordinate
  double start_qvel_noise = 0.0;
  int settle_steps = 0;             // zero-control mj_steps after the start state is drawn (e.g. lying down)
  std::vector<FeatureSpec> features;
  /// The ground-truth reward, optional (a session answered by people needs none): a C++ function of the reward
  /// registry by name, or an expression declared in the task file (reward_expression.hpp); at most one of the two.
  std::string true_reward;
  RewardExpressionSpec true_reward_expression;
  int train_length = 100;           // control steps of a training rollout
  int eval_length = 200;            // control steps of an evaluation rollout
  int segment_length = 50;
  MppiSettings train_mppi;
  MppiSettings eval_mppi{512, 25, 0.75, 0.01, 16};
  double beta = kDefaultBeta;                    // HSBC surrogate sharpness for this task
  double bt_temperature = kDefaultBtTemperature;  // Bradley-Terry temperature for this task
  double eta = 0.75;                // disagreement threshold
  int random_rounds = 5;
  int segment_pairs_per_traj = 2;
  CameraSpec camera;                // for rendering only: not part of what a trajectory depends on
  /// This task's defaults for learners' settings, by section (a learner's name) and key, as text: e.g.
  /// learner_defaults["hsbc"]["patience"] = "0" for a robot whose members need longer training. They replace the
  /// learner's built-in defaults; a session's own settings (its `hsbc:` section, hsbc.patience=...) win over them.
  std::map<std::string, std::map<std::string, std::string>> learner_defaults;
  void validate() const;            // throws std::invalid_argument naming the field
};

/// A ground-truth reward r(x, u), bound to a model. Receives data after mj_forward and the applied control.
using TrueRewardFn = std::function<double(const mjData* d, const double* ctrl)>;
using TrueRewardFactory = std::function<TrueRewardFn(const mjModel* m)>;

/// Ground-truth rewards are C++ functions registered by name.
class RewardRegistry {
 public:
  static RewardRegistry& instance();
  void add(const std::string& name, TrueRewardFactory factory);
  bool has(const std::string& name) const;
  std::vector<std::string> names() const;
  /// Throws std::invalid_argument for an unknown name or a model that lacks what the reward needs.
  TrueRewardFn make(const std::string& name, const mjModel* m) const;

 private:
  RewardRegistry();
  std::map<std::string, TrueRewardFactory> factories_;
};

/// Raises MuJoCo's fatal errors as C++ exceptions (instead of exit()) and silences its warnings to a counter.
void install_mujoco_handlers();

struct MjModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, MjModelDeleter>;
using DataPtr = std::unique_ptr<mjData, MjDataDeleter>;

/// A task bound to its loaded model. Immutable after construction, so it can be shared by threads.
class Task {
 public:
  /// Loads and validates; throws std::invalid_argument naming the field or file that is wrong.
  explicit Task(const TaskSpec& spec);

  const TaskSpec& spec() const { return spec_; }
  const mjModel* model() const { return model_.get(); }
  int feature_dim() const { return feature_dim_; }
  int nu() const { return model_->nu; }
  int nq() const { return model_->nq; }
  int nv() const { return model_->nv; }
  bool has_true_reward() const { return static_cast<bool>(true_reward_); }
  /// The declared ground-truth reward, when the task file declares one (nullptr otherwise).
  const RewardExpression* declared_reward() const { return declared_reward_.get(); }
  std::vector<std::string> feature_names() const { return feature_names_; }
  /// How many features each entry of spec().features gives, in order (they follow one another in features()).
  const std::vector<int>& feature_entry_sizes() const { return feature_entry_sizes_; }

  DataPtr make_data() const;
  /// Draws a start state (qpos overrides + noise, settle steps) into d, then mj_forward.
  void reset(mjData* d, Rng& rng) const;
  /// One control step from the current state x_t with normalised action u_t in [-1,1]^nu (mapped to the
  /// actuators' ctrl ranges): writes the reward-input features of (x_t, u_t) to features_out (feature_dim
  /// floats) and the ground-truth reward to true_reward_out (both may be null), then steps frame_skip times.
  /// The kinematics of x_t are computed inside (mj_step1), so d needs no prior mj_forward. Returns false when
  /// the simulation went unstable (non-finite state or a MuJoCo bad qpos/qvel/qacc warning).
  bool step(mjData* d, const double* u, float* features_out, double* true_reward_out) const;
  /// Features / true reward of d with action u; d must hold fresh kinematics (after mj_forward or mj_step1).
  void features(const mjData* d, const double* u, float* out) const;
  double true_reward(const mjData* d, const double* u) const;
  /// Copies the full simulation state (time, qpos, qvel, act, warm start) from src to dst.
  void copy_state(const mjData* src, mjData* dst) const;

 private:
  struct Feature {
    int kind;
    std::vector<int> idx;  // qpos/qvel addresses, body ids, actuator ids, act and sensordata addresses
    double clip;
    double scale;
  };
  TaskSpec spec_;
  ModelPtr model_;
  std::vector<Feature> compiled_;
  std::vector<std::string> feature_names_;
  std::vector<int> feature_entry_sizes_;
  std::vector<double> ctrl_lo_, ctrl_hi_;
  int feature_dim_ = 0;
  TrueRewardFn true_reward_;
  std::shared_ptr<const RewardExpression> declared_reward_;
};

}  // namespace hsbc
