#include "kx/fit/axis.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace {

// A horn's outline: a rim of radius 10 over 290 degrees (a slot cuts the rest) holding 40 % of the
// points, and a hook of radius 4 elsewhere with the other 60 %, tilted plane.
TEST(FindCircles, RimUnderHalfThePointsIsFound) {
  const Eigen::Vector3d n = Eigen::Vector3d(1, 2, 3).normalized();
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u), c(5, -2, 7);
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k < 40; ++k) {
    const double a = (35 + 290.0 * k / 39) * std::numbers::pi / 180;
    pts.push_back(c + 10 * (std::cos(a) * u + std::sin(a) * v));
  }
  const Eigen::Vector3d hook = c + 14 * u;
  for (int k = 0; k < 60; ++k) {
    const double a = (200.0 * k / 59) * std::numbers::pi / 180;
    pts.push_back(hook + 4 * (std::cos(a) * u + std::sin(a) * v));
  }
  const auto found = kx::fit::find_circles(pts, n, 1e-3, 12, 3);
  ASSERT_GE(found.size(), 2u);
  bool rim = false, hook_found = false;
  for (const auto& f : found) {
    if (std::abs(f.radius - 10) < 1e-6) {
      rim = true;
      EXPECT_LT((f.centre - c).norm(), 1e-6);  // exact points: the fit is exact
      EXPECT_EQ(f.inliers, 40);
      EXPECT_NEAR(f.arc_deg, 290 + 290.0 / 39, 1e-6);  // coverage counts one median gap beyond the span
    }
    if (std::abs(f.radius - 4) < 1e-6) hook_found = true;
  }
  EXPECT_TRUE(rim);
  EXPECT_TRUE(hook_found);
}

TEST(FindCircles, BadArgumentsAndNoCircle) {
  std::vector<Eigen::Vector3d> line;
  for (int k = 0; k < 30; ++k) line.push_back({double(k), 0, 0});
  EXPECT_TRUE(kx::fit::find_circles(line, {0, 0, 1}, 1e-3).empty());
  EXPECT_THROW(kx::fit::find_circles(line, {0, 0, 0}, 1e-3), kx::UsageError);
  EXPECT_THROW(kx::fit::find_circles(line, {0, 0, 1}, 0), kx::UsageError);
}

}  // namespace
