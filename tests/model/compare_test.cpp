#include "kx/model/compare.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace {

kx::ModelJoint joint(const std::string& parent, const std::string& child, const std::string& type, Eigen::Vector3d point,
                     Eigen::Vector3d dir, double radius) {
  kx::ModelJoint j;
  j.name = parent;
  j.name += "__";
  j.name += child;
  j.parent = parent;
  j.child = child;
  j.type = *kx::parse_joint_type(type);
  j.point = point;
  j.direction = dir.normalized();
  j.radius = radius;
  j.contact_parts = {parent, child};
  return j;
}

kx::Model two_joints() {
  kx::Model m;
  m.tolerance = 0.02;
  m.links = {{"base", {"base", "bolt"}}, {"arm", {"arm"}}, {"slider", {"slider"}}};
  m.joints.push_back(joint("base", "arm", "revolute", {0, 0, 0}, {0, 0, 1}, 5));
  m.joints.push_back(joint("arm", "slider", "prismatic", {10, 0, 0}, {1, 0, 0}, 0));
  return m;
}

TEST(Compare, IdenticalModelsMatch) {
  const kx::Model a = two_joints();
  const auto c = kx::compare(a, a, 0.1, 0.04);
  ASSERT_EQ(c.joints.size(), 2u);
  EXPECT_TRUE(c.all_within);
  EXPECT_DOUBLE_EQ(*c.joints[0].angle_deg, 0.0);
  EXPECT_DOUBLE_EQ(*c.joints[0].offset, 0.0);
  EXPECT_FALSE(c.joints[1].offset.has_value());  // prismatic: direction only
}

TEST(Compare, MeasuresAngleOffsetAndRadius) {
  const kx::Model a = two_joints();
  kx::Model b = a;
  // Tilt the revolute axis by 0.05 degrees about x, shift it 0.03 along y, radius 0.01 larger; the
  // reversed direction is the same axis.
  const double t = 0.05 * std::numbers::pi / 180;
  b.joints[0].direction = -Eigen::Vector3d(0, -std::sin(t), std::cos(t));
  b.joints[0].point = {0, 0.03, 0};
  b.joints[0].radius = 5.01;
  const auto c = kx::compare(a, b, 0.1, 0.04);
  EXPECT_NEAR(*c.joints[0].angle_deg, 0.05, 1e-9);
  // Distance of (0, 0.03, 0) from the z axis is 0.03; of the origin from the tilted line through it, 0.03 cos(t).
  EXPECT_NEAR(*c.joints[0].offset, 0.03, 1e-9);
  EXPECT_NEAR(*c.joints[0].radius_diff, 0.01, 1e-12);
  EXPECT_TRUE(c.all_within);
  EXPECT_FALSE(kx::compare(a, b, 0.04, 0.04).all_within);  // angle beyond 0.04 deg
  EXPECT_FALSE(kx::compare(a, b, 0.1, 0.02).all_within);   // offset beyond 0.02
}

TEST(Compare, MatchesByPartsNotByLinkNames) {
  const kx::Model a = two_joints();
  kx::Model b = a;
  // The other model named the base link after its bolt, and wrote the joint the other way round.
  b.links[0].name = "bolt";
  b.joints[0].parent = "arm";
  b.joints[0].child = "bolt";
  b.joints[0].name = "arm__bolt";
  std::swap(b.joints[0], b.joints[1]);
  const auto c = kx::compare(a, b, 0.1, 0.04);
  ASSERT_EQ(c.joints.size(), 2u);
  EXPECT_EQ(c.joints[0].name_b, "arm__bolt");
  EXPECT_TRUE(c.all_within);
}

TEST(Compare, TypeDifferenceAndMissingJointsFail) {
  const kx::Model a = two_joints();
  kx::Model b = a;
  b.joints[0].type = kx::JointType::Cylindrical;
  b.joints.pop_back();
  const auto c = kx::compare(a, b, 0.1, 0.04);
  ASSERT_EQ(c.joints.size(), 2u);
  EXPECT_TRUE(c.joints[0].matched);
  EXPECT_FALSE(c.joints[0].types_agree);
  EXPECT_FALSE(c.joints[1].matched);
  EXPECT_EQ(c.joints[1].name_a, "arm__slider");
  EXPECT_FALSE(c.all_within);
  EXPECT_NE(kx::comparison_table(c).find("only in a"), std::string::npos);
}

TEST(Compare, TableAndJsonSayTheModelsUnit) {
  kx::Model a = two_joints();
  const auto mm = kx::comparison_table(kx::compare(a, a, 0.1, 0.2632));
  EXPECT_NE(mm.find("match: limits 0.1 deg angle, 0.2632 mm offset"), std::string::npos) << mm;
  EXPECT_NE(mm.find("offset mm"), std::string::npos) << mm;
  EXPECT_EQ(mm.find(" in offset"), std::string::npos) << mm;
  a.units = std::string("in");
  const auto c = kx::compare(a, a, 0.1, 0.01);
  EXPECT_NE(kx::comparison_table(c).find("0.01 in offset"), std::string::npos);
  EXPECT_NE(kx::comparison_json(c).find("\"units\": \"in\""), std::string::npos);
}

TEST(Compare, DifferentUnitsAreRefused) {
  kx::Model a = two_joints(), b = two_joints();
  b.units = std::string(1, 'm');  // (GCC 12 warns falsely on assigning a short literal here)
  EXPECT_THROW(kx::compare(a, b, 0.1, 0.04), kx::InputError);
}

}  // namespace
