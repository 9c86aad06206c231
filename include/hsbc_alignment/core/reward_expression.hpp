#pragma once
// Ground-truth rewards declared in a task's YAML: an expression (muParser syntax) over named quantities of the model,
// compiled once per task and evaluated without allocating, from any number of threads at once.
//
//   true_reward:
//     expression: "(cos(qpos.hinge) + 1) / 2 * exp(-qpos.slider^2)"
//     quantities: {th: qpos.hinge}      # optional short names (also for model names muParser cannot spell)
//     constants: {target: 0.5}          # optional named numbers
//
// Quantities (J a joint, B a body, S a site or sensor, G a geom, A an actuator; x|y|z a world axis):
//   qpos.J  qvel.J        joint position / velocity (a ball or free joint: qpos.J.0 .. qpos.J.6, qvel.J.0 .. qvel.J.5)
//   ctrl.A                the normalised action in [-1, 1] of actuator A
//   act.A                 the activation of actuator A (a muscle's, or one with dyntype integrator or filter)
//   sensor.S              a sensor's value (sensor.S.0, sensor.S.1, ... for a sensor of several values); sensors of
//                         the position and velocity stages only (acceleration-stage ones are computed after the
//                         reward is taken)
//   xpos.B.x              the body frame's world position        com.B.x   its centre of mass (world)
//   vel.B.x               linear velocity of its centre of mass  angvel.B.x  its angular velocity (world axes)
//   xmat.B.zx             an entry of its rotation matrix (row x|y|z, column x|y|z; xmat.B.zz is 1 when upright)
//   site.S.x  geom.G.x    world position of a site / a geom
// Functions: muParser's (sin cos tan asin acos atan sinh cosh tanh log ln log2 log10 exp sqrt abs sign rint, min max
// sum avg of any number of arguments, the operators + - * / ^ and comparisons, `c ? a : b`), plus clip(x, lo, hi),
// hypot(x, y), atan2(y, x), pow(x, y); constants pi and e (also muParser's _pi, _e).
#include <mujoco/mujoco.h>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace hsbc {

/// Where actuator `a`'s activation is in mjData::act, or -1 when it has none (dyntype none). MuJoCo 2.2 keeps the
/// activations of the last na actuators (its compiler refuses a stateful actuator before a stateless one).
int activation_index(const mjModel* m, int a);
/// The refusal of an actuator without one, as the task's features and declared rewards give it.
std::string no_activation_state(const std::string& actuator);

struct RewardExpressionSpec {
  std::string expression;
  std::map<std::string, std::string> quantities;  // short name -> quantity
  std::map<std::string, double> constants;
  bool empty() const { return expression.empty(); }
};

class RewardExpression {
 public:
  /// Compiles the expression for the model. Throws std::invalid_argument starting with `field` for a syntax error
  /// or an unknown quantity, naming it and its position in the expression.
  RewardExpression(const RewardExpressionSpec& spec, const mjModel* m, const std::string& field = "task.true_reward");
  ~RewardExpression();
  RewardExpression(const RewardExpression&) = delete;
  RewardExpression& operator=(const RewardExpression&) = delete;

  /// The reward of d (fresh kinematics and velocities: after mj_step1 or mj_forward) with normalised action u.
  double operator()(const mjData* d, const double* u) const;

  /// The variables the expression uses, in the order of values() (short names as written).
  const std::vector<std::string>& variables() const { return names_; }
  /// What each variable stands for ("qpos.hinge", ...), in the same order.
  const std::vector<std::string>& quantities() const { return paths_; }
  /// The variables' values at d, u (for diagnostics).
  std::vector<double> values(const mjData* d, const double* u) const;
  const std::string& expression() const { return spec_.expression; }

 private:
  struct Quantity {
    int kind = 0;
    int id = 0;     // joint qpos/qvel address, actuator, sensor address, body, site or geom
    int index = 0;  // axis / matrix entry
    int slot = 0;   // its variable's slot
  };
  struct Evaluator;
  Quantity resolve(const std::string& path, const std::string& where) const;
  void gather(const mjData* d, const double* u, double* slots) const;
  std::unique_ptr<Evaluator> make_evaluator() const;
  Evaluator& evaluator() const;

  RewardExpressionSpec spec_;
  const mjModel* m_;
  std::vector<std::string> names_, paths_;
  std::vector<Quantity> q_;  // sorted so that the velocities of one body are adjacent
  uint64_t serial_;          // tells this object's per-thread evaluators from another's
  mutable std::mutex mu_;
  mutable std::map<std::thread::id, std::unique_ptr<Evaluator>> evaluators_;
};

}  // namespace hsbc
