// SDF output (kx/export/sdf.h) loaded by libsdformat itself (sdf::Root::Load): no error, and every joint's
// axis, origin and limits in the frames SDF means, resolved through the sdformat API in the model frame.
//
// Tolerances: sdformat resolves frames in double from shortest round-trip doubles; 1e-12 (m, unit-vector
// components, radians) leaves room for its pose composition.

#include "cases.h"
#include "kx/export/sdf.h"
#include "kx/export/tree.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <sdf/Joint.hh>
#include <sdf/JointAxis.hh>
#include <sdf/Link.hh>
#include <sdf/Model.hh>
#include <sdf/Root.hh>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

Vec3 v(const ignition::math::Vector3d& x) { return Vec3(x.X(), x.Y(), x.Z()); }

std::string errors_of(const sdf::Errors& e) {
  std::ostringstream o;
  for (const sdf::Error& x : e) o << x << "\n";
  return o.str();
}

TEST(Sdf, LoadsWithoutErrorAxesOriginsAndLimitsInTheModelFrame) {
  for (const kxt::ExportCase& c : kxt::export_cases()) {
    SCOPED_TRACE(c.name);
    const kx::RobotTree t = kx::build_robot_tree(c.model, c.assembly);
    kxt::TempDir tmp;
    const std::string path = fs::absolute(tmp.file("model.sdf")).string();
    kx::write_sdf(t, path);
    sdf::Root root;
    const sdf::Errors errors = root.Load(path);
    ASSERT_TRUE(errors.empty()) << errors_of(errors);
    const sdf::Model* model = root.Model();
    ASSERT_NE(model, nullptr);
    const double s = t.scale;
    // Every link at its frame origin with the tree's mass.
    for (std::size_t i = 1; i < t.links.size(); ++i) {
      const kx::TreeLink& tl = t.links[i];
      const sdf::Link* link = model->LinkByName(tl.name);
      ASSERT_NE(link, nullptr) << tl.name;
      ignition::math::Pose3d pose;
      EXPECT_TRUE(link->SemanticPose().Resolve(pose, "__model__").empty());
      EXPECT_LT((v(pose.Pos()) - tl.origin).norm(), 1e-12) << tl.name;
      EXPECT_NEAR(link->Inertial().MassMatrix().Mass(), tl.inertial.mass, 1e-12 * tl.inertial.mass) << tl.name;
    }
    for (const std::string& r : c.model.roots) {
      const sdf::Joint* j = model->JointByName("kinex_world__" + r);
      ASSERT_NE(j, nullptr) << r;
      EXPECT_EQ(j->Type(), sdf::JointType::FIXED);
      EXPECT_EQ(j->ParentLinkName(), "world");
    }
    for (const kx::ModelJoint& mj : c.model.joints) {
      SCOPED_TRACE(mj.name);
      struct Want {
        std::string name;
        sdf::JointType type;
        std::optional<kx::Limits> limits;
        double scale;
      };
      std::vector<Want> want;
      auto turn_type = [](const std::optional<kx::Limits>& l) {
        return l && (l->lower || l->upper) ? sdf::JointType::REVOLUTE : sdf::JointType::CONTINUOUS;
      };
      if (mj.type == kx::JointType::Revolute) want = {{mj.name, turn_type(mj.limits), mj.limits, 1}};
      else if (mj.type == kx::JointType::Prismatic) want = {{mj.name, sdf::JointType::PRISMATIC, mj.limits, s}};
      else if (mj.type == kx::JointType::Cylindrical)
        want = {{mj.name + "__slide", sdf::JointType::PRISMATIC, mj.limits, s}, {mj.name + "__turn", turn_type(mj.turn_limits), mj.turn_limits, 1}};
      else if (mj.type == kx::JointType::Spherical) want = {{mj.name, sdf::JointType::BALL, std::nullopt, 1}};
      else want = {{mj.name + "__turn", sdf::JointType::CONTINUOUS, std::nullopt, 1}};
      for (const Want& w : want) {
        const sdf::Joint* j = model->JointByName(w.name);
        ASSERT_NE(j, nullptr) << w.name;
        EXPECT_EQ(j->Type(), w.type) << w.name;
        // The joint frame (the child's) sits on the axis: its origin is the axis point.
        ignition::math::Pose3d pose;
        EXPECT_TRUE(j->SemanticPose().Resolve(pose, "__model__").empty());
        EXPECT_LT((v(pose.Pos()) - mj.point * s).norm(), 1e-12) << w.name;
        EXPECT_LT(pose.Rot().Euler().Length(), 1e-12) << w.name;
        if (w.type == sdf::JointType::BALL) continue;
        const sdf::JointAxis* axis = j->Axis(0);
        ASSERT_NE(axis, nullptr) << w.name;
        ignition::math::Vector3d xyz;
        EXPECT_TRUE(axis->ResolveXyz(xyz, "__model__").empty());
        EXPECT_LT((v(xyz) - mj.direction.normalized()).norm(), 1e-12) << w.name;
        if (w.type == sdf::JointType::REVOLUTE || w.type == sdf::JointType::PRISMATIC) {
          if (w.limits && w.limits->lower) {
            EXPECT_NEAR(axis->Lower(), *w.limits->lower * w.scale, 1e-12) << w.name;
          }
          if (w.limits && w.limits->upper) {
            EXPECT_NEAR(axis->Upper(), *w.limits->upper * w.scale, 1e-12) << w.name;
          }
          EXPECT_LT(axis->Lower(), axis->Upper());
          EXPECT_TRUE(std::isfinite(axis->Lower()) && std::abs(axis->Lower()) < 1e3) << w.name << ": a limit was written";
        }
      }
    }
  }
}

TEST(Sdf, NamesSdfReservesOrSharesBetweenLinksAndJointsAreMadeDistinct) {
  kx::Assembly a;
  kx::Model m;
  for (const char* n : {"world", "a::b", "__x__", "j"}) {
    a.parts.push_back(kxt::cube(n, 10, Vec3(20.0 * static_cast<double>(m.links.size()), 0, 0)));
    a.reports.emplace_back();
    m.links.push_back({n, {n}});
  }
  m.roots = {"world"};
  m.joints.push_back(kxt::joint_of("j", kx::JointType::Revolute, "world", "a::b", {15, 0, 0}, {0, 0, 1}));
  m.joints.push_back(kxt::joint_of("a::b", kx::JointType::Revolute, "a::b", "__x__", {35, 0, 0}, {0, 1, 0}));
  m.joints.push_back(kxt::joint_of("k", kx::JointType::Revolute, "__x__", "j", {55, 0, 0}, {1, 0, 0}));
  kxt::TempDir tmp;
  const std::string path = fs::absolute(tmp.file("odd.sdf")).string();
  kx::write_sdf(kx::build_robot_tree(m, a), path);
  sdf::Root root;
  const sdf::Errors errors = root.Load(path);
  ASSERT_TRUE(errors.empty()) << errors_of(errors);
  const sdf::Model* model = root.Model();
  ASSERT_NE(model, nullptr);
  EXPECT_EQ(model->LinkCount(), 4u);
  EXPECT_EQ(model->JointCount(), 4u);  // three revolute and the root's fixed joint
  EXPECT_NE(model->LinkByName("kx_world"), nullptr);
  EXPECT_NE(model->LinkByName("a__b"), nullptr);
  EXPECT_NE(model->LinkByName("kx___x__"), nullptr);
  EXPECT_NE(model->LinkByName("j"), nullptr);
  EXPECT_NE(model->JointByName("j_2"), nullptr);  // "j" is the link's
}

}  // namespace
