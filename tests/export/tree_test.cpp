// The robot tree (kx/export/tree.h): mass properties against closed-form solids, the convex-hull estimate
// for open and self-intersecting meshes, density and units, frames, limits, neighbours.
//
// Tolerances: the divergence-theorem sums over a dozen triangles of a box are exact to a few ulps
// (~1e-15 relative); the tree adds 1e-6 of the trace to each principal moment, so moments are compared at
// 4e-6 relative (three moments' worth of 1e-6 plus rounding) and everything else at 1e-12.

#include "kx/export/tree.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <string>

namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// A closed box of sides d, centred at c, turned by R (12 outward triangles).
kx::Part box(const std::string& name, const Vec3& d, const Vec3& c, const Mat3& R = Mat3::Identity()) {
  kx::Part p = kxt::cube(name, 1.0);
  for (Eigen::Index i = 0; i < p.V.rows(); ++i) {
    const Vec3 local = (p.V.row(i).transpose() - Vec3::Constant(0.5)).cwiseProduct(d);
    p.V.row(i) = (R * local + c).transpose();
  }
  return p;
}

/// Inertia tensor of a solid box of mass m and sides d about its centre, turned by R.
Mat3 box_inertia(double m, const Vec3& d, const Mat3& R) {
  const Vec3 s = d.cwiseProduct(d);
  const Vec3 diag = Vec3(s.y() + s.z(), s.x() + s.z(), s.x() + s.y()) * (m / 12);
  return R * diag.asDiagonal() * R.transpose();
}

struct One {
  kx::Assembly a;
  kx::Model m;
  explicit One(std::vector<kx::Part> parts, const std::string& units = "mm") {
    m.units = units;
    kx::ModelLink l{"body", {}};
    for (kx::Part& p : parts) {
      l.parts.push_back(p.name);
      m.parts.push_back({p.name, p.name + ".stl", static_cast<long>(p.F.rows()), -1});
      a.parts.push_back(std::move(p));
      a.reports.emplace_back();
    }
    m.links.push_back(l);
    m.roots.push_back("body");
  }
};

bool has(const std::vector<std::string>& w, const std::string& what) {
  return std::any_of(w.begin(), w.end(), [&](const std::string& s) { return s.find(what) != std::string::npos; });
}

void expect_tensor(const Mat3& got, const Mat3& want) {
  const double scale = want.trace();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(got(r, c), want(r, c), 4e-6 * scale) << r << "," << c;
}

TEST(Tree, TurnedBoxHasTheClosedFormMassCentreAndTensor) {
  const Mat3 R = (Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()) * Eigen::AngleAxisd(-0.3, Vec3::UnitX())).toRotationMatrix();
  const Vec3 d(40, 10, 20), c(5, -7, 12);  // mm
  One one({box("b", d, c, R)});
  const kx::RobotTree t = kx::build_robot_tree(one.m, one.a);
  ASSERT_EQ(t.links.size(), 2u);
  const kx::MassProperties& mp = t.links[1].inertial;
  const double mass = 40e-3 * 10e-3 * 20e-3 * 1000;  // 8e-6 m^3 of water
  EXPECT_EQ(mp.method, "mesh");
  EXPECT_NEAR(mp.volume, 8e-6, 1e-18);
  EXPECT_NEAR(mp.mass, mass, 1e-15);
  EXPECT_LT((mp.com - c * 1e-3).norm(), 1e-15);
  expect_tensor(mp.inertia, box_inertia(mass, d * 1e-3, R));
  EXPECT_TRUE(t.warnings.empty());
}

TEST(Tree, DensityAndUnitsScaleMassAndTensor) {
  const Vec3 d(2, 3, 4);
  One mm({box("b", d, Vec3::Zero())}, "mm"), in({box("b", d, Vec3::Zero())}, "in");
  kx::ExportOptions steel;
  steel.density = 7850;
  const kx::MassProperties a = kx::build_robot_tree(mm.m, mm.a, steel).links[1].inertial;
  const kx::MassProperties b = kx::build_robot_tree(in.m, in.a, steel).links[1].inertial;
  EXPECT_NEAR(a.mass, 24e-9 * 7850, 1e-15 * a.mass);
  const double k = 25.4;  // inches to mm
  EXPECT_NEAR(b.mass, a.mass * k * k * k, 1e-12 * b.mass);
  expect_tensor(b.inertia, a.inertia * std::pow(k, 5));
  for (const double bad : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
    kx::ExportOptions o;
    o.density = bad;
    EXPECT_THROW(kx::build_robot_tree(mm.m, mm.a, o), kx::UsageError) << bad;
  }
}

TEST(Tree, PartsOfALinkAddUp) {
  // Two boxes side by side in one link: the same as one box of both.
  One two({box("left", {10, 10, 10}, {-5, 0, 0}), box("right", {10, 10, 10}, {5, 0, 0})});
  const kx::MassProperties mp = kx::build_robot_tree(two.m, two.a).links[1].inertial;
  EXPECT_NEAR(mp.mass, 2e-3, 1e-15);
  EXPECT_LT(mp.com.norm(), 1e-15);
  expect_tensor(mp.inertia, box_inertia(2e-3, Vec3(20, 10, 10) * 1e-3, Mat3::Identity()));
}

TEST(Tree, OpenMeshWarnsAndTakesItsConvexHull) {
  kx::Part p = box("lid", {10, 20, 30}, {1, 2, 3});
  const kx::Faces all = p.F;
  p.F = all.topRows(10);  // two triangles (one face) missing: open
  One one({p});
  const kx::RobotTree t = kx::build_robot_tree(one.m, one.a);
  const kx::MassProperties& mp = t.links[1].inertial;
  EXPECT_EQ(mp.method, "hull");
  EXPECT_TRUE(has(t.warnings, "link 'body': part 'lid': mesh not closed (")) << (t.warnings.empty() ? "" : t.warnings[0]);
  EXPECT_TRUE(has(t.warnings, "mass properties from its convex hull"));
  // The hull of an open box's corners is the box.
  EXPECT_NEAR(mp.mass, 6e-6 * 1000, 1e-15);
  EXPECT_LT((mp.com - Vec3(1, 2, 3) * 1e-3).norm(), 1e-15);
  expect_tensor(mp.inertia, box_inertia(6e-3, Vec3(10, 20, 30) * 1e-3, Mat3::Identity()));
}

TEST(Tree, SelfIntersectingMeshWarnsAndTakesItsConvexHull) {
  // One part made of two closed 10 mm boxes, the second 0.5 mm above the first: its surface integrals
  // count the overlap twice (2000 mm^3), more than its convex hull holds (1050 mm^3).
  kx::Part a = box("twice", {10, 10, 10}, Vec3::Zero());
  const kx::Part b = box("copy", {10, 10, 10}, Vec3(0, 0, 0.5));
  kx::Part p = a;
  p.V.resize(a.V.rows() + b.V.rows(), 3);
  p.V << a.V, b.V;
  p.F.resize(a.F.rows() + b.F.rows(), 3);
  p.F << a.F, b.F.array() + static_cast<std::int32_t>(a.V.rows());
  One one({p});
  const kx::RobotTree t = kx::build_robot_tree(one.m, one.a);
  const kx::MassProperties& mp = t.links[1].inertial;
  EXPECT_TRUE(has(t.warnings, "mesh self-intersecting")) << (t.warnings.empty() ? "" : t.warnings[0]);
  EXPECT_EQ(mp.method, "hull");
  // The hull: 10 x 10 x 10.5 mm centred at z = 0.25 mm.
  EXPECT_NEAR(mp.mass, 1.05e-6 * 1000, 1e-15);
  EXPECT_LT((mp.com - Vec3(0, 0, 0.25e-3)).norm(), 1e-15);
}

TEST(Tree, InsideOutClosedMeshIsTheSameSolid) {
  kx::Part p = box("flipped", {10, 10, 10}, Vec3::Zero());
  p.F.col(1).swap(p.F.col(2));
  One one({p});
  const kx::RobotTree t = kx::build_robot_tree(one.m, one.a);
  EXPECT_EQ(t.links[1].inertial.method, "mesh");
  EXPECT_NEAR(t.links[1].inertial.mass, 1e-3, 1e-15);
  EXPECT_TRUE(t.warnings.empty());
}

TEST(Tree, GeneratorKindsHavePositiveMassEveryLinkAMeshAndFramesAtTheAxes) {
  for (const std::string& kind : kx::synth::kinds()) {
    SCOPED_TRACE(kind);
    kx::synth::Options o;
    o.seed = 5;
    o.resolution = 0.5;
    const kx::synth::Scene s = kx::synth::make(kind, o);
    const kx::RobotTree t = kx::build_robot_tree(s.truth, s.assembly);
    EXPECT_EQ(t.links[0].name, "kinex_world");
    EXPECT_EQ(t.links.size(), s.truth.links.size() + 1);
    for (std::size_t i = 1; i < t.links.size(); ++i) {
      const kx::TreeLink& l = t.links[i];
      EXPECT_GT(l.inertial.mass, 0) << l.name;
      EXPECT_EQ(l.inertial.method, "mesh") << l.name << ": the generator's parts are closed";
      EXPECT_FALSE(l.mesh_file.empty()) << l.name;
      ASSERT_TRUE(l.parent_joint.has_value()) << l.name;
      const kx::TreeJoint& j = t.joints[*l.parent_joint];
      EXPECT_EQ(j.child, i);
      // The frame origin composed from the joints is the link's origin.
      Vec3 o = Vec3::Zero();
      for (std::size_t x = i; x != 0; x = t.joints[*t.links[x].parent_joint].parent) o += t.joints[*t.links[x].parent_joint].xyz;
      EXPECT_LT((o - l.origin).norm(), 1e-12) << l.name;
      if (j.model_joint) {
        const kx::ModelJoint& mj = s.truth.joints[*j.model_joint];
        EXPECT_LT((l.origin - mj.point * t.scale).norm(), 1e-12) << l.name;
        if (mj.type != kx::JointType::Spherical) {
          EXPECT_LT((j.axis - mj.direction.normalized()).norm(), 1e-15);
        }
        if (j.kind == kx::TreeJointKind::Prismatic || j.kind == kx::TreeJointKind::Cylindrical) {
          EXPECT_TRUE(j.slide.has_value());
        }
      }
    }
    // Every joint (not left out) has a link pair among the neighbours: the pose as given touches.
    for (const kx::TreeJoint& j : t.joints) {
      if (!j.model_joint) continue;
      const auto pair = std::minmax(j.parent, j.child);
      EXPECT_NE(std::find(t.neighbours.begin(), t.neighbours.end(), std::pair<std::size_t, std::size_t>(pair.first, pair.second)),
                t.neighbours.end())
          << j.name;
    }
  }
}

TEST(Tree, LimitsInSiUnitsAndFreeTurnsStayFree) {
  kx::Assembly a;
  kx::Model m;
  for (const char* n : {"base", "arm", "slider"}) {
    a.parts.push_back(kxt::cube(n, 10));
    a.reports.emplace_back();
    m.links.push_back({n, {n}});
  }
  m.roots = {"base"};
  kx::ModelJoint turn;
  turn.name = "turn";
  turn.parent = "base";
  turn.child = "arm";
  turn.limits = kx::Limits{-0.5, 1.25};
  kx::ModelJoint slide = turn;
  slide.name = "slide";
  slide.type = kx::JointType::Prismatic;
  slide.child = "slider";
  slide.limits = kx::Limits{-3, std::nullopt};  // mm; upper not measured
  m.joints = {turn, slide};
  const kx::RobotTree t = kx::build_robot_tree(m, a);
  ASSERT_EQ(t.joints.size(), 3u);
  ASSERT_TRUE(t.joints[0].turn.has_value());
  EXPECT_EQ(*t.joints[0].turn, std::make_pair(-0.5, 1.25));
  ASSERT_TRUE(t.joints[1].slide.has_value());
  EXPECT_DOUBLE_EQ(t.joints[1].slide->first, -0.003);
  EXPECT_DOUBLE_EQ(t.joints[1].slide->second, std::sqrt(300.0) * 1e-3);  // the cubes' bounding-box diagonal
  EXPECT_TRUE(has(t.warnings, "joint 'slide': no measured travel in the positive direction"));
  m.joints[0].limits.reset();
  EXPECT_FALSE(kx::build_robot_tree(m, a).joints[0].turn.has_value());
}

}  // namespace
