#include "hsbc_alignment/core/reward_expression.hpp"

#include <muParser.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <stdexcept>

namespace hsbc {

namespace {

enum Kind { kQpos, kQvel, kCtrl, kAct, kSensor, kXpos, kCom, kVel, kAngVel, kXmat, kSite, kGeom };

const char* kKinds = "qpos, qvel, ctrl, act, sensor, xpos, com, vel, angvel, xmat, site, geom";
const char* kNameChars = "0123456789_abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.";

double clip3(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
double hypot2(double x, double y) { return std::hypot(x, y); }
double atan2_(double y, double x) { return std::atan2(y, x); }
double pow2(double x, double y) { return std::pow(x, y); }

std::atomic<uint64_t> g_next_serial{1};
struct ThreadCache {
  uint64_t serial = 0;
  void* evaluator = nullptr;
};
thread_local ThreadCache t_cache;

bool is_name_start(char c) { return std::isalpha(static_cast<unsigned char>(c)) || c == '_'; }
bool is_name_char(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.'; }

// Position of the first whole identifier `name` in the expression (npos when not found).
size_t find_identifier(const std::string& expr, const std::string& name) {
  size_t i = 0;
  while (i < expr.size()) {
    if (is_name_start(expr[i]) && (i == 0 || !is_name_char(expr[i - 1]))) {
      size_t j = i;
      while (j < expr.size() && is_name_char(expr[j])) ++j;
      if (expr.compare(i, j - i, name) == 0 && j - i == name.size()) return i;
      i = j;
    } else {
      ++i;
    }
  }
  return std::string::npos;
}

// "where: what at position P\n  <expr>\n  ^"
std::string at(const std::string& expr, size_t pos) {
  if (pos == std::string::npos) return "";
  if (pos >= expr.size()) return " at the end of the expression (position " + std::to_string(expr.size()) + "): '" + expr + "'";
  return " at position " + std::to_string(pos) + "\n    " + expr + "\n    " + std::string(pos, ' ') + "^";
}

void setup_parser(mu::Parser& p, const RewardExpressionSpec& s) {
  p.DefineNameChars(kNameChars);
  p.DefineFun("clip", clip3);
  p.DefineFun("hypot", hypot2);
  p.DefineFun("atan2", atan2_);
  p.DefineFun("pow", pow2);
  if (!s.constants.count("pi") && !s.quantities.count("pi")) p.DefineConst("pi", 3.141592653589793238462643);
  if (!s.constants.count("e") && !s.quantities.count("e")) p.DefineConst("e", 2.718281828459045235360287);
  for (const auto& kv : s.constants) p.DefineConst(kv.first, kv.second);
}

// muParser's message without the position it appends to some (ours follows with a caret), and a name used as a
// function that is none said as such (muParser reports the parenthesis after it).
std::string parser_message(const mu::Parser::exception_type& e, const mu::Parser& p, const std::string& expr) {
  std::string msg = e.GetMsg();
  for (const char* tail : {" at expression position ", " at position "}) {
    const auto k = msg.rfind(tail);
    if (k != std::string::npos && msg.find_first_not_of("0123456789", k + std::strlen(tail)) == std::string::npos &&
        k + std::strlen(tail) < msg.size())
      msg.erase(k);
  }
  const auto pos = static_cast<size_t>(std::max(0, e.GetPos()));
  if (e.GetCode() == mu::ecUNEXPECTED_PARENS && pos < expr.size() && expr[pos] == '(') {
    size_t b = pos;
    while (b > 0 && expr[b - 1] == ' ') --b;
    size_t a = b;
    while (a > 0 && is_name_char(expr[a - 1])) --a;
    if (a < b && is_name_start(expr[a])) {
      std::string known;
      for (const auto& kv : p.GetFunDef()) known += (known.empty() ? "" : ", ") + kv.first;
      return "'" + expr.substr(a, b - a) + "' is not a function (functions: " + known + ")";
    }
  }
  return msg;
}

int axis_of(const std::string& a) { return a == "x" ? 0 : a == "y" ? 1 : a == "z" ? 2 : -1; }

}  // namespace

int activation_index(const mjModel* m, int a) {
  if (a < 0 || a >= m->nu || m->actuator_dyntype[a] == mjDYN_NONE) return -1;
  return a - (m->nu - m->na);
}

std::string no_activation_state(const std::string& actuator) {
  return "actuator '" + actuator + "' has no activation state (a muscle, or dyntype integrator or filter, has one)";
}

struct RewardExpression::Evaluator {
  mu::Parser parser;
  std::vector<double> slots;
};

RewardExpression::RewardExpression(const RewardExpressionSpec& spec, const mjModel* m, const std::string& field)
    : spec_(spec), m_(m), serial_(g_next_serial++) {
  const std::string where = field + ".expression";
  if (spec_.expression.find_first_not_of(" \t\n") == std::string::npos) throw std::invalid_argument(where + ": is empty");
  for (const auto& kv : spec_.constants) {
    if (!std::isfinite(kv.second)) throw std::invalid_argument(field + ".constants." + kv.first + ": must be finite");
    if (spec_.quantities.count(kv.first))
      throw std::invalid_argument(field + ".constants." + kv.first + ": is also a name under quantities");
  }
  std::map<std::string, std::string> used;  // name -> path
  {
    // first pass: every name the expression uses, through a variable factory
    mu::Parser p;
    std::deque<double> storage;
    try {
      setup_parser(p, spec_);
      for (const auto& kv : spec_.quantities) {
        if (kv.first.empty() || !is_name_start(kv.first[0]) ||
            !std::all_of(kv.first.begin(), kv.first.end(), is_name_char))
          throw std::invalid_argument(field + ".quantities: '" + kv.first +
                                      "' is not a valid name (letters, digits, '_' and '.', not starting with a digit)");
      }
      p.SetVarFactory(
          [](const char*, void* user) -> double* {
            auto* st = static_cast<std::deque<double>*>(user);
            st->push_back(0.0);
            return &st->back();
          },
          &storage);
      p.SetExpr(spec_.expression);
      for (const auto& kv : p.GetUsedVar()) used[kv.first] = "";
      p.Eval();  // the whole expression compiles (arguments, operators)
    } catch (const mu::Parser::exception_type& e) {
      throw std::invalid_argument(where + ": " + parser_message(e, p, spec_.expression) +
                                  at(spec_.expression, static_cast<size_t>(std::max(0, e.GetPos()))));
    }
  }
  for (auto& kv : used) {
    const auto alias = spec_.quantities.find(kv.first);
    const std::string path = alias != spec_.quantities.end() ? alias->second : kv.first;
    const std::string ctx = alias != spec_.quantities.end() ? field + ".quantities." + kv.first : where;
    try {
      Quantity q = resolve(path, ctx);
      q.slot = static_cast<int>(names_.size());
      q_.push_back(q);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(e.what() + at(spec_.expression, find_identifier(spec_.expression, kv.first)));
    }
    names_.push_back(kv.first);
    paths_.push_back(path);
  }
  std::stable_sort(q_.begin(), q_.end(), [](const Quantity& a, const Quantity& b) {
    return a.kind != b.kind ? a.kind < b.kind : a.id < b.id;
  });
  evaluator();  // compiles this thread's copy now: any remaining error shows at load time
}

RewardExpression::~RewardExpression() = default;

RewardExpression::Quantity RewardExpression::resolve(const std::string& path, const std::string& where) const {
  const mjModel* m = m_;
  auto fail = [&](const std::string& what) -> Quantity {
    throw std::invalid_argument(where + ": '" + path + "': " + what);
  };
  const auto dot = path.find('.');
  if (dot == std::string::npos)
    fail("unknown name: not a quantity (kind.name, e.g. qpos.hinge; kinds: " + std::string(kKinds) +
         "), a short name under quantities, or a constant");
  const std::string kind = path.substr(0, dot), rest = path.substr(dot + 1);
  // "name" or "name.suffix": the last component, when it is one of `suffixes`, and the name before it
  auto split_last = [&](std::string& name, std::string& last) {
    const auto d = rest.find_last_of('.');
    if (d == std::string::npos) return false;
    name = rest.substr(0, d), last = rest.substr(d + 1);
    return true;
  };
  auto index_of = [](const std::string& s, int n) {
    if (s.empty() || s.size() > 2 || !std::all_of(s.begin(), s.end(), ::isdigit)) return -1;
    const int k = std::stoi(s);
    return k < n ? k : -1;
  };
  Quantity q;
  if (kind == "qpos" || kind == "qvel") {
    const bool pos = kind == "qpos";
    q.kind = pos ? kQpos : kQvel;
    auto width = [&](int j) {
      const int t = m->jnt_type[j];
      return pos ? (t == mjJNT_FREE ? 7 : t == mjJNT_BALL ? 4 : 1) : (t == mjJNT_FREE ? 6 : t == mjJNT_BALL ? 3 : 1);
    };
    int j = mj_name2id(m, mjOBJ_JOINT, rest.c_str());
    int k = 0;
    if (j >= 0 && width(j) > 1)
      fail("joint '" + rest + "' has " + std::to_string(width(j)) + " coordinates: name one, e.g. " + path + ".0");
    if (j < 0) {
      std::string name, last;
      if (!split_last(name, last) || (j = mj_name2id(m, mjOBJ_JOINT, name.c_str())) < 0)
        fail("no joint named '" + rest + "' in the model");
      k = index_of(last, width(j));
      if (k < 0) fail("joint '" + name + "' has coordinates 0.." + std::to_string(width(j) - 1));
    }
    q.id = (pos ? m->jnt_qposadr[j] : m->jnt_dofadr[j]) + k;
    return q;
  }
  if (kind == "ctrl") {
    q.kind = kCtrl;
    q.id = mj_name2id(m, mjOBJ_ACTUATOR, rest.c_str());
    if (q.id < 0) fail("no actuator named '" + rest + "' in the model");
    return q;
  }
  if (kind == "act") {
    q.kind = kAct;
    const int a = mj_name2id(m, mjOBJ_ACTUATOR, rest.c_str());
    if (a < 0) fail("no actuator named '" + rest + "' in the model");
    q.id = activation_index(m, a);
    if (q.id < 0) fail(no_activation_state(rest));
    return q;
  }
  if (kind == "sensor") {
    q.kind = kSensor;
    int s = mj_name2id(m, mjOBJ_SENSOR, rest.c_str());
    int k = 0;
    if (s >= 0 && m->sensor_dim[s] > 1)
      fail("sensor '" + rest + "' has " + std::to_string(m->sensor_dim[s]) + " values: name one, e.g. " + path + ".0");
    if (s < 0) {
      std::string name, last;
      if (!split_last(name, last) || (s = mj_name2id(m, mjOBJ_SENSOR, name.c_str())) < 0)
        fail("no sensor named '" + rest + "' in the model");
      k = index_of(last, m->sensor_dim[s]);
      if (k < 0) fail("sensor '" + name + "' has values 0.." + std::to_string(m->sensor_dim[s] - 1));
    }
    if (m->sensor_needstage[s] == mjSTAGE_ACC)
      fail("an acceleration-stage sensor: it is computed only after the reward is taken (use position or velocity "
           "sensors, or the quantities themselves)");
    q.id = m->sensor_adr[s] + k;
    return q;
  }
  if (kind == "xpos" || kind == "com" || kind == "vel" || kind == "angvel" || kind == "xmat" || kind == "site" ||
      kind == "geom") {
    std::string name, last;
    if (!split_last(name, last))
      fail(kind == "xmat" ? "expected xmat.<body>.<row><column>, e.g. xmat.torso.zz" : "expected " + kind + ".<name>.<x|y|z>");
    if (kind == "xmat") {
      if (last.size() != 2 || axis_of(last.substr(0, 1)) < 0 || axis_of(last.substr(1, 1)) < 0)
        fail("the entry must be two of x, y, z (row, column), e.g. xmat." + name + ".zz");
      q.index = 3 * axis_of(last.substr(0, 1)) + axis_of(last.substr(1, 1));
    } else {
      q.index = axis_of(last);
      if (q.index < 0) fail("the last part must be x, y or z");
    }
    const int type = kind == "site" ? mjOBJ_SITE : kind == "geom" ? mjOBJ_GEOM : mjOBJ_BODY;
    q.id = mj_name2id(m, type, name.c_str());
    if (q.id < 0) fail("no " + std::string(type == mjOBJ_SITE ? "site" : type == mjOBJ_GEOM ? "geom" : "body") + " named '" + name + "' in the model");
    q.kind = kind == "xpos" ? kXpos : kind == "com" ? kCom : kind == "vel" ? kVel : kind == "angvel" ? kAngVel
           : kind == "xmat" ? kXmat : kind == "site" ? kSite : kGeom;
    return q;
  }
  return fail("unknown quantity kind '" + kind + "' (" + kKinds + ")");
}

void RewardExpression::gather(const mjData* d, const double* u, double* slots) const {
  int vel_body = -1;
  mjtNum vel[6];
  for (const Quantity& q : q_) {
    double v = 0;
    switch (q.kind) {
      case kQpos: v = d->qpos[q.id]; break;
      case kQvel: v = d->qvel[q.id]; break;
      case kCtrl: v = u[q.id]; break;
      case kAct: v = d->act[q.id]; break;
      case kSensor: v = d->sensordata[q.id]; break;
      case kXpos: v = d->xpos[3 * q.id + q.index]; break;
      case kCom: v = d->xipos[3 * q.id + q.index]; break;
      case kVel:
      case kAngVel:
        if (vel_body != q.id) {  // world-frame velocity of the centre of mass: angular (3), linear (3)
          mj_objectVelocity(m_, d, mjOBJ_BODY, q.id, vel, 0);
          vel_body = q.id;
        }
        v = vel[(q.kind == kVel ? 3 : 0) + q.index];
        break;
      case kXmat: v = d->xmat[9 * q.id + q.index]; break;
      case kSite: v = d->site_xpos[3 * q.id + q.index]; break;
      case kGeom: v = d->geom_xpos[3 * q.id + q.index]; break;
    }
    slots[q.slot] = v;
  }
}

std::unique_ptr<RewardExpression::Evaluator> RewardExpression::make_evaluator() const {
  auto ev = std::make_unique<Evaluator>();
  setup_parser(ev->parser, spec_);
  ev->slots.assign(names_.size(), 0.0);
  for (size_t i = 0; i < names_.size(); ++i) ev->parser.DefineVar(names_[i], &ev->slots[i]);
  ev->parser.SetExpr(spec_.expression);
  ev->parser.Eval();  // turns the expression into bytecode once; later calls only run it
  return ev;
}

RewardExpression::Evaluator& RewardExpression::evaluator() const {
  if (t_cache.serial == serial_) return *static_cast<Evaluator*>(t_cache.evaluator);
  std::lock_guard<std::mutex> lk(mu_);
  auto& slot = evaluators_[std::this_thread::get_id()];
  if (!slot) slot = make_evaluator();
  t_cache.serial = serial_;
  t_cache.evaluator = slot.get();
  return *slot;
}

double RewardExpression::operator()(const mjData* d, const double* u) const {
  Evaluator& ev = evaluator();
  gather(d, u, ev.slots.data());
  return ev.parser.Eval();
}

std::vector<double> RewardExpression::values(const mjData* d, const double* u) const {
  std::vector<double> v(names_.size());
  gather(d, u, v.data());
  return v;
}

}  // namespace hsbc
