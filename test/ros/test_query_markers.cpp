// The query markers (the pending query replayed in rviz's 3D view), built without a master: one marker per shown
// geom (three per capsule), the geoms where MuJoCo's kinematics put them, the first copy on the left and the
// second on the right, looping with the shorter segment holding its last state, labels, the idle message, a
// refused query of another model, a tracked body's copies recentred, and every task of the package shown.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/ros/query_markers.hpp"

using hsbc_ros::QueryMarkers;
using visualization_msgs::Marker;
using visualization_msgs::MarkerArray;

namespace {
std::shared_ptr<hsbc::Task> task(const std::string& name) {
  return std::make_shared<hsbc::Task>(hsbc::load_task_file(std::string(HSBC_TEST_CONFIG_DIR) + "/tasks/" + name + ".yaml"));
}

// a segment of L steps whose state at step t is qpos(t, q) (q: nq values, zero)
template <class F>
hsbc::Segment segment(int nq, int L, F qpos) {
  hsbc::Segment s;
  s.features = Eigen::MatrixXf::Zero(1, L);
  s.qpos = Eigen::MatrixXd::Zero(nq, L);
  for (int t = 0; t < L; ++t) qpos(t, s.qpos.col(t).data());
  return s;
}

// cartpole: the cart at x = 0.5 + 0.1 t with the pole at 0.3 rad (4 steps); the cart at -0.5, pole down (6 steps)
hsbc::Query cartpole_query() {
  hsbc::Query q;
  q.id = 7;
  q.round = 3;
  q.first = segment(2, 4, [](int t, double* x) { x[0] = 0.5 + 0.1 * t, x[1] = 0.3; });
  q.second = segment(2, 6, [](int, double* x) { x[0] = -0.5, x[1] = M_PI; });
  return q;
}

const Marker* find(const MarkerArray& a, const std::string& ns, int id) {
  for (const auto& m : a.markers)
    if (m.ns == ns && m.id == id) return &m;
  return nullptr;
}

Eigen::Vector3d pos(const Marker& m) { return {m.pose.position.x, m.pose.position.y, m.pose.position.z}; }

int geom(const hsbc::Task& t, const char* name) { return mj_name2id(t.model(), mjOBJ_GEOM, name); }

// the pole's tip (capsule from the hinge at the cart, 1 m long): x + sin th, 0, 1 + cos th
Eigen::Vector3d pole_tip(double x, double th) { return {x + std::sin(th), 0, 1 + std::cos(th)}; }

// the capsule g's two caps (spheres), the one farther from `from` first
std::pair<Eigen::Vector3d, Eigen::Vector3d> caps(const MarkerArray& a, const std::string& ns, int g,
                                                 const Eigen::Vector3d& from) {
  const Marker* c1 = find(a, ns, 3 * g + 1);
  const Marker* c2 = find(a, ns, 3 * g + 2);
  if (!c1 || !c2) return {Eigen::Vector3d::Constant(1e9), Eigen::Vector3d::Constant(1e9)};
  Eigen::Vector3d p1 = pos(*c1), p2 = pos(*c2);
  if ((p1 - from).norm() < (p2 - from).norm()) std::swap(p1, p2);
  return {p1, p2};
}
}  // namespace

TEST(QueryMarkers, CartpoleGeomsArePlacedByKinematicsSideBySide) {
  const auto t = task("cartpole");
  QueryMarkers b(t, 20);
  ASSERT_NEAR(b.side().x(), 1, 1e-9) << "the fixed camera looks along +y: left to right is +x";
  EXPECT_FALSE(b.has_query());
  b.set_query(cartpole_query());
  ASSERT_TRUE(b.has_query());
  EXPECT_EQ(b.query_id(), 7);
  EXPECT_EQ(b.stride(), 1);  // dt 0.05 s at 20 fps
  EXPECT_EQ(b.frames(), 6);  // the longer segment's steps

  const MarkerArray a = b.markers(0);
  std::map<std::string, int> per_ns;
  for (const auto& m : a.markers) {
    ++per_ns[m.ns];
    EXPECT_EQ(m.header.frame_id, "world");
    EXPECT_EQ(m.action, Marker::ADD);
  }
  // rails and pole are capsules (a cylinder and two spheres each), the cart a box; the floor plane is a tile
  EXPECT_EQ(per_ns["first"], 10);
  EXPECT_EQ(per_ns["second"], 10);
  EXPECT_EQ(per_ns["ground"], 2);
  EXPECT_EQ(per_ns["labels"], 2);
  EXPECT_EQ(per_ns["title"], 1);
  EXPECT_EQ(a.markers.size(), 25u);

  // the copies sit along x, the first on the left, the pair centred, neither moved in y or z
  const Eigen::Vector3d o1 = b.offset(0), o2 = b.offset(1);
  EXPECT_LT(o1.x(), 0);
  EXPECT_NEAR(o1.x(), -o2.x(), 1e-9) << "both segments span the rails: the pair is symmetric";
  EXPECT_NEAR(o1.y(), 0, 1e-12);
  EXPECT_NEAR(o1.z(), 0, 1e-12);
  EXPECT_GT(o2.x() - o1.x(), 4.04) << "the rails (4.04 m with their caps) of the two copies overlap";
  double first_max = -1e9, second_min = 1e9;
  for (const auto& m : a.markers) {
    const double half = std::max({m.scale.x, m.scale.y, m.scale.z}) / 2;
    if (m.ns == "first") first_max = std::max(first_max, m.pose.position.x + half);
    if (m.ns == "second") second_min = std::min(second_min, m.pose.position.x - half);
  }
  EXPECT_LT(first_max, second_min) << "the two copies overlap";

  // the pole's tip and hinge (the capsule's caps) and the cart, where the kinematics put them, offset per copy
  const int pole = geom(*t, "pole_1"), cart = geom(*t, "cart");
  const Eigen::Vector3d hinge1(0.5, 0, 1), hinge2(-0.5, 0, 1);
  const auto ends1 = caps(a, "first", pole, hinge1 + o1), ends2 = caps(a, "second", pole, hinge2 + o2);
  EXPECT_LT((ends1.first - (pole_tip(0.5, 0.3) + o1)).norm(), 1e-9);
  EXPECT_LT((ends1.second - (hinge1 + o1)).norm(), 1e-9);
  EXPECT_LT((ends2.first - (pole_tip(-0.5, M_PI) + o2)).norm(), 1e-9);
  EXPECT_LT((ends2.second - (hinge2 + o2)).norm(), 1e-9);
  const Marker* cap = find(a, "first", 3 * pole + 1);
  ASSERT_TRUE(cap);
  EXPECT_EQ(cap->type, Marker::SPHERE);
  EXPECT_NEAR(cap->scale.x, 0.09, 1e-9);
  const Marker* rod = find(a, "first", 3 * pole);
  ASSERT_TRUE(rod);
  EXPECT_EQ(rod->type, Marker::CYLINDER);
  EXPECT_NEAR(rod->scale.z, 1.0, 1e-9);
  EXPECT_LT((pos(*rod) - ((pole_tip(0.5, 0.3) + Eigen::Vector3d(0.5, 0, 1)) / 2 + o1)).norm(), 1e-9);
  const Marker* box = find(a, "first", 3 * cart);
  ASSERT_TRUE(box);
  EXPECT_EQ(box->type, Marker::CUBE);
  EXPECT_NEAR(box->scale.x, 0.4, 1e-6);
  EXPECT_NEAR(box->scale.y, 0.3, 1e-6);
  EXPECT_NEAR(box->color.r, 0.7, 1e-6) << "the material's colour";
  EXPECT_NEAR(box->color.g, 0.5, 1e-6);
  EXPECT_NEAR(box->color.b, 0.3, 1e-6);

  // labels "1" above the first copy, "2" above the second; the title names the query and its round
  const Marker* l1 = find(a, "labels", 0);
  const Marker* l2 = find(a, "labels", 1);
  const Marker* title = find(a, "title", 0);
  ASSERT_TRUE(l1 && l2 && title);
  EXPECT_EQ(l1->type, Marker::TEXT_VIEW_FACING);
  EXPECT_EQ(l1->text, "1");
  EXPECT_EQ(l2->text, "2");
  EXPECT_LT(l1->pose.position.x, l2->pose.position.x);
  EXPECT_GT(l1->pose.position.z, 2.0) << "above the upright pole";
  EXPECT_NE(title->text.find("query 7"), std::string::npos) << title->text;
  EXPECT_NE(title->text.find("round 3"), std::string::npos) << title->text;
  // the ground tiles lie on the floor plane (z -0.05), under each copy
  const Marker* g1 = find(a, "ground", 0);
  ASSERT_TRUE(g1);
  EXPECT_NEAR(g1->pose.position.z + g1->scale.z / 2, -0.05, 1e-9);
  EXPECT_NEAR(g1->pose.position.x, o1.x(), 1e-9);
}

TEST(QueryMarkers, LoopsAndTheShorterSegmentHoldsItsLastState) {
  const auto t = task("cartpole");
  QueryMarkers b(t, 20);
  b.set_query(cartpole_query());
  const int pole = geom(*t, "pole_1");
  const Eigen::Vector3d o1 = b.offset(0);
  for (int frame : {2, 5, 6, 8}) {  // the first segment has 4 steps; 6 frames a loop
    const int step = std::min(frame % 6, 3);
    const Eigen::Vector3d hinge(0.5 + 0.1 * step, 0, 1);
    const Eigen::Vector3d tip = caps(b.markers(frame), "first", pole, hinge + o1).first;
    EXPECT_LT((tip - (pole_tip(0.5 + 0.1 * step, 0.3) + o1)).norm(), 1e-9) << "frame " << frame;
  }
  EXPECT_NE(find(b.markers(4), "title", 0)->text.find("step 5 / 6"), std::string::npos);
}

TEST(QueryMarkers, FixedSpacingAndStride) {
  const auto t = task("cartpole");
  QueryMarkers b(t, 10, 6.0, "map");  // 10 fps: a frame every 2 steps of 0.05 s
  b.set_query(cartpole_query());
  EXPECT_EQ(b.stride(), 2);
  EXPECT_EQ(b.frames(), 3);
  EXPECT_LT((b.offset(0) - Eigen::Vector3d(-3, 0, 0)).norm(), 1e-12);
  EXPECT_LT((b.offset(1) - Eigen::Vector3d(3, 0, 0)).norm(), 1e-12);
  const MarkerArray a = b.markers(1);
  EXPECT_EQ(a.markers[0].header.frame_id, "map");
  const Eigen::Vector3d o1(-3, 0, 0);
  const Eigen::Vector3d tip = caps(a, "first", geom(*t, "pole_1"), Eigen::Vector3d(0.7, 0, 1) + o1).first;
  EXPECT_LT((tip - (pole_tip(0.7, 0.3) + o1)).norm(), 1e-9) << "frame 1 is step 2";
  EXPECT_THROW(QueryMarkers(t, 0), std::invalid_argument);
  EXPECT_THROW(QueryMarkers(t, 20, -1), std::invalid_argument);
}

TEST(QueryMarkers, RefusesAQueryOfAnotherModelAndSaysWhenNoneIsPending) {
  const auto t = task("cartpole");
  QueryMarkers b(t, 20);
  hsbc::Query q = cartpole_query();
  q.second = segment(3, 4, [](int, double*) {});
  EXPECT_THROW(b.set_query(q), std::invalid_argument);
  EXPECT_FALSE(b.has_query());
  q.second = hsbc::Segment();  // no states at all (e.g. a dataset's query without them)
  EXPECT_THROW(b.set_query(q), std::invalid_argument);
  b.set_query(cartpole_query());
  EXPECT_TRUE(b.has_query());
  b.clear();
  EXPECT_FALSE(b.has_query());
  EXPECT_THROW(b.markers(0), std::logic_error);
  const MarkerArray idle = b.idle();
  ASSERT_EQ(idle.markers.size(), 2u);
  EXPECT_EQ(idle.markers[0].action, Marker::DELETEALL);
  EXPECT_EQ(idle.markers[1].type, Marker::TEXT_VIEW_FACING);
  EXPECT_EQ(idle.markers[1].text, "no query pending");
}

TEST(QueryMarkers, WalkerCopiesAreRecentredOnTheTrackedTorso) {
  const auto t = task("walker");  // the camera follows the torso, from azimuth 90: left to right is +x
  QueryMarkers b(t, 20);
  ASSERT_NEAR(b.side().x(), 1, 1e-9);
  const int nq = t->nq();
  hsbc::Query q;
  q.id = 1;
  // far apart along the floor: 40 m ahead walking on (0.05 m a step), and 3 m behind, standing
  q.first = segment(nq, 10, [](int s, double* x) { x[1] = 40 + 0.05 * s; });  // qpos[1]: rootx
  q.second = segment(nq, 10, [](int, double* x) { x[1] = -3; });
  b.set_query(q);
  const int torso = geom(*t, "torso");
  EXPECT_EQ(b.stride(), 2);  // dt 0.025 s at 20 fps
  EXPECT_EQ(b.frames(), 5);
  const MarkerArray a0 = b.markers(0), a4 = b.markers(4);
  const Marker* t1 = find(a0, "first", 3 * torso);
  const Marker* t2 = find(a0, "second", 3 * torso);
  ASSERT_TRUE(t1 && t2);
  EXPECT_NEAR(t1->pose.position.x, b.offset(0).x(), 1e-9) << "the torso starts at its copy's origin";
  EXPECT_NEAR(t2->pose.position.x, b.offset(1).x(), 1e-9);
  EXPECT_NEAR(t1->pose.position.z, 1.3, 1e-9);
  EXPECT_NEAR(find(a4, "first", 3 * torso)->pose.position.x, b.offset(0).x() + 0.4, 1e-9) << "and walks on (step 8)";
  EXPECT_LT(b.offset(0).x(), 0);
  EXPECT_GT(b.offset(1).x(), 0);
  EXPECT_LT(b.offset(1).x() - b.offset(0).x(), 5) << "the copies are side by side, not 43 m apart";
  for (int i = 0; i < 2; ++i) {  // each copy stands on its ground tile, on the floor plane (z 0)
    const Marker* tile = find(a0, "ground", i);
    ASSERT_TRUE(tile);
    EXPECT_LT(std::abs(tile->pose.position.x - b.offset(i).x()), tile->scale.x / 2) << i;
    EXPECT_NEAR(tile->pose.position.z + tile->scale.z / 2, 0, 1e-9) << i;
  }
}

TEST(QueryMarkers, EveryTaskIsShownWithFiniteMarkersOfPositiveSize) {
  for (const char* name : {"cartpole", "walker", "humanoid", "reacher"}) {
    const auto t = task(name);
    QueryMarkers b(t, 20);
    const int nq = t->nq();
    const mjModel* m = t->model();
    hsbc::Query q;  // both segments at the model's qpos0, the second with every coordinate nudged
    q.first = segment(nq, 3, [&](int, double* x) { std::copy(m->qpos0, m->qpos0 + nq, x); });
    q.second = segment(nq, 3, [&](int s, double* x) {
      for (int i = 0; i < nq; ++i) x[i] = m->qpos0[i] + 0.05 * s;
    });
    ASSERT_NO_THROW(b.set_query(q)) << name;
    const MarkerArray a = b.markers(1);
    int shown = 0;
    for (const auto& k : a.markers) {
      shown += k.ns == "first";
      EXPECT_TRUE(std::isfinite(k.pose.position.x) && std::isfinite(k.pose.position.y) && std::isfinite(k.pose.position.z))
          << name << " " << k.ns << " " << k.id;
      EXPECT_GT(k.scale.z, 0) << name << " " << k.ns << " " << k.id;
      if (k.type != Marker::TEXT_VIEW_FACING) {
        EXPECT_TRUE(k.scale.x > 0 && k.scale.y > 0) << name << " " << k.ns << " " << k.id;
      }
    }
    EXPECT_GT(shown, 2) << name;
    EXPECT_LT(b.offset(0).dot(b.side()), b.offset(1).dot(b.side())) << name;
  }
}
