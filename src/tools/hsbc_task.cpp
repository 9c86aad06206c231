// hsbc_task: writes a first task file for a model, and checks a task file before a session is run on it.
//   hsbc_task init MODEL.xml [--name NAME] [--out FILE]
//   hsbc_task check TASK [--seed S] [--steps N] [--clip FILE.gif|FILE.mp4]
// init writes (to FILE, or prints) a task file a session can run on as it is: the model's timestep, a frame skip
// for a control step of about 0.02 s, features of every joint and actuator (a floating base's height, uprightness
// and velocity in place of its position; the activations of muscles and other stateful actuators), a camera following
// a floating base or, for a model moving only in the x-y plane, looking down on it, and no ground-truth reward
// (people answer), each key commented.
// TASK is a name under config/tasks/ or a path to a task YAML. Loads the task and its model, then prints what a
// session will see: the model's size and timing, the actuators (the planner's actions), the reward-input features,
// the ground-truth reward (registered, declared or none) with its quantities, a start state's features and reward,
// the task's defaults for learners' settings, and N control steps of random actions (stable or not, the reward's
// range). --clip renders those steps as people's clips show them (the task's camera, 320x240, 20 frames a second),
// up to the step where the simulation went unstable if it did. Exits 1 with the reason when the file, the model, a
// feature, the reward or a learner setting is wrong.
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>
#include <memory>
#include <string>
#include <vector>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/rng.hpp"
#include "hsbc_alignment/core/task.hpp"
#include "hsbc_alignment/render/offscreen_renderer.hpp"

namespace {
void usage() {
  std::cerr << "usage: hsbc_task init MODEL.xml [--name NAME] [--out FILE]\n"
               "       hsbc_task check TASK [--seed S] [--steps N] [--clip FILE]\n"
               "  init: a first task file for the model (printed, or written to FILE)\n"
               "  TASK: a name under config/tasks/ (e.g. reacher) or a path to a task YAML\n"
               "  --clip FILE: the N random-action steps as a clip (.gif or .mp4), seen by the task's camera\n";
}
const char* integrator_name(int i) {
  switch (i) {
    case mjINT_EULER: return "Euler";
    case mjINT_RK4: return "RK4";
    default: return "implicit";
  }
}
constexpr float kLargeFeature = 100;  // check warns about features beyond +-this under random actions

std::string name_of(const mjModel* m, int type, int id) {
  const char* n = mj_id2name(m, type, id);
  return n && *n ? n : "#" + std::to_string(id);
}

// A YAML double-quoted scalar (an MJCF name may hold any character).
std::string quoted(const std::string& v) {
  std::string q = "\"";
  for (char c : v) q += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
  return q + "\"";
}

// hsbc_task init: the task file's text for the model at `model_path`, which the file names as `model_ref`.
std::string init_task(const std::string& model_path, const std::string& model_ref, const std::string& name) {
  char error[1000] = "";
  mjModel* m = mj_loadXML(model_path.c_str(), nullptr, error, sizeof(error));
  if (!m) throw std::invalid_argument("cannot load the model '" + model_path + "': " + error);
  const hsbc::ModelPtr own(m);
  if (m->nu == 0) throw std::invalid_argument("the model '" + model_path + "' has no actuators: the planner acts through them");
  const double dt = m->opt.timestep;
  const int skip = std::max(1, static_cast<int>(std::lround(0.02 / dt)));
  const double step = dt * skip;
  std::vector<std::string> free_joints, free_bodies, unnamed_free;
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] != mjJNT_FREE) continue;
    const char* jn = mj_id2name(m, mjOBJ_JOINT, j);
    const char* bn = mj_id2name(m, mjOBJ_BODY, m->jnt_bodyid[j]);
    if (jn && *jn) free_joints.push_back(jn); else unnamed_free.push_back(name_of(m, mjOBJ_BODY, m->jnt_bodyid[j]));
    if (bn && *bn) free_bodies.push_back(bn);
  }
  // A model whose every joint is a hinge about the world's z axis or a slide within the x-y plane (a planar arm
  // such as the reacher) moves only in that plane: people see it best from above.
  bool planar = m->njnt > 0;
  {
    const hsbc::DataPtr d(mj_makeData(m));
    mj_forward(m, d.get());
    for (int j = 0; j < m->njnt && planar; ++j) {
      const double z = std::abs(d->xaxis[3 * j + 2]);
      planar = (m->jnt_type[j] == mjJNT_HINGE && z > 1 - 1e-6) || (m->jnt_type[j] == mjJNT_SLIDE && z < 1e-6);
    }
  }
  const auto list = [](const std::vector<std::string>& v) {
    std::string out;
    for (const auto& x : v) out += (out.empty() ? "" : ", ") + quoted(x);
    return "[" + out + "]";
  };
  const hsbc::TaskSpec defaults;  // the lengths a task file may leave out, written with their seconds
  std::ostringstream y;
  y << "# A first task file for " << model_path << ", written by hsbc_task init. Every key: docs/own_robot.md.\n"
    << "# Check it with `hsbc_task check FILE` (--clip check.gif films random steps as people will see them).\n"
    << "name: " << quoted(name) << "\n"
    << "model_file: " << quoted(model_ref) << "   # absolute, or relative to this file\n"
    << "frame_skip: " << skip << "   # mj_steps per control step: the model's timestep " << dt << " s x " << skip << " = "
    << step << " s\n"
    << "start: {qpos_noise: 0.01, qvel_noise: 0.01}   # the model's qpos0, each coordinate +- 0.01: rollouts differ\n"
    << "# what the learned reward sees\nfeatures:\n";
  if (free_joints.empty())
    y << "  - {type: qpos}              # every joint's coordinates\n";
  else
    y << "  - {type: qpos, exclude: " << list(free_joints) << "}   # every joint but the floating base's\n";
  for (const auto& b : unnamed_free)
    y << "  # the free joint of body " << b << " has no name: its position enters qpos (name it to exclude it)\n";
  y << "  - {type: qvel, clip: 10}     # every joint's velocity, clipped to +-10\n";
  if (!free_bodies.empty())
    y << "  - {type: body_z, names: " << list(free_bodies) << "}         # the floating base's height,\n"
      << "  - {type: body_upright, names: " << list(free_bodies) << "}   # how upright it is,\n"
      << "  - {type: body_vel, names: " << list(free_bodies) << ", clip: 10}   # and its velocity\n";
  y << "  - {type: ctrl}               # the actions\n";
  if (m->na > 0)
    y << "  - {type: act}                # the activations of the actuators that have one (muscles, ...)\n";
  y
    << "# No ground-truth reward: sessions are answered by people (learn.launch teacher:=none). To let a synthetic\n"
    << "# teacher answer (and to report the oracle and Pearson), declare one, e.g.\n"
    << "# true_reward: {expression: \"exp(-hypot(site.tip.x - site.goal.x, site.tip.y - site.goal.y))\"}\n"
    << "train_length: " << defaults.train_length << "     # control steps of a training rollout ("
    << defaults.train_length * step << " s)\n"
    << "eval_length: " << defaults.eval_length << "      # ... of the final evaluation rollout ("
    << defaults.eval_length * step << " s)\n"
    << "segment_length: " << defaults.segment_length << "    # ... of each of a query's two clips ("
    << defaults.segment_length * step << " s)\n";
  if (!free_bodies.empty())
    y << "camera: {track_body: " << quoted(free_bodies.front()) << "}   # people's clips follow the floating base\n";
  else if (planar)
    y << "camera: {elevation: -90}   # people's clips: every joint moves the model in the x-y plane, seen from above\n";
  else
    y << "# camera: {elevation: -90}   # people's clips; left out, the model is framed as MuJoCo's viewer opens it\n";
  return y.str();
}
// hsbc_task init MODEL [--name NAME] [--out FILE]
int run_init(int argc, char** argv) {
  std::string name, out;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--name" && i + 1 < argc) {
      name = argv[++i];
    } else if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else {
      std::cerr << "hsbc_task: unexpected argument '" << a << "'\n";
      usage();
      return 2;
    }
  }
  namespace fs = std::filesystem;
  const fs::path model = fs::absolute(argv[2]).lexically_normal();
  if (name.empty()) name = model.stem().string();
  std::string ref = model.string();
  if (!out.empty()) {  // relative to the file when the two share a folder below the root (a project moved whole)
    const fs::path dir = fs::absolute(out).parent_path().lexically_normal();
    const fs::path rel = model.lexically_relative(dir);
    int up = 0, depth = 0;
    for (const auto& part : rel) up += part == ".." ? 1 : 0;
    for (const auto& part : dir.relative_path()) depth += part.empty() ? 0 : 1;
    if (!rel.empty() && up < depth) ref = rel.string();
  }
  try {
    const std::string text = init_task(model.string(), ref, name);
    if (out.empty()) {
      std::cout << text;
    } else {
      if (fs::exists(out)) throw std::invalid_argument("'" + out + "' exists: not overwritten");
      std::ofstream f(out);
      f << text;
      if (!f) throw std::runtime_error("cannot write '" + out + "'");
      std::cout << "wrote " << out << ": check it with rosrun hsbc_alignment hsbc_task check " << out << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_task: error: " << e.what() << "\n";
    return 1;
  }
}
}  // namespace

int main(int argc, char** argv) {
  if (argc >= 3 && std::string(argv[1]) == "init") return run_init(argc, argv);
  if (argc < 3 || std::string(argv[1]) != "check") {
    usage();
    return argc >= 2 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") ? 0 : 2;
  }
  const std::string which = argv[2];
  uint64_t seed = 1;
  int steps = 200;
  std::string clip;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    try {
      if (a == "--seed" && i + 1 < argc) {
        seed = std::stoull(argv[++i]);
      } else if (a == "--steps" && i + 1 < argc) {
        steps = std::stoi(argv[++i]);
        if (steps < 0) throw std::invalid_argument("negative");
      } else if (a == "--clip" && i + 1 < argc) {
        clip = argv[++i];
        if (!hsbc::clip_format_known(clip)) {
          std::cerr << "hsbc_task: --clip needs a .gif or .mp4 file, not '" << clip << "'\n";
          return 2;
        }
      } else {
        std::cerr << "hsbc_task: unexpected argument '" << a << "'\n";
        usage();
        return 2;
      }
    } catch (const std::exception&) {
      std::cerr << "hsbc_task: " << a << " needs a number >= 0, not '" << argv[i] << "'\n";
      return 2;
    }
  }
  try {
    const std::string file = hsbc::resolve_task(which, hsbc::default_config_dir());
    const hsbc::TaskSpec spec = hsbc::load_task_file(file);
    const auto shared = std::make_shared<const hsbc::Task>(spec);
    const hsbc::Task& task = *shared;
    const mjModel* m = task.model();
    std::printf("task '%s' (%s)\n", spec.name.c_str(), file.c_str());
    std::printf("model %s: nq %d, nv %d, nu %d, %d bodies (besides the world), %d joints, %d sensors\n", spec.model_file.c_str(), m->nq, m->nv,
                m->nu, m->nbody - 1, m->njnt, m->nsensor);
    std::printf("timing: %.4g s x frame_skip %d = %.4g s a control step (%s%s); rollouts %d steps (train), %d (eval), "
                "segments of %d\n",
                m->opt.timestep, spec.frame_skip, m->opt.timestep * spec.frame_skip, integrator_name(m->opt.integrator),
                (m->opt.disableflags & mjDSBL_CONTACT) ? ", contacts off" : "", spec.train_length, spec.eval_length,
                spec.segment_length);
    std::printf("actuators (the planner's actions, each in [-1, 1], mapped linearly onto its ctrlrange: 0 is its middle):\n");
    for (int a = 0; a < m->nu; ++a) {
      const bool limited = m->actuator_ctrllimited[a];
      const int target = m->actuator_trnid[2 * a];
      std::string on;
      switch (m->actuator_trntype[a]) {
        case mjTRN_JOINT: on = "joint " + name_of(m, mjOBJ_JOINT, target); break;
        case mjTRN_JOINTINPARENT: on = "joint " + name_of(m, mjOBJ_JOINT, target) + " (in parent)"; break;
        case mjTRN_TENDON: on = "tendon " + name_of(m, mjOBJ_TENDON, target); break;
        case mjTRN_SLIDERCRANK: on = "slider-crank " + name_of(m, mjOBJ_SITE, target); break;
        case mjTRN_SITE: on = "site " + name_of(m, mjOBJ_SITE, target); break;
        default: on = "transmission"; break;
      }
      switch (m->actuator_dyntype[a]) {  // those with an activation state (act.A, the `act` features)
        case mjDYN_MUSCLE: on += ", muscle"; break;
        case mjDYN_FILTER: on += ", filter"; break;
        case mjDYN_INTEGRATOR: on += ", integrator"; break;
        case mjDYN_USER: on += ", user dynamics"; break;
        default: break;
      }
      std::printf("  %2d %-20s %-22s ctrlrange [%g, %g]%s\n", a, name_of(m, mjOBJ_ACTUATOR, a).c_str(), on.c_str(),
                  limited ? m->actuator_ctrlrange[2 * a] : -1.0, limited ? m->actuator_ctrlrange[2 * a + 1] : 1.0,
                  limited ? "" : " (not limited in the model: [-1, 1] is used)");
    }
    const auto names = task.feature_names();
    std::printf("features (the learned reward's input, %d):", task.feature_dim());
    for (size_t i = 0; i < names.size(); ++i) std::printf("%s%s", i % 6 == 0 ? "\n  " : ", ", names[i].c_str());
    std::printf("\n");

    hsbc::Rng rng(seed);
    auto d = task.make_data();
    task.reset(d.get(), rng);
    std::vector<double> u(task.nu(), 0.0);
    std::vector<float> f(task.feature_dim());
    task.features(d.get(), u.data(), f.data());
    std::printf("start state (seed %llu, zero action): features", static_cast<unsigned long long>(seed));
    for (float v : f) std::printf(" %.4g", v);
    std::printf("\n");
    if (!task.has_true_reward()) {
      std::printf("ground-truth reward: none. People answer, in a ROS session (roslaunch hsbc_alignment learn.launch "
                  "task:=%s teacher:=none); a synthetic teacher, the oracle and Pearson need one (task.true_reward)\n",
                  which.c_str());
    } else {
      if (const hsbc::RewardExpression* r = task.declared_reward()) {
        std::printf("ground-truth reward: declared: %s\n", r->expression().c_str());
        const auto vals = r->values(d.get(), u.data());
        for (size_t i = 0; i < vals.size(); ++i)
          std::printf("  %-24s = %-28s %.6g at the start\n", r->variables()[i].c_str(), r->quantities()[i].c_str(), vals[i]);
        for (const auto& [name, value] : spec.true_reward_expression.constants)
          std::printf("  %-24s = %-28.6g (a constant)\n", name.c_str(), value);
      } else {
        std::printf("ground-truth reward: registered C++ function '%s'\n", spec.true_reward.c_str());
      }
      const double r0 = task.true_reward(d.get(), u.data());
      std::printf("  reward at the start state: %.6g\n", r0);
      if (!std::isfinite(r0)) {
        std::fprintf(stderr, "hsbc_task: error: the reward is not finite at the start state (%g): check the expression "
                             "(a division by zero, sqrt or log of a negative)\n", r0);
        return 1;
      }
    }
    {  // the view of people's clips
      const hsbc::CameraSpec& c = spec.camera;
      const hsbc::CameraSpec::View v = c.view(m);
      if (!c.camera.empty())
        std::printf("clips' camera: the model's camera '%s'\n", c.camera.c_str());
      else if (!c.track_body.empty())
        std::printf("clips' camera: following body '%s' at distance %.3g, azimuth %.3g, elevation %.3g\n",
                    c.track_body.c_str(), v.distance, v.azimuth, v.elevation);
      else {
        const bool framed = c.lookat.empty() && !c.distance;  // where it looks from: the model's framing
        const char* whose = !framed ? ""
                            : c.azimuth || c.elevation ? " (lookat and distance: the model's framing)"
                                                       : " (the model's framing; task.camera sets a view)";
        std::printf("clips' camera: looking at [%.3g, %.3g, %.3g] from distance %.3g, azimuth %.3g, elevation %.3g%s\n",
                    v.lookat[0], v.lookat[1], v.lookat[2], v.distance, v.azimuth, v.elevation, whose);
      }
    }
    for (const auto& [section, params] : spec.learner_defaults)  // this task's learner settings
      for (const auto& [key, value] : params)
        std::printf("learner default: %s.%s = %s (a session's own setting wins)\n", section.c_str(), key.c_str(),
                    value.c_str());
    std::vector<double> states(d->qpos, d->qpos + m->nq);  // for --clip: qpos of every step, one after the other
    // Writes the clip of the states so far (when asked); false, with the reason on stderr, when it cannot.
    const auto write_states = [&]() {
      if (clip.empty()) return true;
      try {
        hsbc::Trajectory t;
        t.dt = m->opt.timestep * spec.frame_skip;
        const Eigen::Index T = static_cast<Eigen::Index>(states.size()) / m->nq;
        t.qpos = Eigen::Map<const Eigen::MatrixXd>(states.data(), m->nq, T);
        hsbc::OffscreenRenderer r(shared, 320, 240);
        const auto frames = hsbc::render_trajectory_frames(r, t, 20.0, "random actions");
        hsbc::write_clip(frames, 20.0, clip);
        std::printf("clip: %s (%zu frames, %ld control steps)\n", clip.c_str(), frames.size(), static_cast<long>(T - 1));
        return true;
      } catch (const std::exception& e) {
        std::fprintf(stderr, "hsbc_task: error: --clip %s: %s\n", clip.c_str(), e.what());
        return false;
      }
    };
    if (steps > 0) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0;
      int done = 0;
      bool stable = true;
      std::vector<float> flo = f, fhi = f;  // each feature's range over the steps
      for (; done < steps; ++done) {
        for (auto& a : u) a = rng.uniform(-1, 1);
        double r = 0;
        if (!task.step(d.get(), u.data(), f.data(), task.has_true_reward() ? &r : nullptr)) {
          stable = false;
          break;
        }
        if (!clip.empty()) states.insert(states.end(), d->qpos, d->qpos + m->nq);
        for (size_t i = 0; i < f.size(); ++i) {
          if (!std::isfinite(f[i])) stable = false;
          flo[i] = std::min(flo[i], f[i]), fhi[i] = std::max(fhi[i], f[i]);
        }
        if (task.has_true_reward()) {
          if (!std::isfinite(r)) {
            std::fprintf(stderr, "hsbc_task: error: random actions: the reward is not finite (%g) at control step %d\n",
                         r, done);
            return 1;
          }
          lo = std::min(lo, r), hi = std::max(hi, r), sum += r;
        }
        if (!stable) break;
      }
      if (!stable) {
        write_states();
        std::printf("random actions (seed %llu): the simulation went unstable at control step %d: check the model's "
                    "timestep, frame_skip and actuator gains\n",
                    static_cast<unsigned long long>(seed), done);
        return 1;
      }
      std::printf("random actions (seed %llu): %d control steps, stable", static_cast<unsigned long long>(seed), steps);
      if (task.has_true_reward()) std::printf("; reward min %.4g, mean %.4g, max %.4g", lo, sum / steps, hi);
      std::printf("\n");
      // Each entry's size over the steps, the figure a scale is chosen by (entries of very different sizes: the
      // reward networks take features as they are).
      std::printf("features over the random steps, each entry's largest |value|:");
      size_t at = 0;
      const auto& sizes = task.feature_entry_sizes();
      for (size_t e = 0; e < sizes.size(); ++e) {
        float big = 0;
        for (int k = 0; k < sizes[e]; ++k, ++at) big = std::max({big, std::abs(flo[at]), std::abs(fhi[at])});
        std::printf("%s [%zu] %s %.3g", e ? "," : "", e, spec.features[e].type.c_str(), big);
      }
      std::printf("\n");
      // Features worth a second look.
      std::string constant, large;
      for (size_t i = 0; i < f.size(); ++i) {
        if (fhi[i] - flo[i] <= 1e-6f * std::max(1.f, std::abs(fhi[i]))) constant += (constant.empty() ? "" : ", ") + names[i];
        const float big = std::max(std::abs(flo[i]), std::abs(fhi[i]));
        char v[32];
        std::snprintf(v, sizeof(v), " (%.3g)", big);
        if (big > kLargeFeature) large += (large.empty() ? "" : ", ") + names[i] + v;
      }
      if (!constant.empty())
        std::printf("warning: features constant over the random steps (they cannot tell states apart): %s\n",
                    constant.c_str());
      if (!large.empty())
        std::printf("warning: features beyond +-%g over the random steps (the reward networks take them as they are: "
                    "clip them or give them a scale): %s\n", kLargeFeature, large.c_str());
    }
    if (!write_states()) return 1;
    std::printf("ok: task '%s' is ready%s\n", spec.name.c_str(),
                task.has_true_reward() ? "" : " for sessions answered by people (a ROS session, teacher:=none)");
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "hsbc_task: error: " << e.what() << "\n";
    return 1;
  }
}
