#include "hsbc_alignment/core/task.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "hsbc_alignment/core/learner.hpp"

namespace hsbc {

namespace {

enum Kind { kQpos, kQvel, kSinCos, kCtrl, kAct, kBodyZ, kBodyVel, kBodyUpright, kSensor };

const std::vector<std::string> kFeatureTypes = {"qpos",   "qvel",     "sincos",       "ctrl",  "act",
                                                "body_z", "body_vel", "body_upright", "sensor"};

[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument(field + ": " + what);
}

void mujoco_error_handler(const char* msg) { throw std::runtime_error(std::string("MuJoCo error: ") + msg); }
void mujoco_warning_handler(const char*) {}  // counted in mjData::warning; reported by the callers

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

int joint_qpos_width(int type) {
  switch (type) {
    case mjJNT_FREE: return 7;
    case mjJNT_BALL: return 4;
    default: return 1;
  }
}
int joint_dof_width(int type) {
  switch (type) {
    case mjJNT_FREE: return 6;
    case mjJNT_BALL: return 3;
    default: return 1;
  }
}

// "name", "name[k]" or "name[a:b]" (either bound may be omitted) -> name and the range [a, b) within [0, width);
// `whose` and `unit` name them in errors ("joint" and "coordinate", "sensor" and "value").
void parse_slice(const std::string& item, const std::string& field, std::string& name, int& a, int& b, int width_of_name,
                 const std::string& whose = "joint", const std::string& unit = "coordinate") {
  const auto open = item.find('[');
  name = item.substr(0, open);
  a = 0;
  b = width_of_name;
  if (open == std::string::npos) return;
  const auto close = item.find(']', open);
  const auto colon = item.find(':', open);
  if (close == std::string::npos || close != item.size() - 1)
    bad(field, "malformed " + unit + " slice '" + item + "' (expected name[a:b])");
  try {
    if (colon == std::string::npos || colon > close) {
      a = std::stoi(item.substr(open + 1, close - open - 1));
      b = a + 1;
    } else {
      const std::string sa = item.substr(open + 1, colon - open - 1), sb = item.substr(colon + 1, close - colon - 1);
      if (!sa.empty()) a = std::stoi(sa);
      if (!sb.empty()) b = std::stoi(sb);
    }
  } catch (const std::exception&) {
    bad(field, "malformed " + unit + " slice '" + item + "'");
  }
  if (a < 0 || b > width_of_name || a >= b)
    bad(field, unit + " slice '" + item + "' out of range (the " + whose + " has " + std::to_string(width_of_name) + " " +
                   unit + (width_of_name == 1 ? ": [0:1])" : "s: [0:" + std::to_string(width_of_name) + "])"));
}

}  // namespace

void install_mujoco_handlers() {
  mju_user_error = mujoco_error_handler;
  mju_user_warning = mujoco_warning_handler;
}

void MppiSettings::validate(const std::string& prefix) const {
  if (samples < 1) bad(prefix + ".samples", "must be >= 1");
  if (horizon < 1) bad(prefix + ".horizon", "must be >= 1");
  if (!(sigma >= 0.0) || !std::isfinite(sigma)) bad(prefix + ".sigma", "must be finite and >= 0");
  if (!(lambda > 0.0) || !std::isfinite(lambda)) bad(prefix + ".lambda", "must be finite and > 0");
  if (samples_per_chunk < 1) bad(prefix + ".samples_per_chunk", "must be >= 1");
  if (method != "mppi" && method != "spline") bad(prefix + ".method", "unknown planner '" + method + "' (mppi, spline)");
  if (method == "spline" && (knots < 2 || knots > horizon))
    bad(prefix + ".knots", "must be in [2, horizon] (" + std::to_string(horizon) + ")");
}

void CameraSpec::validate() const {
  if (!lookat.empty() && lookat.size() != 3) bad("task.camera.lookat", "must hold 3 values (x, y, z)");
  for (double v : lookat)
    if (!std::isfinite(v)) bad("task.camera.lookat", "must be finite");
  if (distance && (!(*distance > 0) || !std::isfinite(*distance))) bad("task.camera.distance", "must be finite and > 0");
  if (azimuth && !std::isfinite(*azimuth)) bad("task.camera.azimuth", "must be finite");
  if (elevation && !(*elevation >= -90 && *elevation <= 90)) bad("task.camera.elevation", "must be in [-90, 90] degrees");
}

CameraSpec::View CameraSpec::view(const mjModel* m) const {
  mjvCamera c;
  mjv_defaultFreeCamera(m, &c);  // the model's framing, as MuJoCo's viewer opens it
  View v{{c.lookat[0], c.lookat[1], c.lookat[2]}, c.distance, c.azimuth, c.elevation};
  for (size_t i = 0; i < lookat.size() && i < 3; ++i) v.lookat[i] = lookat[i];
  if (distance) v.distance = *distance;
  if (azimuth) v.azimuth = *azimuth;
  if (elevation) v.elevation = *elevation;
  return v;
}

void TaskSpec::validate() const {
  camera.validate();
  if (name.empty()) bad("task.name", "must not be empty");
  if (model_file.empty()) bad("task.model_file", "must not be empty");
  if (!(timestep >= 0.0) || !std::isfinite(timestep)) bad("task.timestep", "must be finite and >= 0 (0 keeps the model's)");
  if (frame_skip < 1) bad("task.frame_skip", "must be >= 1");
  if (!integrator.empty() && integrator != "euler" && integrator != "rk4" && integrator != "implicit")
    bad("task.integrator", "unknown integrator '" + integrator + "' (euler, rk4, implicit)");
  if (!(start_qpos_noise >= 0.0) || !std::isfinite(start_qpos_noise)) bad("task.start.qpos_noise", "must be finite and >= 0");
  if (!(start_qvel_noise >= 0.0) || !std::isfinite(start_qvel_noise)) bad("task.start.qvel_noise", "must be finite and >= 0");
  if (settle_steps < 0) bad("task.start.settle_steps", "must be >= 0");
  if (features.empty()) bad("task.features", "at least one feature group is needed");
  for (size_t i = 0; i < features.size(); ++i) {
    const auto& f = features[i];
    const std::string field = "task.features[" + std::to_string(i) + "]";
    if (std::find(kFeatureTypes.begin(), kFeatureTypes.end(), f.type) == kFeatureTypes.end()) {
      std::string known;
      for (const auto& t : kFeatureTypes) known += (known.empty() ? "" : ", ") + t;
      bad(field + ".type", "unknown feature '" + f.type + "' (known: " + known + ")");
    }
    if (!(f.clip >= 0.0) || !std::isfinite(f.clip)) bad(field + ".clip", "must be finite and >= 0 (0 = no clipping)");
    if (f.clip > 0 && f.type != "qvel" && f.type != "body_vel" && f.type != "sensor")
      bad(field + ".clip", "only qvel, body_vel and sensor features are clipped, not '" + f.type + "'");
    if (!(f.scale > 0.0) || !std::isfinite(f.scale)) bad(field + ".scale", "must be finite and > 0 (1 = as they are)");
    if (!f.exclude.empty() && f.type != "qpos" && f.type != "qvel")
      bad(field + ".exclude", "only qpos and qvel features take exclude, not '" + f.type + "'");
    std::set<std::string> seen;
    for (const auto& n : f.names)
      if (!seen.insert(n).second) bad(field + ".names", "'" + n + "' is listed twice");
    if ((f.type == "sincos" || f.type == "body_z" || f.type == "body_vel" || f.type == "body_upright") && f.names.empty())
      bad(field + ".names", "feature '" + f.type + "' needs at least one name");
  }
  if (!true_reward.empty() && !true_reward_expression.empty())
    bad("task.true_reward", "either the name of a registered reward or a declared expression, not both");
  if (segment_length < 2) bad("task.segment_length", "must be >= 2");
  if (train_length < segment_length) bad("task.train_length", "must be >= segment_length");
  if (eval_length < 1) bad("task.eval_length", "must be >= 1");
  train_mppi.validate("task.train_mppi");
  eval_mppi.validate("task.eval_mppi");
  if (!(beta > 0.0) || !std::isfinite(beta)) bad("task.beta", "must be finite and > 0");
  if (!(bt_temperature > 0.0) || !std::isfinite(bt_temperature)) bad("task.bt_temperature", "must be finite and > 0");
  if (!(eta >= 0.0 && eta <= 1.0)) bad("task.eta", "must be in [0, 1]");
  if (random_rounds < 0) bad("task.random_rounds", "must be >= 0");
  if (segment_pairs_per_traj < 1) bad("task.segment_pairs_per_traj", "must be >= 1");
  for (const auto& [section, params] : learner_defaults) {  // keys and types here; values against a session's context
    if (!find_learner(section))                              // in SessionConfig::validate
      bad("task.learner_defaults." + section, "not a registered learner (registered: " + learner_list() + ")");
    try {
      learner_settings(section, params);
    } catch (const std::invalid_argument& e) {  // "hsbc.patiance: unknown key ..."
      throw std::invalid_argument("task.learner_defaults." + std::string(e.what()));
    }
  }
}

Task::Task(const TaskSpec& spec) : spec_(spec) {
  spec_.validate();
  install_mujoco_handlers();
  {
    std::ifstream probe(spec_.model_file);
    if (!probe) bad("task.model_file", "cannot open '" + spec_.model_file + "'");
  }
  char err[1024] = {0};
  model_.reset(mj_loadXML(spec_.model_file.c_str(), nullptr, err, sizeof err));
  if (!model_) bad("task.model_file", "cannot load '" + spec_.model_file + "': " + err);
  mjModel* m = model_.get();
  if (m->nu < 1) bad("task.model_file", "'" + spec_.model_file + "' has no actuators");
  if (spec_.timestep > 0) m->opt.timestep = spec_.timestep;
  if (spec_.integrator == "euler") m->opt.integrator = mjINT_EULER;
  if (spec_.integrator == "rk4") m->opt.integrator = mjINT_RK4;
  if (spec_.integrator == "implicit") m->opt.integrator = mjINT_IMPLICIT;
  if (spec_.disable_contacts) m->opt.disableflags |= mjDSBL_CONTACT;

  for (int a = 0; a < m->nu; ++a) {
    if (m->actuator_ctrllimited[a]) {
      ctrl_lo_.push_back(m->actuator_ctrlrange[2 * a]);
      ctrl_hi_.push_back(m->actuator_ctrlrange[2 * a + 1]);
    } else {
      ctrl_lo_.push_back(-1.0);
      ctrl_hi_.push_back(1.0);
    }
  }

  auto joint_id = [&](const std::string& name, const std::string& field) {
    const int id = mj_name2id(m, mjOBJ_JOINT, name.c_str());
    if (id < 0) bad(field, "no joint named '" + name + "' in " + spec_.model_file);
    return id;
  };
  auto body_id = [&](const std::string& name, const std::string& field) {
    const int id = mj_name2id(m, mjOBJ_BODY, name.c_str());
    if (id < 0) bad(field, "no body named '" + name + "' in " + spec_.model_file);
    return id;
  };
  auto joint_name = [&](int j) {  // unnamed joints (allowed when a feature lists none) by their index
    const char* n = mj_id2name(m, mjOBJ_JOINT, j);
    return n && *n ? std::string(n) : "joint#" + std::to_string(j);
  };
  if (!spec_.camera.camera.empty() && mj_name2id(m, mjOBJ_CAMERA, spec_.camera.camera.c_str()) < 0)
    bad("task.camera.camera", "no camera named '" + spec_.camera.camera + "' in " + spec_.model_file +
                                  " (leave it out for the free camera)");
  if (!spec_.camera.track_body.empty()) body_id(spec_.camera.track_body, "task.camera.track_body");

  for (size_t i = 0; i < spec_.features.size(); ++i) {
    const auto& f = spec_.features[i];
    const std::string field = "task.features[" + std::to_string(i) + "].names";
    const size_t first = feature_names_.size();  // this entry's first feature
    Feature c;
    c.clip = f.clip;
    c.scale = f.scale;
    if (f.type == "qpos" || f.type == "qvel") {
      const bool pos = f.type == "qpos";
      c.kind = pos ? kQpos : kQvel;
      std::vector<int> excluded;
      for (const auto& ex : f.exclude) excluded.push_back(joint_id(ex, "task.features[" + std::to_string(i) + "].exclude"));
      // (joint, slice) per item: the named ones, or every joint by index (a model's joints need no names for this)
      std::vector<std::pair<int, std::string>> items;
      for (const auto& item : f.names) items.emplace_back(joint_id(item.substr(0, item.find('[')), field), item);
      if (f.names.empty())
        for (int j = 0; j < m->njnt; ++j) items.emplace_back(j, "");
      for (const auto& [j, item] : items) {
        if (std::find(excluded.begin(), excluded.end(), j) != excluded.end()) continue;
        const int width = pos ? joint_qpos_width(m->jnt_type[j]) : joint_dof_width(m->jnt_type[j]);
        std::string nm;
        int a0 = 0, b0 = width;
        if (!item.empty()) parse_slice(item, field, nm, a0, b0, width);
        const int adr = pos ? m->jnt_qposadr[j] : m->jnt_dofadr[j];
        for (int k = a0; k < b0; ++k) {
          c.idx.push_back(adr + k);
          feature_names_.push_back(f.type + ":" + joint_name(j) + (width > 1 ? "[" + std::to_string(k) + "]" : ""));
        }
      }
    } else if (f.type == "sincos") {
      c.kind = kSinCos;
      for (const auto& n : f.names) {
        const int j = joint_id(n, field);
        if (m->jnt_type[j] != mjJNT_HINGE) bad(field, "joint '" + n + "' is not a hinge (sincos needs hinges)");
        c.idx.push_back(m->jnt_qposadr[j]);
        feature_names_.push_back("sin:" + n);
        feature_names_.push_back("cos:" + n);
      }
    } else if (f.type == "ctrl") {
      c.kind = kCtrl;
      if (f.names.empty()) {
        for (int a = 0; a < m->nu; ++a) c.idx.push_back(a);
      } else {
        for (const auto& n : f.names) {
          const int a = mj_name2id(m, mjOBJ_ACTUATOR, n.c_str());
          if (a < 0) bad(field, "no actuator named '" + n + "' in " + spec_.model_file);
          c.idx.push_back(a);
        }
      }
      for (int a : c.idx) {
        const char* n = mj_id2name(m, mjOBJ_ACTUATOR, a);
        feature_names_.push_back(std::string("ctrl:") + (n ? n : std::to_string(a)));
      }
    } else if (f.type == "act") {
      c.kind = kAct;
      std::vector<int> actuators;
      for (const auto& n : f.names) {
        const int a = mj_name2id(m, mjOBJ_ACTUATOR, n.c_str());
        if (a < 0) bad(field, "no actuator named '" + n + "' in " + spec_.model_file);
        if (activation_index(m, a) < 0) bad(field, no_activation_state(n));
        actuators.push_back(a);
      }
      if (f.names.empty())
        for (int a = 0; a < m->nu; ++a)
          if (activation_index(m, a) >= 0) actuators.push_back(a);
      for (int a : actuators) {
        c.idx.push_back(activation_index(m, a));
        const char* n = mj_id2name(m, mjOBJ_ACTUATOR, a);
        feature_names_.push_back(std::string("act:") + (n && *n ? n : std::to_string(a)));
      }
    } else if (f.type == "sensor") {
      c.kind = kSensor;
      // (sensor, slice) per item: the named ones, or every sensor of the model
      std::vector<std::pair<int, std::string>> items;
      for (const auto& item : f.names) {
        const std::string nm = item.substr(0, item.find('['));
        const int s = mj_name2id(m, mjOBJ_SENSOR, nm.c_str());
        if (s < 0) bad(field, "no sensor named '" + nm + "' in " + spec_.model_file);
        items.emplace_back(s, item);
      }
      if (f.names.empty())
        for (int s = 0; s < m->nsensor; ++s) items.emplace_back(s, "");
      for (const auto& [s, item] : items) {
        const char* n = mj_id2name(m, mjOBJ_SENSOR, s);
        const std::string name = n && *n ? std::string(n) : "sensor#" + std::to_string(s);
        // features are taken after mj_step1: position- and velocity-stage sensors are fresh there, the others are not
        if (m->sensor_needstage[s] == mjSTAGE_ACC)
          bad(field, "sensor '" + name + "' is computed at the acceleration stage (touch, force, torque, "
                     "accelerometer, ...), after the features are taken: use position- or velocity-stage sensors" +
                     (f.names.empty() ? std::string(" and list them in names") : std::string()));
        const int width = m->sensor_dim[s];
        std::string nm;
        int a0 = 0, b0 = width;
        if (!item.empty()) parse_slice(item, field, nm, a0, b0, width, "sensor", "value");
        for (int k = a0; k < b0; ++k) {
          c.idx.push_back(m->sensor_adr[s] + k);
          feature_names_.push_back("sensor:" + name + (width > 1 ? "[" + std::to_string(k) + "]" : ""));
        }
      }
    } else {
      c.kind = f.type == "body_z" ? kBodyZ : f.type == "body_vel" ? kBodyVel : kBodyUpright;
      for (const auto& n : f.names) {
        c.idx.push_back(body_id(n, field));
        if (c.kind == kBodyVel) {
          for (const char* ax : {"x", "y", "z"}) feature_names_.push_back("vel_" + std::string(ax) + ":" + n);
        } else {
          feature_names_.push_back(f.type + ":" + n);
        }
      }
    }
    if (c.idx.empty()) bad(field, "feature group '" + f.type + "' selects nothing");
    compiled_.push_back(std::move(c));
    feature_entry_sizes_.push_back(static_cast<int>(feature_names_.size() - first));
  }
  feature_dim_ = static_cast<int>(feature_names_.size());

  for (size_t i = 0; i < spec_.start_qpos.size(); ++i) {
    const auto& jv = spec_.start_qpos[i];
    const std::string field = "task.start.qpos." + jv.joint;
    const int j = joint_id(jv.joint, field);
    if (static_cast<int>(jv.values.size()) != joint_qpos_width(m->jnt_type[j]))
      bad(field, "joint '" + jv.joint + "' takes " + std::to_string(joint_qpos_width(m->jnt_type[j])) +
                     (joint_qpos_width(m->jnt_type[j]) == 1 ? " value" : " values"));
    const bool ranged = m->jnt_limited[j] && (m->jnt_type[j] == mjJNT_HINGE || m->jnt_type[j] == mjJNT_SLIDE);
    if (ranged && (jv.values[0] < m->jnt_range[2 * j] || jv.values[0] > m->jnt_range[2 * j + 1]))
      bad(field, "joint '" + jv.joint + "': " + num(jv.values[0]) + " is outside its range [" +
                     num(m->jnt_range[2 * j]) + ", " + num(m->jnt_range[2 * j + 1]) +
                     (m->jnt_type[j] == mjJNT_HINGE ? "] (radians, whatever the model's angle unit)" : "]"));
  }

  if (!spec_.true_reward.empty()) true_reward_ = RewardRegistry::instance().make(spec_.true_reward, m);
  if (!spec_.true_reward_expression.empty()) {
    auto r = std::make_shared<const RewardExpression>(spec_.true_reward_expression, m, "task.true_reward");
    declared_reward_ = r;
    true_reward_ = [r](const mjData* d, const double* u) { return (*r)(d, u); };
  }
}

DataPtr Task::make_data() const {
  DataPtr d(mj_makeData(model_.get()));
  if (!d) throw std::runtime_error("mj_makeData failed for " + spec_.model_file);
  return d;
}

void Task::reset(mjData* d, Rng& rng) const {
  const mjModel* m = model_.get();
  mj_resetData(m, d);
  for (const auto& jv : spec_.start_qpos) {
    const int j = mj_name2id(m, mjOBJ_JOINT, jv.joint.c_str());
    for (size_t k = 0; k < jv.values.size(); ++k) d->qpos[m->jnt_qposadr[j] + k] = jv.values[k];
  }
  for (int i = 0; i < m->nq; ++i) d->qpos[i] += spec_.start_qpos_noise * rng.normal();
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = spec_.start_qvel_noise * rng.normal();
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] == mjJNT_FREE || m->jnt_type[j] == mjJNT_BALL) {
      const int adr = m->jnt_qposadr[j] + (m->jnt_type[j] == mjJNT_FREE ? 3 : 0);
      mju_normalize4(d->qpos + adr);
    }
  }
  mju_zero(d->ctrl, m->nu);
  for (int s = 0; s < spec_.settle_steps; ++s) mj_step(m, d);
  d->time = 0;
  mj_forward(m, d);
}

void Task::features(const mjData* d, const double* u, float* out) const {
  int o = 0;
  for (const auto& c : compiled_) {
    // scale 1 leaves every value bit for bit as it is
    auto put = [&](double v) { out[o++] = static_cast<float>(v * c.scale); };
    auto put_clipped = [&](double v) { put(c.clip > 0 ? std::clamp(v, -c.clip, c.clip) : v); };
    switch (c.kind) {
      case kQpos:
        for (int a : c.idx) put(d->qpos[a]);
        break;
      case kQvel:
        for (int a : c.idx) put_clipped(d->qvel[a]);
        break;
      case kSinCos:
        for (int a : c.idx) {
          put(std::sin(d->qpos[a]));
          put(std::cos(d->qpos[a]));
        }
        break;
      case kCtrl:
        for (int a : c.idx) put(u[a]);
        break;
      case kAct:
        for (int a : c.idx) put(d->act[a]);
        break;
      case kBodyZ:
        for (int b : c.idx) put(d->xipos[3 * b + 2]);
        break;
      case kBodyVel:
        for (int b : c.idx) {
          mjtNum vel[6];
          mj_objectVelocity(model_.get(), d, mjOBJ_BODY, b, vel, 0);
          for (int k = 0; k < 3; ++k) put_clipped(vel[3 + k]);
        }
        break;
      case kBodyUpright:
        for (int b : c.idx) put(d->xmat[9 * b + 8]);
        break;
      case kSensor:
        for (int a : c.idx) put_clipped(d->sensordata[a]);
        break;
    }
  }
}

double Task::true_reward(const mjData* d, const double* u) const {
  if (!true_reward_) throw std::logic_error("task '" + spec_.name + "' has no ground-truth reward");
  return true_reward_(d, u);
}

bool Task::step(mjData* d, const double* u, float* features_out, double* true_reward_out) const {
  const mjModel* m = model_.get();
  const int w0 = d->warning[mjWARN_BADQACC].number + d->warning[mjWARN_BADQVEL].number + d->warning[mjWARN_BADQPOS].number;
  for (int a = 0; a < m->nu; ++a) {
    const double ua = std::clamp(u[a], -1.0, 1.0);
    d->ctrl[a] = ctrl_lo_[a] + 0.5 * (ua + 1.0) * (ctrl_hi_[a] - ctrl_lo_[a]);
  }
  const bool split = m->opt.integrator != mjINT_RK4;
  if (split) {
    mj_step1(m, d);
  } else {
    mj_forward(m, d);
  }
  if (features_out) features(d, u, features_out);
  if (true_reward_out) *true_reward_out = true_reward_ ? true_reward_(d, u) : 0.0;
  if (split) {
    mj_step2(m, d);
  } else {
    mj_step(m, d);
  }
  for (int s = 1; s < spec_.frame_skip; ++s) mj_step(m, d);
  const int w1 = d->warning[mjWARN_BADQACC].number + d->warning[mjWARN_BADQVEL].number + d->warning[mjWARN_BADQPOS].number;
  if (w1 != w0) return false;
  for (int i = 0; i < m->nq; ++i)
    if (!std::isfinite(d->qpos[i])) return false;
  for (int i = 0; i < m->nv; ++i)
    if (!std::isfinite(d->qvel[i])) return false;
  return true;
}

void Task::copy_state(const mjData* src, mjData* dst) const {
  const mjModel* m = model_.get();
  dst->time = src->time;
  mju_copy(dst->qpos, src->qpos, m->nq);
  mju_copy(dst->qvel, src->qvel, m->nv);
  mju_copy(dst->act, src->act, m->na);
  mju_copy(dst->qacc_warmstart, src->qacc_warmstart, m->nv);
  mju_copy(dst->ctrl, src->ctrl, m->nu);
  for (int i = 0; i < mjNWARNING; ++i) dst->warning[i] = src->warning[i];
}

}  // namespace hsbc
