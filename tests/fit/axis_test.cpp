// Axis fitting: Gauss-map classification, cylinder and circle fits, sliding directions.
//
// The meshes are tessellated as CAD exporters write them (vertices exactly on the surface, flat facets), so
// a fit of the corner samples has no modelling error: the accuracy bounds below are the product's promise
// with a margin, and the test prints the worst error seen over its seeds.
#include "kx/fit/axis.h"
#include "kx/fit/diagnostics.h"
#include "shapes.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>

namespace {

using kx::fit::SurfaceKind;
using kxf::Mesh;
using kxf::Rng;

constexpr double kDeg = 180.0 / M_PI;

kx::fit::OrientedPoints samples(const Mesh& m) { return kx::fit::samples_from_triangles(m.V(), m.F(), m.all()); }

/// Angle between two lines, degrees (sign-blind), accurate for small angles.
double line_angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b))) * kDeg;
}

/// Distance of point p from the line through o along unit d.
double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  return (p - o).cross(d).norm();
}

/// A cylinder of the product's accuracy target in a random pose, with the truth.
struct PosedCylinder {
  Mesh mesh;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero(), axis = Eigen::Vector3d::UnitZ();  // a point of the axis, unit direction
  double radius = 0, length = 0;
  int segs = 0;
};

PosedCylinder random_cylinder(Rng& rng, double arc = 2 * M_PI, int rings = 1) {
  PosedCylinder c;
  c.radius = rng.uniform(5, 10);
  c.length = rng.uniform(20, 50);
  c.segs = rng.integer(64, 90);
  // A partial arc keeps the facet size of the full polygon.
  const int segs = arc < 2 * M_PI ? std::max(2, static_cast<int>(std::lround(c.segs * arc / (2 * M_PI)))) : c.segs;
  kxf::cylinder_side(c.mesh, c.radius, c.length, segs, rng.uniform(0, 2 * M_PI), arc, rings);
  const Eigen::Isometry3d T = rng.pose();
  c.mesh.transform(T);
  c.origin = T.translation();
  c.axis = T.linear().col(2);
  return c;
}

/// Worst errors of a group of fits against the truth.
struct Worst {
  double angle_deg = 0, offset = 0, radius_rel = 0;
  void add(const kx::fit::CylinderFit& f, const PosedCylinder& c) {
    angle_deg = std::max(angle_deg, line_angle_deg(f.direction, c.axis));
    offset = std::max(offset, line_distance(f.point, c.origin, c.axis));
    radius_rel = std::max(radius_rel, std::abs(f.radius - c.radius) / c.radius);
  }
  void print(const char* what) const {
    std::cout << "[fit] " << what << ": worst axis angle " << angle_deg << " deg, axis offset " << offset
              << " mm, radius error " << radius_rel << " relative\n";
  }
};

/// Rotates unit d by `deg` degrees about a random perpendicular.
Eigen::Vector3d tilt(Rng& rng, const Eigen::Vector3d& d, double deg) {
  const Eigen::Vector3d k = d.cross(rng.unit()).normalized();
  return Eigen::AngleAxisd(deg / kDeg, k) * d;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------
// Samples

TEST(Samples, CentroidAndCornersPerTriangle) {
  Mesh m;
  kxf::rectangle(m, {0, 0, 0}, {2, 0, 0}, {0, 3, 0}, 1, 1);  // two triangles, area 6, normal +z
  const auto s = samples(m);
  ASSERT_EQ(s.size(), 8u);
  double area = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR((s.n[i] - Eigen::Vector3d(0, 0, 1)).norm(), 0, 1e-15);
    if (!s.on_surface[i]) area += s.w[i];
  }
  EXPECT_DOUBLE_EQ(area, 6.0);
  EXPECT_EQ(s.on_surface[0], 0);  // centroid first, then the three corners at a third of the area each
  EXPECT_DOUBLE_EQ(s.w[1], s.w[0] / 3);
  EXPECT_EQ(s.p[1], m.v[0]);
  EXPECT_THROW(kx::fit::samples_from_triangles(m.V(), m.F(), {2}), kx::UsageError);
}

TEST(Samples, AppendKeepsTheSurfaceFlags) {
  Mesh m;
  kxf::rectangle(m, {0, 0, 0}, {2, 0, 0}, {0, 3, 0}, 1, 1);
  kx::fit::OrientedPoints all;
  kx::fit::OrientedPoints bare;  // no flags: all on the surface
  bare.p = {{0, 0, 0}};
  bare.n = {{0, 0, 1}};
  bare.w = {1};
  kx::fit::append(all, bare);
  EXPECT_TRUE(all.on_surface.empty());
  kx::fit::append(all, samples(m));
  ASSERT_EQ(all.size(), 9u);
  ASSERT_EQ(all.on_surface.size(), 9u);
  EXPECT_EQ(all.on_surface[0], 1);
  EXPECT_EQ(all.on_surface[1], 0);  // the first triangle's centroid
  EXPECT_EQ(all.on_surface[2], 1);
}

TEST(Samples, SkipsDegenerateTriangles) {
  Mesh m;
  kxf::sphere_zone(m, 1.0, 0, M_PI, 12, 6);  // the last stack's quads repeat the south pole
  const auto s = samples(m);
  EXPECT_LT(s.size(), 4 * m.f.size());
  for (const auto& n : s.n) EXPECT_NEAR(n.norm(), 1.0, 1e-12);
}

// ---------------------------------------------------------------------------------------------------------
// Gauss map

TEST(GaussMap, Plane) {
  Rng rng(11);
  Mesh m;
  kxf::rectangle(m, {0, 0, 0}, {30, 0, 0}, {0, 20, 0}, 6, 5);
  const Eigen::Isometry3d T = rng.pose();
  m.transform(T);
  const auto g = kx::fit::gauss_map(samples(m));
  EXPECT_EQ(g.kind, SurfaceKind::Plane) << kx::fit::to_string(g.kind);
  EXPECT_LT(line_angle_deg(g.direction, T.linear().col(2)), 1e-9);
  EXPECT_GT(g.direction.dot(T.linear().col(2)), 0);  // the mean normal keeps its sign
}

TEST(GaussMap, CylinderShaftHoleAndArc) {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    Rng rng(seed);
    PosedCylinder c = random_cylinder(rng);
    auto g = kx::fit::gauss_map(samples(c.mesh));
    ASSERT_EQ(g.kind, SurfaceKind::Cylinder) << kx::fit::to_string(g.kind);
    // Every side facet contains an axial edge, so its normal is exactly orthogonal to the axis.
    EXPECT_LT(line_angle_deg(g.direction, c.axis), 1e-9);
    EXPECT_NEAR(g.eigenvalues[0], 0, 1e-12);
    EXPECT_NEAR(g.arc_deg, 360, 1e-6);
  }
  // A hole: normals pointing at the axis.
  Rng rng(6);
  Mesh hole;
  kxf::cylinder_side(hole, 6, 30, 72, 0.3, 2 * M_PI, 2, /*outward=*/false);
  const Eigen::Isometry3d T = rng.pose();
  hole.transform(T);
  auto g = kx::fit::gauss_map(samples(hole));
  EXPECT_EQ(g.kind, SurfaceKind::Cylinder);
  EXPECT_LT(line_angle_deg(g.direction, T.linear().col(2)), 1e-9);
  // A 120-degree arc of 24 facets: the normals span 115 degrees, one facet spacing (5) is added back.
  Mesh arc;
  kxf::cylinder_side(arc, 8, 25, 24, 1.0, 2 * M_PI / 3);
  arc.transform(T);
  g = kx::fit::gauss_map(samples(arc));
  EXPECT_EQ(g.kind, SurfaceKind::Cylinder);
  EXPECT_NEAR(g.arc_deg, 120, 1e-6);
  // A 20-degree strip is, by the plane_spread threshold (about 28 degrees), a plane.
  Mesh strip;
  kxf::cylinder_side(strip, 8, 25, 4, 0.0, 20 / kDeg);
  EXPECT_EQ(kx::fit::gauss_map(samples(strip)).kind, SurfaceKind::Plane);
}

// A scan's estimated normals scatter about the surface's by several degrees (about 6 at 1 % noise, k = 16):
// a cylinder's then lie too far off their great circle, a plane's off their mean, for the facet thresholds.
// Told the normals' noise (variance along each tangent direction), the tests widen by what it alone spreads.
TEST(GaussMap, NoisyNormalsReadAsTheirSurfaceWhenTheNoiseIsGiven) {
  Rng rng(31);
  const Eigen::Isometry3d T = rng.pose();
  const double sigma = 6 / kDeg;  // radians, along each tangent direction
  auto noisy = [&](const Eigen::Vector3d& n) {
    const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
    return Eigen::Vector3d(n + sigma * rng.normal() * a + sigma * rng.normal() * b).normalized();
  };
  kx::fit::OrientedPoints cyl, flat;
  for (int i = 0; i < 4000; ++i) {
    const double t = 2 * M_PI * rng.u01();
    cyl.p.push_back(T * Eigen::Vector3d(5 * std::cos(t), 5 * std::sin(t), rng.uniform(0, 20)));
    cyl.n.push_back(noisy(T.linear() * Eigen::Vector3d(std::cos(t), std::sin(t), 0)));
    cyl.w.push_back(1);
    flat.p.push_back(T * Eigen::Vector3d(rng.uniform(0, 20), rng.uniform(0, 20), 0));
    flat.n.push_back(noisy(T.linear().col(2)));
    flat.w.push_back(1);
  }
  EXPECT_EQ(kx::fit::gauss_map(cyl).kind, SurfaceKind::Mixed);
  EXPECT_EQ(kx::fit::gauss_map(flat).kind, SurfaceKind::Mixed);
  kx::fit::GaussMapOptions go;
  go.normal_noise = sigma * sigma;
  const auto gc = kx::fit::gauss_map(cyl, go), gp = kx::fit::gauss_map(flat, go);
  ASSERT_EQ(gc.kind, SurfaceKind::Cylinder) << kx::fit::to_string(gc.kind);
  EXPECT_LT(line_angle_deg(gc.direction, T.linear().col(2)), 1.0);
  EXPECT_NEAR(gc.arc_deg, 360, 5);
  ASSERT_EQ(gp.kind, SurfaceKind::Plane) << kx::fit::to_string(gp.kind);
  EXPECT_LT(line_angle_deg(gp.direction, T.linear().col(2)), 1.0);
}

TEST(GaussMap, Sphere) {
  Rng rng(21);
  const Eigen::Isometry3d T = rng.pose();
  // A full sphere, a coarse one, and a socket's cap of 50 degrees half-angle.
  for (auto [segs, stacks, t1] : {std::tuple{48, 24, M_PI}, std::tuple{16, 8, M_PI}, std::tuple{48, 10, 50 / kDeg}}) {
    Mesh m;
    kxf::sphere_zone(m, 7.5, 0, t1, segs, stacks);
    m.transform(T);
    const auto g = kx::fit::gauss_map(samples(m));
    EXPECT_EQ(g.kind, SurfaceKind::Sphere) << segs << "x" << stacks << ": " << kx::fit::to_string(g.kind)
                                           << " l0 " << g.eigenvalues[0] << " spread " << g.radial_spread;
    // The centre is the point nearest the facet normals' lines: exact by symmetry for the closed sphere,
    // within a few percent of the radius for the cap (the corner samples sit off their facet's normal line).
    EXPECT_LT((g.centre - T.translation()).norm(), t1 == M_PI ? 1e-9 : 0.5);
  }
}

TEST(GaussMap, Mixed) {
  Rng rng(31);
  const Eigen::Isometry3d T = rng.pose();
  // A shaft with its end face: l0 = the face's share of the area (about 0.1), but no sphere.
  Mesh shaft;
  kxf::cylinder_side(shaft, 5, 20, 64);
  kxf::disc(shaft, 5, 20, 64, true);
  shaft.transform(T);
  auto g = kx::fit::gauss_map(samples(shaft));
  EXPECT_EQ(g.kind, SurfaceKind::Mixed) << kx::fit::to_string(g.kind) << " l0 " << g.eigenvalues[0];
  EXPECT_GT(g.eigenvalues[0], 0.05);
  // A box corner: three orthogonal faces, l = 1/3 each.
  Mesh corner;
  kxf::rectangle(corner, {0, 0, 0}, {10, 0, 0}, {0, 10, 0});
  kxf::rectangle(corner, {0, 0, 0}, {0, 10, 0}, {0, 0, 10});
  kxf::rectangle(corner, {0, 0, 0}, {0, 0, 10}, {10, 0, 0});
  corner.transform(T);
  g = kx::fit::gauss_map(samples(corner));
  EXPECT_EQ(g.kind, SurfaceKind::Mixed) << kx::fit::to_string(g.kind);
  EXPECT_NEAR(g.eigenvalues[0], 1.0 / 3, 1e-12);
  // Two opposite faces of a slot: one line of normals, neither a plane nor a cylinder.
  Mesh slot;
  kxf::rectangle(slot, {0, 0, 0}, {10, 0, 0}, {0, 10, 0});
  kxf::rectangle(slot, {0, 0, 3}, {0, 10, 0}, {10, 0, 0});
  slot.transform(T);
  g = kx::fit::gauss_map(samples(slot));
  EXPECT_EQ(g.kind, SurfaceKind::Mixed) << kx::fit::to_string(g.kind);
  EXPECT_NEAR(g.mean_normal_length, 0, 1e-12);
  EXPECT_EQ(kx::fit::gauss_map({}).kind, SurfaceKind::Mixed);
  EXPECT_EQ(kx::fit::to_string(SurfaceKind::Cylinder), "cylinder");
}

// ---------------------------------------------------------------------------------------------------------
// Cylinder

TEST(CylinderFit, CostGradientMatchesNumericDifferences) {
  // The analytic Jacobians of the costs the fits minimise, through the LineManifold's tangent space, against
  // ceres::GradientChecker's numeric ones: plain (scale 0) and under the Cauchy loss at scales below, near
  // and above the residuals (which are a few units here). 1e-7 relative is what Ridders' method resolves.
  Rng rng(41);
  for (int i = 0; i < 30; ++i) {
    std::vector<Eigen::Vector3d> pts;
    std::vector<Eigen::Vector2d> plane;
    for (int k = 0; k < 5; ++k) {
      pts.emplace_back(rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-10, 10));
      plane.emplace_back(rng.uniform(-5, 5), rng.uniform(-5, 5));
    }
    const Eigen::Vector3d o(rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-10, 10));
    const Eigen::Vector3d d = rng.unit();
    const double r = rng.uniform(1, 10);
    const Eigen::Vector2d c(rng.uniform(-5, 5), rng.uniform(-5, 5));
    const double rc = rng.uniform(1, 5);
    for (double scale : {0.0, 0.3, 3.0, 30.0}) {
      const auto a = kx::fit::check_cylinder_gradient(pts, o, d, r, scale);
      EXPECT_TRUE(a.ok) << "scale " << scale << "\n" << a.message;
      const auto b = kx::fit::check_circle_gradient(plane, c, rc, scale);
      EXPECT_TRUE(b.ok) << "scale " << scale << "\n" << b.message;
    }
  }
}

TEST(CylinderFit, CleanPolygonsInRandomPoses) {
  Worst worst, tilted;
  double worst_sigma = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    Rng rng(100 + seed);
    const PosedCylinder c = random_cylinder(rng);
    const auto s = samples(c.mesh);
    const auto g = kx::fit::gauss_map(s);
    auto f = kx::fit::fit_cylinder(s, g.direction);
    ASSERT_TRUE(f.ok) << f.reason;
    worst.add(f, c);
    worst_sigma = std::max(worst_sigma, f.direction_sigma_deg);
    EXPECT_TRUE(std::isfinite(f.direction_sigma_deg));
    EXPECT_LT(f.iterations, 100);
    // From a guess 5 degrees off (a poor Gauss map, a noisy mesh) the fit converges to the same axis.
    const Eigen::Vector3d guess = -tilt(rng, c.axis, 5.0);
    f = kx::fit::fit_cylinder(s, guess);
    ASSERT_TRUE(f.ok) << f.reason;
    EXPECT_GT(f.direction.dot(guess), 0);  // the direction keeps the guess's sense
    tilted.add(f, c);
  }
  worst.print("clean, guess from the Gauss map");
  tilted.print("clean, guess 5 deg off");
  std::cout << "[fit] clean: worst direction sigma " << worst_sigma << " deg\n";
  // The product promises 0.01 deg / 0.01 mm; on exact corner samples the fit must do ten times better.
  // What remains is round-off (about 1e-10 here), so these bounds hold with orders of magnitude to spare.
  for (const Worst& w : {worst, tilted}) {
    EXPECT_LT(w.angle_deg, 1e-3);
    EXPECT_LT(w.offset, 1e-3);
    EXPECT_LT(w.radius_rel, 1e-4);
  }
  // Clean data: the residual variance is round-off, so the sigma is tiny (and finite).
  EXPECT_LT(worst_sigma, 1e-6);
}

TEST(CylinderFit, CentroidsAloneSagButKeepTheAxis) {
  // Without the on-surface flags every position is fitted, the centroids inside the polygon: by symmetry
  // the axis is still exact, the radius comes out between the apothem and the circumradius.
  Rng rng(7);
  const PosedCylinder c = random_cylinder(rng);
  auto s = samples(c.mesh);
  s.on_surface.clear();
  const auto f = kx::fit::fit_cylinder(s, c.axis);
  ASSERT_TRUE(f.ok) << f.reason;
  EXPECT_LT(line_angle_deg(f.direction, c.axis), 1e-6);
  EXPECT_LT(f.radius, c.radius);
  EXPECT_GT(f.radius, c.radius * std::cos(M_PI / c.segs) - 1e-9);
}

TEST(CylinderFit, PartialArcs) {
  Worst arc120, dshaft;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    Rng rng(200 + seed);
    PosedCylinder c = random_cylinder(rng, 2 * M_PI / 3);
    auto s = samples(c.mesh);
    auto f = kx::fit::fit_cylinder(s, kx::fit::gauss_map(s).direction);
    ASSERT_TRUE(f.ok) << f.reason;
    arc120.add(f, c);
    // A D-shaft: 300 degrees of the circle and the flat (a chord at 0.87 r) in the sample set; the flat's
    // points are off the cylinder by up to 0.13 r and the Cauchy loss must set them aside.
    c = PosedCylinder{};
    c.radius = rng.uniform(5, 10);
    c.length = rng.uniform(20, 50);
    c.segs = rng.integer(64, 90);
    const int segs = static_cast<int>(std::lround(c.segs * 300.0 / 360.0));
    const double a0 = 30 / kDeg, a1 = a0 + 300 / kDeg;
    kxf::cylinder_side(c.mesh, c.radius, c.length, segs, a0, a1 - a0);
    const Eigen::Vector3d e0(c.radius * std::cos(a1), c.radius * std::sin(a1), 0);
    const Eigen::Vector3d e1(c.radius * std::cos(a0), c.radius * std::sin(a0), 0);
    kxf::rectangle(c.mesh, e0, e1 - e0, {0, 0, c.length}, 6, 4);
    const Eigen::Isometry3d T = rng.pose();
    c.mesh.transform(T);
    c.origin = T.translation();
    c.axis = T.linear().col(2);
    s = samples(c.mesh);
    f = kx::fit::fit_cylinder(s, tilt(rng, c.axis, 2.0));
    ASSERT_TRUE(f.ok) << f.reason;
    dshaft.add(f, c);
  }
  arc120.print("120-degree arcs");
  dshaft.print("D-shafts (300-degree arc + flat)");
  // Exact data over a third of the circle: still round-off only, as for the full polygon.
  EXPECT_LT(arc120.angle_deg, 1e-3);
  EXPECT_LT(arc120.offset, 1e-3);
  EXPECT_LT(arc120.radius_rel, 1e-4);
  // The promise for partial arcs is 0.01 deg; the flat's points near its edges are close to the circle and
  // are the only ones the loss cannot tell apart.
  EXPECT_LT(dshaft.angle_deg, 0.01);
  EXPECT_LT(dshaft.offset, 0.01);
}

TEST(CylinderFit, OutliersUnderTheCauchyLoss) {
  Worst robust, plain;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    Rng rng(300 + seed);
    const PosedCylinder c = random_cylinder(rng);
    auto s = samples(c.mesh);
    // 5 % of the samples displaced in a random direction by up to 1 mm.
    for (std::size_t i = 0; i < s.size(); ++i)
      if (rng.u01() < 0.05) s.p[i] += rng.uniform(0, 1) * rng.unit();
    auto f = kx::fit::fit_cylinder(s, kx::fit::gauss_map(s).direction);
    ASSERT_TRUE(f.ok) << f.reason;
    robust.add(f, c);
    EXPECT_LT(f.inliers, f.samples);
    // Plain least squares for comparison: a loss scale far above every residual.
    kx::fit::CylinderOptions ls;
    ls.loss_scale = 1e3;
    f = kx::fit::fit_cylinder(s, kx::fit::gauss_map(s).direction, ls);
    ASSERT_TRUE(f.ok) << f.reason;
    plain.add(f, c);
  }
  robust.print("5% outliers up to 1 mm, Cauchy");
  plain.print("5% outliers up to 1 mm, least squares");
  // The promise with outliers is 0.01 deg.
  EXPECT_LT(robust.angle_deg, 0.01);
  EXPECT_LT(robust.offset, 0.01);
  EXPECT_LT(robust.radius_rel, 1e-3);
  EXPECT_LT(robust.angle_deg, plain.angle_deg);
}

TEST(CylinderFit, SigmaGrowsWithNoiseAndIsCalibrated) {
  double clean_sigma = 0, worst_ratio = 0, worst_angle = 0, min_sigma = 1e9, sum_z2 = 0;
  constexpr int kSeeds = 100;
  for (std::uint64_t seed = 1; seed <= kSeeds; ++seed) {
    Rng rng(400 + seed);
    const PosedCylinder c = random_cylinder(rng, 2 * M_PI, 4);
    auto s = samples(c.mesh);
    auto f = kx::fit::fit_cylinder(s, c.axis);
    ASSERT_TRUE(f.ok) << f.reason;
    clean_sigma = std::max(clean_sigma, f.direction_sigma_deg);
    // Gaussian noise of 0.01 mm on every position.
    for (auto& p : s.p) p += 0.01 * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    f = kx::fit::fit_cylinder(s, c.axis);
    ASSERT_TRUE(f.ok) << f.reason;
    const double angle = line_angle_deg(f.direction, c.axis);
    worst_angle = std::max(worst_angle, angle);
    min_sigma = std::min(min_sigma, f.direction_sigma_deg);
    const double z = angle / f.direction_sigma_deg;
    worst_ratio = std::max(worst_ratio, z);
    sum_z2 += z * z;
    EXPECT_NEAR(f.rms, 0.01, 0.004);  // the radial part of the noise, less what the fit absorbs
  }
  const double mean_z2 = sum_z2 / kSeeds;
  std::cout << "[fit] noise 0.01 mm: worst angle " << worst_angle << " deg, smallest sigma " << min_sigma
            << " deg, worst error/sigma " << worst_ratio << ", mean (error/sigma)^2 " << mean_z2
            << ", clean sigma " << clean_sigma << " deg\n";
  EXPECT_LT(clean_sigma, 1e-6);
  EXPECT_GT(min_sigma, 100 * clean_sigma);
  // The direction error is 2-D; with sigma the root of the larger covariance eigenvalue, (error/sigma)^2
  // averages 2 when both are equal (a full circle), less otherwise. Over 100 seeds that mean has a standard
  // error of about 0.2: [1.2, 2.8] is 4 of them either way, and catches a sigma 20 % off.
  EXPECT_GT(mean_z2, 1.2);
  EXPECT_LT(mean_z2, 2.8);
  // Rayleigh tail: P(error > 4.5 sigma) = e^-10 per fit.
  EXPECT_LT(worst_ratio, 4.5);
  EXPECT_LT(worst_angle, 0.05);
}

TEST(CylinderFit, ReportsWhatItCannotFit) {
  kx::fit::OrientedPoints few;
  for (int i = 0; i < 4; ++i) {
    few.p.push_back({std::cos(i), std::sin(i), 0.0});
    few.n.push_back({std::cos(i), std::sin(i), 0.0});
    few.w.push_back(1);
  }
  auto f = kx::fit::fit_cylinder(few, {0, 0, 1});
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.reason.find("too few"), std::string::npos) << f.reason;
  // A flat patch: the radius runs away.
  Mesh flat;
  kxf::rectangle(flat, {0, 0, 0}, {20, 0, 0}, {0, 20, 0}, 8, 8);
  f = kx::fit::fit_cylinder(samples(flat), {1, 0, 0});
  EXPECT_FALSE(f.ok);
  EXPECT_FALSE(f.reason.empty());
  EXPECT_THROW(kx::fit::fit_cylinder(few, {0, 0, 0}), kx::UsageError);
  few.w.pop_back();
  EXPECT_THROW(kx::fit::fit_cylinder(few, {0, 0, 1}), kx::UsageError);
}

TEST(CylinderFit, TenThousandSamplesAreFast) {
  Rng rng(500);
  const PosedCylinder c = random_cylinder(rng, 2 * M_PI, 32);  // 64..90 x 32 x 2 triangles, 4 samples each
  const auto s = samples(c.mesh);
  ASSERT_GE(s.size(), 9000u);
  const auto t0 = std::chrono::steady_clock::now();
  const auto f = kx::fit::fit_cylinder(s, tilt(rng, c.axis, 1.0));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(f.ok) << f.reason;
  std::cout << "[fit] " << f.samples << " samples fitted in " << ms << " ms, " << f.iterations
            << " iterations\n";
  EXPECT_LT(line_angle_deg(f.direction, c.axis), 1e-3);
#ifdef NDEBUG
  EXPECT_LT(ms, 500);  // a generous bound against pathologies; the expected time is a few tens of ms
#endif
}

// ---------------------------------------------------------------------------------------------------------
// Circle

TEST(CircleFit, RimWithSlotsAndOutliers) {
  double worst_centre = 0, worst_radius = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    Rng rng(600 + seed);
    const double R = rng.uniform(10, 30);
    const int segs = 96;
    const Eigen::Isometry3d T = rng.pose();
    std::vector<Eigen::Vector3d> pts;
    // Rim vertices, less two slots (40 and 25 degrees wide).
    for (int i = 0; i < segs; ++i) {
      const double a = 2 * M_PI * i / segs, deg = a * kDeg;
      if ((deg > 50 && deg < 90) || (deg > 200 && deg < 225)) continue;
      pts.push_back(T * Eigen::Vector3d(R * std::cos(a), R * std::sin(a), 0));
    }
    const std::size_t rim = pts.size();
    // Bolt holes: 6 holes of 12 points at 0.7 R (72 points, 45 % of the whole), off the rim.
    for (int h = 0; h < 6; ++h) {
      const Eigen::Vector2d hc = 0.7 * R * Eigen::Vector2d(std::cos(h * M_PI / 3), std::sin(h * M_PI / 3));
      for (int i = 0; i < 12; ++i)
        pts.push_back(T * Eigen::Vector3d(hc.x() + 0.1 * R * std::cos(i * M_PI / 6),
                                          hc.y() + 0.1 * R * std::sin(i * M_PI / 6), 0));
    }
    const auto f = kx::fit::fit_circle(pts, T.linear().col(2));
    ASSERT_TRUE(f.ok) << f.reason;
    worst_centre = std::max(worst_centre, (f.centre - T.translation()).norm());
    worst_radius = std::max(worst_radius, std::abs(f.radius - R) / R);
    EXPECT_EQ(f.inliers, static_cast<int>(rim));
    // The widest slot drops the vertices strictly between 48.75 and 90 degrees, a gap of 41.25; one vertex
    // spacing (3.75) is added back.
    EXPECT_NEAR(f.arc_deg, 360 - 41.25 + 3.75, 1e-6);
  }
  std::cout << "[fit] circle with slots and bolt holes: worst centre " << worst_centre << " mm, radius "
            << worst_radius << " relative\n";
  // Exact rim vertices: round-off only.
  EXPECT_LT(worst_centre, 1e-6);
  EXPECT_LT(worst_radius, 1e-9);
}

TEST(CircleFit, NoisyArcWithOutliers) {
  Rng rng(700);
  const double R = 12;
  const Eigen::Isometry3d T = rng.pose();
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 400; ++i) {
    const double a = rng.uniform(0, 2 * M_PI / 3);  // a 120-degree arc
    const double r = R + 0.01 * rng.normal();
    pts.push_back(T * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.01 * rng.normal()));
  }
  for (int i = 0; i < 40; ++i)  // 10 % anywhere in the disc
    pts.push_back(T * Eigen::Vector3d(rng.uniform(-R, R), rng.uniform(-R, R), 0));
  const auto f = kx::fit::fit_circle(pts, T.linear().col(2));
  ASSERT_TRUE(f.ok) << f.reason;
  // 400 points of noise 0.01 over a third of the circle: the centre's standard error is about
  // 0.01 / sqrt(400) times a geometry factor of order 10 for a 120-degree arc, ~0.005; bound at 0.03.
  EXPECT_LT((f.centre - T.translation()).norm(), 0.03);
  EXPECT_NEAR(f.radius, R, 0.03);
  EXPECT_NEAR(f.rms, 0.01, 0.003);
  EXPECT_NEAR(f.arc_deg, 120, 3);
  EXPECT_GE(f.inliers, 390);
}

TEST(CircleFit, TooFewPoints) {
  const auto f = kx::fit::fit_circle({{1, 0, 0}, {0, 1, 0}, {-1, 0, 0}}, {0, 0, 1});
  EXPECT_FALSE(f.ok);
  EXPECT_FALSE(f.reason.empty());
  EXPECT_THROW(kx::fit::fit_circle({}, {0, 0, 0}), kx::UsageError);
}

// ---------------------------------------------------------------------------------------------------------
// Slide direction

TEST(SlideDirection, RectangularChannelAndV) {
  Rng rng(800);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Isometry3d T = rng.pose();
    const Eigen::Vector3d x(40, 0, 0);
    // A closed rectangular channel along x, 8 wide and 5 high, its faces looking inward: 4 plane normals.
    Mesh ch;
    kxf::rectangle(ch, {0, -4, 0}, x, {0, 8, 0}, 8, 2);      // floor, +z
    kxf::rectangle(ch, {0, 4, 5}, x, {0, -8, 0}, 8, 2);      // ceiling, -z
    kxf::rectangle(ch, {0, -4, 5}, x, {0, 0, -5}, 8, 2);     // wall y = -4, +y
    kxf::rectangle(ch, {0, 4, 0}, x, {0, 0, 5}, 8, 2);       // wall y = +4, -y
    ch.transform(T);
    auto d = kx::fit::slide_direction(samples(ch));
    ASSERT_TRUE(d.ok) << d.reason;
    EXPECT_EQ(d.planes, 4);
    EXPECT_LT(line_angle_deg(d.direction, T.linear().col(0)), 1e-9);
    EXPECT_LT(d.spread_deg, 1e-9);
    // A V groove: two faces at +-45 degrees.
    Mesh v;
    kxf::rectangle(v, {0, -5, 5}, x, {0, 5, -5}, 8, 2);
    kxf::rectangle(v, {0, 0, 0}, x, {0, 5, 5}, 8, 2);
    v.transform(T);
    d = kx::fit::slide_direction(samples(v));
    ASSERT_TRUE(d.ok) << d.reason;
    EXPECT_EQ(d.planes, 2);
    EXPECT_LT(line_angle_deg(d.direction, T.linear().col(0)), 1e-9);
  }
}

TEST(SlideDirection, OnePlaneOrThreeDoNotSlide) {
  Rng rng(801);
  const Eigen::Isometry3d T = rng.pose();
  Mesh one;
  kxf::rectangle(one, {0, 0, 0}, {10, 0, 0}, {0, 10, 0});
  one.transform(T);
  auto d = kx::fit::slide_direction(samples(one));
  EXPECT_FALSE(d.ok);
  EXPECT_FALSE(d.reason.empty());
  Mesh corner;
  kxf::rectangle(corner, {0, 0, 0}, {10, 0, 0}, {0, 10, 0});
  kxf::rectangle(corner, {0, 0, 0}, {0, 10, 0}, {0, 0, 10});
  kxf::rectangle(corner, {0, 0, 0}, {0, 0, 10}, {10, 0, 0});
  corner.transform(T);
  d = kx::fit::slide_direction(samples(corner));
  EXPECT_FALSE(d.ok);
  EXPECT_GT(d.spread_deg, 30);
}

namespace {

// A point cloud of a cylinder's side (radius r, length len, about z, then posed): n points, positions with
// Gaussian noise sigma_p per coordinate, normals the true radial ones turned by noise of sigma_n radians per
// component (renormalised); with `tilt_deg`, the normals of a cylinder whose axis is tilted that much about
// the local y axis (a biased normal source: normals that disagree with the positions).
kx::fit::OrientedPoints noisy_cylinder(Rng& rng, const Eigen::Isometry3d& T, double r, double len, int n, double sigma_p, double sigma_n,
                                       double tilt_deg = 0) {
  kx::fit::OrientedPoints s;
  s.fit_normals = true;
  for (int i = 0; i < n; ++i) {
    const double a = rng.uniform(0, 2 * M_PI), z = rng.uniform(0, len);
    const Eigen::Vector3d radial(std::cos(a), std::sin(a), 0);
    Eigen::Vector3d nrm = radial + sigma_n * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    nrm += std::tan(tilt_deg / kDeg) * std::cos(a) * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d p = r * radial + Eigen::Vector3d(0, 0, z) + sigma_p * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    s.p.push_back(T * p);
    s.n.push_back(T.linear() * nrm.normalized());
    s.w.push_back(1);
  }
  return s;
}

}  // namespace

TEST(CylinderFit, MeasuredNormalsSharpenTheAxisAndBiasedOnesAreRefused) {
  // 2000 points on a cylinder r = 5, length 20, position noise 0.05 (1 % of r). Position-only, the axis is
  // good to about sigma / (sqrt(n) len / sqrt(12)) = 1.9e-4 rad; the normals' axial components, at 0.002
  // rad noise, give it to about 0.002 / sqrt(n) = 4.5e-5 rad, so together about a quarter of the
  // position-only error. Measured over 10 poses, worst angles: 0.042 degrees position-only; with normals
  // of 0.01 rad noise (as informative as the positions) 0.034, with 0.002 rad 0.012.
  double worst_pos = 0, worst_both = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    Rng rng(900 + seed);
    const Eigen::Isometry3d T = rng.pose();
    const Eigen::Vector3d axis = T.linear().col(2);
    auto s = noisy_cylinder(rng, T, 5, 20, 2000, 0.05, 0.002);
    const auto both = kx::fit::fit_cylinder(s, tilt(rng, axis, 2.0));
    s.fit_normals = false;
    const auto pos = kx::fit::fit_cylinder(s, tilt(rng, axis, 2.0));
    ASSERT_TRUE(both.ok && pos.ok) << both.reason << pos.reason;
    EXPECT_TRUE(both.normals_used);
    EXPECT_FALSE(pos.normals_used);
    worst_pos = std::max(worst_pos, line_angle_deg(pos.direction, axis));
    worst_both = std::max(worst_both, line_angle_deg(both.direction, axis));
    EXPECT_NEAR(both.radius, 5, 0.01);
  }
  std::cout << "worst axis angle over 10 poses: positions " << worst_pos << " deg, positions and normals " << worst_both << " deg\n";
  EXPECT_LT(worst_both, 0.5 * worst_pos);
  // Normals of an axis 2 degrees off (a source that is biased, not noisy): the combined fit would move the
  // axis far beyond the position fit's uncertainty, so it is not kept.
  Rng rng(950);
  const Eigen::Isometry3d T = rng.pose();
  const auto biased = kx::fit::fit_cylinder(noisy_cylinder(rng, T, 5, 20, 2000, 0.05, 0.01, 2.0), T.linear().col(2));
  ASSERT_TRUE(biased.ok) << biased.reason;
  EXPECT_FALSE(biased.normals_used);
}
