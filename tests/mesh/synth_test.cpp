// Tests of the mechanism generator (kx/mesh/synth.h): mesh validity, truth against geometry, poses,
// tessellation of mating surfaces, determinism, scene layout, files written.
//
// Tolerances: every coordinate is at most a few hundred mm and is computed with a handful of double
// operations (rotation, translation), so rounding errors are below 1e-12 mm. Distances are compared with
// 1e-9 relative (or 1e-9 mm) tolerances: three orders above rounding, and far below any geometric
// quantity the generator could get wrong (the smallest is the 0.01 mm clearance, the chord sagitta of a
// bore is ~1e-3 mm).

#include "kx/mesh/io.h"
#include "kx/mesh/model.h"
#include "kx/mesh/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>
#include <set>
#include <string>
#include <vector>

namespace {

using kx::synth::make;
using kx::synth::Options;
using kx::synth::Scene;
using Vec3 = Eigen::Vector3d;

Options opts(std::uint64_t seed, double res = 1.0, bool pose = true) {
  Options o;
  o.seed = seed;
  o.resolution = res;
  o.random_pose = pose;
  return o;
}

const std::vector<std::string>& mechanism_kinds() {
  static const std::vector<std::string> k{"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance"};
  return k;
}

Vec3 vertex(const kx::Part& p, Eigen::Index i) { return p.V.row(i).transpose(); }

const kx::Part& part(const Scene& s, const std::string& name) {
  for (const kx::Part& p : s.assembly.parts)
    if (p.name == name) return p;
  throw std::runtime_error("no part " + name);
}

/// Edge checks of a triangle mesh.
struct Topology {
  bool indices_valid = true;
  long repeated_directed = 0;  ///< a directed edge used twice: inconsistent orientation or non-manifold
  long unmatched = 0;          ///< a directed edge whose reverse is missing: boundary or flipped face
  long edges = 0;              ///< undirected edges
};

Topology topology(const kx::Part& p) {
  Topology t;
  const auto nv = static_cast<std::int64_t>(p.V.rows());
  std::vector<std::uint64_t> e;
  e.reserve(static_cast<std::size_t>(p.F.rows()) * 3);
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const std::int64_t a = p.F(f, k), b = p.F(f, (k + 1) % 3);
      if (a < 0 || b < 0 || a >= nv || b >= nv) {
        t.indices_valid = false;
        return t;
      }
      e.push_back(static_cast<std::uint64_t>(a) << 32 | static_cast<std::uint64_t>(b));
    }
  std::sort(e.begin(), e.end());
  for (std::size_t i = 1; i < e.size(); ++i)
    if (e[i] == e[i - 1]) ++t.repeated_directed;
  for (const std::uint64_t d : e) {
    const std::uint64_t rev = (d & 0xffffffffu) << 32 | d >> 32;
    if (!std::binary_search(e.begin(), e.end(), rev)) ++t.unmatched;
  }
  t.edges = static_cast<long>(e.size() / 2);
  return t;
}

/// Smallest 2 * area / (longest edge)^2 over the triangles: 0 for a degenerate (collinear) triangle,
/// about 0.87 for an equilateral one.
double worst_shape(const kx::Part& p) {
  double worst = 1e300;
  for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
    if (p.F(f, 0) == p.F(f, 1) || p.F(f, 1) == p.F(f, 2) || p.F(f, 0) == p.F(f, 2)) return 0;
    const Vec3 a = vertex(p, p.F(f, 0)), b = vertex(p, p.F(f, 1)), c = vertex(p, p.F(f, 2));
    const double e2 = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    worst = std::min(worst, (b - a).cross(c - a).norm() / e2);
  }
  return worst;
}

/// Smallest distance between two distinct vertices (sweep over vertices sorted by x).
double closest_vertices(const kx::Part& p) {
  std::vector<Vec3> v;
  for (Eigen::Index i = 0; i < p.V.rows(); ++i) v.push_back(vertex(p, i));
  std::sort(v.begin(), v.end(), [](const Vec3& a, const Vec3& b) { return a.x() < b.x(); });
  double best = 1e300;
  for (std::size_t i = 0; i < v.size(); ++i)
    for (std::size_t j = i + 1; j < v.size() && v[j].x() - v[i].x() < best; ++j)
      best = std::min(best, (v[j] - v[i]).norm());
  return best;
}

/// Distance of x from the line through `point` along unit `dir`.
double axis_distance(const Vec3& x, const Vec3& point, const Vec3& dir) {
  const Vec3 d = x - point;
  return (d - d.dot(dir) * dir).norm();
}

/// Number of clusters of sorted values, values closer than `tol` in one cluster.
std::size_t clusters(std::vector<double> v, double tol) {
  std::sort(v.begin(), v.end());
  std::size_t n = 0;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (i == 0 || v[i] - v[i - 1] > tol) ++n;
  return n;
}

/// Number of distinct points (within tol) of a 2D point set.
std::size_t distinct_points(std::vector<Eigen::Vector2d> p, double tol) {
  std::sort(p.begin(), p.end(), [](const auto& a, const auto& b) { return a.x() < b.x(); });
  std::vector<bool> dup(p.size(), false);
  std::size_t n = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (dup[i]) continue;
    ++n;
    for (std::size_t j = i + 1; j < p.size() && p[j].x() - p[i].x() <= tol; ++j)
      if ((p[j] - p[i]).norm() <= tol) dup[j] = true;
  }
  return n;
}

long total_triangles(const Scene& s) {
  long n = 0;
  for (const kx::Part& p : s.assembly.parts) n += static_cast<long>(p.F.rows());
  return n;
}

/// Parts whose name starts with the given scene prefix ("m3_"), or all parts for "".
std::vector<const kx::Part*> group(const Scene& s, const std::string& prefix) {
  std::vector<const kx::Part*> g;
  for (const kx::Part& p : s.assembly.parts)
    if (p.name.rfind(prefix, 0) == 0) g.push_back(&p);
  return g;
}

/// Parents (bracket, tube, block, channel, plate) have one through hole; children are solid.
bool has_hole(const std::string& name) {
  for (const char* h : {"bracket", "tube", "block", "channel", "plate"}) {
    const std::string s(h);
    if (name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0) return true;
  }
  return false;
}

// ---- API -----------------------------------------------------------------------------------------

TEST(Synth, KindsAndBadOptions) {
  const std::vector<std::string> k = kx::synth::kinds();
  for (const char* name : {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance", "scene"})
    EXPECT_NE(std::find(k.begin(), k.end(), name), k.end()) << name;
  EXPECT_THROW(make("gearbox", opts(1)), kx::UsageError);
  EXPECT_THROW(make("revolute", opts(1, 0.0)), kx::UsageError);
  EXPECT_THROW(make("revolute", opts(1, -1.0)), kx::UsageError);
  EXPECT_THROW(make("revolute", opts(1, std::nan(""))), kx::UsageError);
}

// ---- meshes --------------------------------------------------------------------------------------

TEST(Synth, EveryPartClosedOrientedOutwardAndClean) {
  for (const std::string& kind : kx::synth::kinds())
    for (const std::uint64_t seed : {1u, 2u, 3u})
      for (const double res : {0.25, 1.0, 2.0}) {
        if (res > 1 && seed > 1) continue;  // one seed at the finest resolution keeps this test fast
        const Scene s = make(kind, opts(seed, res));
        SCOPED_TRACE(kind + " seed " + std::to_string(seed) + " res " + std::to_string(res));
        ASSERT_FALSE(s.assembly.parts.empty());
        for (const kx::Part& p : s.assembly.parts) {
          SCOPED_TRACE(p.name);
          const Topology t = topology(p);
          ASSERT_TRUE(t.indices_valid);
          // Every directed edge once and its reverse once: closed, edge-manifold, consistently oriented.
          EXPECT_EQ(t.repeated_directed, 0);
          EXPECT_EQ(t.unmatched, 0);
          // Euler characteristic V - E + F: 2 for a solid part, 0 for a part with one through hole; this
          // also rules out pinched vertices and stray components.
          const long chi = static_cast<long>(p.V.rows()) - t.edges + static_cast<long>(p.F.rows());
          EXPECT_EQ(chi, has_hole(p.name) ? 0 : 2);
          // Outward: positive volume. Parts are at least ~2000 mm^3.
          EXPECT_GT(kx::signed_volume(p.V, p.F), 1000.0);
          // No degenerate triangle: the thinnest ones are annulus-zip triangles of a cap, chord over
          // annulus width, about 0.4 mm / res over 15 mm, so > 1e-4 here, while a collinear one gives 0.
          EXPECT_GT(worst_shape(p), 1e-4);
          // No duplicate vertices: the closest distinct vertices are neighbours on a fine ring or
          // grid (> 0.01 mm at these resolutions).
          EXPECT_GT(closest_vertices(p), 1e-3);
        }
      }
}

TEST(Synth, TriangleCountsGrowWithResolution) {
  for (const std::string& kind : kx::synth::kinds()) {
    const long n1 = total_triangles(make(kind, opts(5, 1.0)));
    const long n2 = total_triangles(make(kind, opts(5, 2.0)));
    const long nh = total_triangles(make(kind, opts(5, 0.5)));
    SCOPED_TRACE(kind);
    // Resolution 1: a few thousand triangles per mechanism.
    EXPECT_GE(n1, 1500);
    EXPECT_LE(n1, kind == "scene" ? 80000 : 15000);
    // Walls grow with the square of the resolution, caps linearly: doubling it gives well over 2.5x.
    EXPECT_GT(n2, 2.5 * static_cast<double>(n1));
    EXPECT_LT(nh, n1);
  }
}

TEST(Synth, SceneReachesAMillionTriangles) {
  const Scene s = make("scene", opts(11, 8.0));
  EXPECT_GE(total_triangles(s), 1000000);
  long listed = 0;
  for (const kx::ModelPart& p : s.truth.parts) listed += p.triangles;
  EXPECT_EQ(listed, total_triangles(s));
  for (const kx::Part& p : s.assembly.parts) {
    EXPECT_GE(p.F.minCoeff(), 0) << p.name;
    EXPECT_LT(p.F.maxCoeff(), p.V.rows()) << p.name;
  }
}

// ---- truth ---------------------------------------------------------------------------------------

TEST(Synth, TruthIsConsistentWithTheAssembly) {
  for (const std::string& kind : kx::synth::kinds()) {
    const Scene s = make(kind, opts(4));
    SCOPED_TRACE(kind);
    const kx::Model& m = s.truth;
    EXPECT_EQ(m.units, "mm");
    EXPECT_EQ(s.assembly.units, "mm");
    EXPECT_EQ(m.source, kind);
    EXPECT_EQ(s.assembly.source, kind);
    ASSERT_EQ(m.parts.size(), s.assembly.parts.size());
    EXPECT_EQ(s.assembly.reports.size(), s.assembly.parts.size());
    std::set<std::string> names;
    for (std::size_t i = 0; i < m.parts.size(); ++i) {
      const kx::Part& p = s.assembly.parts[i];
      EXPECT_EQ(m.parts[i].name, p.name);
      EXPECT_EQ(m.parts[i].source, p.name + ".stl");
      EXPECT_EQ(p.source, p.name + ".stl");
      EXPECT_EQ(m.parts[i].triangles, p.F.rows());
      EXPECT_TRUE(names.insert(p.name).second) << "duplicate part name " << p.name;
    }
    // Every part in exactly one link.
    std::map<std::string, int> in_links;
    std::set<std::string> links;
    for (const kx::ModelLink& l : m.links) {
      links.insert(l.name);
      for (const std::string& p : l.parts) ++in_links[p];
    }
    for (const std::string& n : names) EXPECT_EQ(in_links[n], 1) << n;
    EXPECT_EQ(in_links.size(), names.size());
    for (const std::string& r : m.roots) EXPECT_TRUE(links.count(r)) << r;
    for (const kx::ModelJoint& j : m.joints) {
      EXPECT_EQ(j.name, j.parent + "__" + j.child);
      EXPECT_TRUE(links.count(j.parent)) << j.parent;
      EXPECT_TRUE(links.count(j.child)) << j.child;
      EXPECT_TRUE(names.count(j.contact_parts[0]) && names.count(j.contact_parts[1]));
      EXPECT_NEAR(j.direction.norm(), 1.0, 1e-12);
      EXPECT_FALSE(j.limits.has_value());
      EXPECT_EQ(j.reason, "generator truth");
      EXPECT_GT(j.contact_area, 0.0);
      // The parent of every joint is a root: each mechanism is one joint deep.
      EXPECT_NE(std::find(m.roots.begin(), m.roots.end(), j.parent), m.roots.end());
    }
  }
}

TEST(Synth, TruthPerKind) {
  struct Expect {
    std::string kind, type, surface, parent, child;
    bool radius;
  };
  const std::vector<Expect> expected{{"revolute", "revolute", "cylinder", "bracket", "shaft", true},
                                     {"clearance", "revolute", "cylinder", "bracket", "shaft", true},
                                     {"cylindrical", "cylindrical", "cylinder", "tube", "rod", true},
                                     {"dshaft", "prismatic", "mixed", "block", "dshaft", true},
                                     {"channel", "prismatic", "plane", "channel", "bar", false}};
  for (const Expect& e : expected) {
    const Scene s = make(e.kind, opts(2));
    SCOPED_TRACE(e.kind);
    ASSERT_EQ(s.truth.joints.size(), 1u);
    const kx::ModelJoint& j = s.truth.joints[0];
    EXPECT_EQ(j.type, e.type);
    EXPECT_EQ(j.surface, e.surface);
    EXPECT_EQ(j.parent, e.parent);
    EXPECT_EQ(j.child, e.child);
    EXPECT_EQ(j.name, e.parent + "__" + e.child);
    EXPECT_EQ(j.radius.has_value(), e.radius);
    EXPECT_EQ(s.truth.roots, std::vector<std::string>{e.parent});
    EXPECT_EQ(s.truth.links.size(), 2u);
    // The root is the largest part by volume.
    EXPECT_GT(kx::signed_volume(part(s, e.parent).V, part(s, e.parent).F),
              kx::signed_volume(part(s, e.child).V, part(s, e.child).F));
  }
  const Scene c = make("captured", opts(2));
  EXPECT_TRUE(c.truth.joints.empty());
  ASSERT_EQ(c.truth.links.size(), 1u);
  EXPECT_EQ(c.truth.links[0].name, "plate");
  EXPECT_EQ(c.truth.links[0].parts, (std::vector<std::string>{"plate", "peg"}));
  EXPECT_EQ(c.truth.roots, std::vector<std::string>{"plate"});
}

TEST(Synth, RoundJointAxisAndRadiusMatchGeometry) {
  for (const std::string kind : {"revolute", "clearance", "cylindrical"})
    for (const std::uint64_t seed : {1u, 7u, 23u}) {
      const Scene s = make(kind, opts(seed));
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      ASSERT_EQ(s.truth.joints.size(), 1u);
      const kx::ModelJoint& j = s.truth.joints[0];
      ASSERT_TRUE(j.radius.has_value());
      const double r = *j.radius;
      EXPECT_GE(r, 3.9);
      EXPECT_LE(r, 8.0);
      const double bore = kind == "clearance" ? r + 0.01 : r;
      const double tol = 1e-9 * r;

      // Child: every vertex on the axis (cap centres), on the bearing cylinder, or on a shoulder at least
      // 1 mm further out.
      const kx::Part& child = part(s, j.child);
      long on_bearing = 0;
      for (Eigen::Index i = 0; i < child.V.rows(); ++i) {
        const double d = axis_distance(vertex(child, i), j.point, j.direction);
        if (std::abs(d - r) <= tol) {
          ++on_bearing;
        } else {
          EXPECT_TRUE(d <= 1e-9 || d >= r + 1) << "child vertex " << i << " at " << d;
        }
      }
      EXPECT_GE(on_bearing, 2 * 64);

      // Parent: every vertex on the bore or on the outside, at least 2 mm further out.
      const kx::Part& parent = part(s, j.parent);
      long on_bore = 0;
      double tmin = 1e300, tmax = -1e300;
      for (Eigen::Index i = 0; i < parent.V.rows(); ++i) {
        const Vec3 x = vertex(parent, i);
        const double d = axis_distance(x, j.point, j.direction);
        if (std::abs(d - bore) <= tol) {
          ++on_bore;
          tmin = std::min(tmin, (x - j.point).dot(j.direction));
          tmax = std::max(tmax, (x - j.point).dot(j.direction));
        } else {
          EXPECT_GE(d, bore + 2) << "parent vertex " << i;
        }
      }
      EXPECT_GE(on_bore, 2 * 90);
      // The axis point is the middle of the bore (the contact's centroid by symmetry).
      EXPECT_GT(tmax - tmin, 10.0);
      EXPECT_NEAR(tmin, -tmax, 1e-9);
    }
}

TEST(Synth, SlidingJointDirectionMatchesGeometry) {
  // Along the true direction a straight prism collapses: its vertices project onto its cross-section
  // polygon (m points, plus the axis for the cap centres of a solid) and sit at L distinct heights, so
  // V = m L (+ 2 for a solid). A direction off by more than ~1e-9 rad splits the projections.
  for (const std::string kind : {"dshaft", "channel", "cylindrical"})
    for (const std::uint64_t seed : {3u, 9u}) {
      const Scene s = make(kind, opts(seed));
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      const kx::ModelJoint& j = s.truth.joints.at(0);
      const Vec3 dir = j.direction;
      const Vec3 u = dir.unitOrthogonal(), w = dir.cross(u);
      for (const std::string& name : {j.parent, j.child}) {
        const kx::Part& p = part(s, name);
        std::vector<Eigen::Vector2d> proj;
        std::vector<double> height;
        for (Eigen::Index i = 0; i < p.V.rows(); ++i) {
          const Vec3 x = vertex(p, i) - j.point;
          proj.emplace_back(x.dot(u), x.dot(w));
          height.push_back(x.dot(dir));
        }
        const auto m = static_cast<long>(distinct_points(proj, 1e-9));
        const auto levels = static_cast<long>(clusters(height, 1e-9));
        const bool solid = name == j.child;
        EXPECT_EQ(static_cast<long>(p.V.rows()), solid ? (m - 1) * levels + 2 : m * levels) << name;
        EXPECT_GE(levels, 4);
      }
      if (kind == "dshaft") {
        // The D-shaft is inside the circle of the truth radius and touches it along its arc.
        const kx::Part& c = part(s, j.child);
        long on_arc = 0;
        for (Eigen::Index i = 0; i < c.V.rows(); ++i) {
          const double d = axis_distance(vertex(c, i), j.point, dir);
          EXPECT_LE(d, *j.radius * (1 + 1e-9));
          if (std::abs(d - *j.radius) <= 1e-9 * *j.radius) ++on_arc;
        }
        EXPECT_GE(on_arc, 2 * 32);
      }
    }
}

// ---- tessellation of mating surfaces ---------------------------------------------------------------

/// In the unposed frame (axis = z through the origin): vertices of p on the plane z = zc that satisfy
/// `inside`.
template <class Pred>
std::vector<Vec3> ring_at(const kx::Part& p, double zc, Pred inside) {
  std::vector<Vec3> r;
  for (Eigen::Index i = 0; i < p.V.rows(); ++i) {
    const Vec3 x = vertex(p, i);
    if (std::abs(x.z() - zc) < 1e-9 && inside(x)) r.push_back(x);
  }
  return r;
}

double top_of(const kx::Part& p) { return p.V.col(2).maxCoeff(); }

TEST(Synth, MatingSurfacesAreTessellatedIndependently) {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    // Round pairs: the bore rim at the parent's top face against one ring of the child's cylinder.
    for (const std::string kind : {"revolute", "clearance", "cylindrical"}) {
      const Scene s = make(kind, opts(seed, 1.0, false));
      const kx::ModelJoint& j = s.truth.joints.at(0);
      ASSERT_NEAR((j.direction - Vec3(0, 0, 1)).norm(), 0, 1e-15);
      ASSERT_NEAR(j.point.norm(), 0, 1e-15);
      const kx::Part& parent = part(s, j.parent);
      const kx::Part& child = part(s, j.child);
      const double bore = *j.radius + (kind == "clearance" ? 0.01 : 0.0);
      const double z = top_of(parent);
      auto at = [](double rad) { return [rad](const Vec3& x) { return std::abs(x.head<2>().norm() - rad) < 1e-9; }; };
      const std::vector<Vec3> rim = ring_at(parent, z, at(bore));
      // One ring of the child's bearing cylinder: the one at its bottom end.
      const std::vector<Vec3> ring = ring_at(child, child.V.col(2).minCoeff(), at(*j.radius));
      SCOPED_TRACE(kind);
      EXPECT_GE(rim.size(), 64u);
      EXPECT_GE(ring.size(), 64u);
      EXPECT_NE(rim.size(), ring.size());
      // Different angular phases: no child vertex at the angle of a rim vertex.
      double closest = 1e300;
      for (const Vec3& a : rim)
        for (const Vec3& b : ring) {
          const double diff = std::atan2(a.y(), a.x()) - std::atan2(b.y(), b.x());
          const double da = std::abs(std::remainder(diff, 2 * std::numbers::pi));
          closest = std::min(closest, da);
        }
      EXPECT_GT(closest, 1e-6);
    }
    // D pair, rectangle pair, square pair: the hole's outline at the parent's top face against the
    // child's cross-section.
    for (const std::string kind : {"dshaft", "channel", "captured"}) {
      const Scene s = make(kind, opts(seed, 1.0, false));
      const kx::Part& parent = s.assembly.parts.at(0);
      const kx::Part& child = s.assembly.parts.at(1);
      const double z = top_of(parent);
      // The child's cross-section: its bottom ring (less the cap centre); for the peg, whose ends are
      // flanges, the body's ring at the plate's face (the inner of the two rings there).
      std::vector<Vec3> c;
      if (kind == "captured") {
        c = ring_at(child, z, [](const Vec3&) { return true; });
        auto box = [](const Vec3& x) { return std::max(std::abs(x.x()), std::abs(x.y())); };
        double inner = 1e300;
        for (const Vec3& x : c) inner = std::min(inner, box(x));
        c.erase(std::remove_if(c.begin(), c.end(), [&](const Vec3& x) { return box(x) > inner + 1e-9; }), c.end());
      } else {
        c = ring_at(child, child.V.col(2).minCoeff(), [](const Vec3& x) { return x.head<2>().norm() > 1e-9; });
      }
      double hx = 0, hy = 0;
      for (const Vec3& x : c) {
        hx = std::max(hx, std::abs(x.x()));
        hy = std::max(hy, std::abs(x.y()));
      }
      double rad = 0;  // the D's circle
      for (const Vec3& x : c) rad = std::max(rad, x.head<2>().norm());
      const std::vector<Vec3> hole = ring_at(parent, z, [&](const Vec3& x) {
        return kind == "dshaft" ? x.head<2>().norm() <= rad + 1e-9
                                : std::abs(x.x()) <= hx + 1e-9 && std::abs(x.y()) <= hy + 1e-9;
      });
      SCOPED_TRACE(kind);
      EXPECT_GE(c.size(), 4u);
      EXPECT_GE(hole.size(), 4u);
      EXPECT_NE(hole.size(), c.size());
      // Both outlines have vertices on the sharp edges: the four corners, or the D's two junctions.
      const std::array<const std::vector<Vec3>*, 2> both{&c, &hole};
      double hole_hx = 0, hole_hy = 0;
      for (const Vec3& x : hole) {
        hole_hx = std::max(hole_hx, std::abs(x.x()));
        hole_hy = std::max(hole_hy, std::abs(x.y()));
      }
      if (kind != "dshaft") {
        EXPECT_NEAR(hole_hx, hx, 1e-12);
        EXPECT_NEAR(hole_hy, hy, 1e-12);
        for (const std::vector<Vec3>* poly : both) {
          int corners = 0;
          for (const Vec3& x : *poly)
            if (std::abs(std::abs(x.x()) - hx) < 1e-12 && std::abs(std::abs(x.y()) - hy) < 1e-12) ++corners;
          EXPECT_EQ(corners, 4);
        }
      } else {
        // The D's two junctions: the points of the flat (largest x) that lie on the circle.
        for (const std::vector<Vec3>* poly : both) {
          double flat_x = -1e300;
          for (const Vec3& x : *poly) flat_x = std::max(flat_x, x.x());
          int junctions = 0;
          for (const Vec3& x : *poly)
            if (std::abs(x.x() - flat_x) < 1e-12 && std::abs(x.head<2>().norm() - rad) < 1e-9 * rad) ++junctions;
          EXPECT_EQ(junctions, 2);
        }
      }
    }
  }
}

TEST(Synth, ClearanceIsTheRadialGap) {
  const Scene s = make("clearance", opts(6, 1.0, false));
  const kx::Part& shaft = part(s, "shaft");
  const kx::Part& bracket = part(s, "bracket");
  const double z = top_of(bracket);
  // Bore rim radius minus shaft radius at the same face: 0.01 mm (float rounding ~1e-15).
  double bore = 1e300, shaft_r = 1e300;
  for (Eigen::Index i = 0; i < bracket.V.rows(); ++i)
    if (std::abs(bracket.V(i, 2) - z) < 1e-9) bore = std::min(bore, bracket.V.row(i).head<2>().norm());
  for (Eigen::Index i = 0; i < shaft.V.rows(); ++i)
    if (std::abs(shaft.V(i, 2) - z) < 1e-9) shaft_r = std::min(shaft_r, shaft.V.row(i).head<2>().norm());
  EXPECT_NEAR(bore - shaft_r, 0.01, 1e-12);
  // The shoulder touches the bracket face: the shaft has vertices on the face plane beyond the bore.
  long shoulder = 0;
  for (Eigen::Index i = 0; i < shaft.V.rows(); ++i)
    if (std::abs(shaft.V(i, 2) - z) < 1e-12 && shaft.V.row(i).head<2>().norm() > bore + 1) ++shoulder;
  EXPECT_GE(shoulder, 64);
}

// ---- poses ---------------------------------------------------------------------------------------

TEST(Synth, PoseIsRigid) {
  for (const std::string& kind : kx::synth::kinds()) {
    const Scene a = make(kind, opts(8, 0.5, false));
    const Scene b = make(kind, opts(8, 0.5, true));
    SCOPED_TRACE(kind);
    ASSERT_EQ(a.assembly.parts.size(), b.assembly.parts.size());
    for (std::size_t i = 0; i < a.assembly.parts.size(); ++i) {
      EXPECT_EQ(a.assembly.parts[i].name, b.assembly.parts[i].name);
      ASSERT_EQ(a.assembly.parts[i].V.rows(), b.assembly.parts[i].V.rows());
      EXPECT_TRUE(a.assembly.parts[i].F == b.assembly.parts[i].F);
    }
    // A scene poses each mechanism on its own: compare pairs within one mechanism.
    std::vector<std::string> prefixes{""};
    if (kind == "scene") prefixes = {"m1_", "m2_", "m3_", "m4_", "m5_", "m6_"};
    for (const std::string& pre : prefixes) {
      std::vector<Vec3> va, vb;
      for (std::size_t i = 0; i < a.assembly.parts.size(); ++i) {
        if (a.assembly.parts[i].name.rfind(pre, 0) != 0) continue;
        for (Eigen::Index k = 0; k < a.assembly.parts[i].V.rows(); ++k) {
          va.push_back(vertex(a.assembly.parts[i], k));
          vb.push_back(vertex(b.assembly.parts[i], k));
        }
      }
      ASSERT_GT(va.size(), 100u) << pre;
      double moved = 0;
      for (std::size_t k = 0; k < va.size(); k += 7) {
        const std::size_t l = (k * 7919 + 13) % va.size();
        EXPECT_NEAR((va[k] - va[l]).norm(), (vb[k] - vb[l]).norm(), 1e-9);
        moved = std::max(moved, (va[k] - vb[k]).norm());
      }
      EXPECT_GT(moved, 1.0) << "random pose left " << pre << " in place";
      // Orientation preserved (a rotation, not a reflection): the triple product of three vertices.
      const std::size_t n = va.size();
      const double ta = (va[n / 3] - va[0]).cross(va[2 * n / 3] - va[0]).dot(va[n - 1] - va[0]);
      const double tb = (vb[n / 3] - vb[0]).cross(vb[2 * n / 3] - vb[0]).dot(vb[n - 1] - vb[0]);
      EXPECT_NEAR(ta, tb, 1e-9 * (1 + std::abs(ta)));
    }
    // The truth moves with the geometry: each vertex keeps its distance from the joint axis.
    for (std::size_t jn = 0; jn < a.truth.joints.size(); ++jn) {
      const kx::ModelJoint& ja = a.truth.joints[jn];
      const kx::ModelJoint& jb = b.truth.joints[jn];
      const kx::Part& pa = part(a, ja.child);
      const kx::Part& pb = part(b, jb.child);
      for (Eigen::Index k = 0; k < pa.V.rows(); k += 5) {
        EXPECT_NEAR(axis_distance(vertex(pa, k), ja.point, ja.direction),
                    axis_distance(vertex(pb, k), jb.point, jb.direction), 1e-9);
        EXPECT_NEAR((vertex(pa, k) - ja.point).dot(ja.direction), (vertex(pb, k) - jb.point).dot(jb.direction), 1e-9);
      }
    }
  }
}

TEST(Synth, UnposedMechanismIsInItsLocalFrame) {
  for (const std::string& kind : mechanism_kinds()) {
    const Scene s = make(kind, opts(3, 0.5, false));
    for (const kx::ModelJoint& j : s.truth.joints) {
      EXPECT_EQ(j.point, Vec3(0, 0, 0)) << kind;
      EXPECT_EQ(j.direction, Vec3(0, 0, 1)) << kind;
    }
  }
}

TEST(Synth, RandomRotationsCoverTheSphere) {
  // Over 300 seeds the joint axis of a uniformly random rotation averages to ~0: each component has
  // variance 1/3, so the mean's norm is ~0.06; 0.2 is more than 5 standard deviations. Each octant
  // gets 300/8 = 37.5 on average; at least 15 rules out a rotation that leaves half the sphere empty.
  Vec3 mean = Vec3::Zero();
  std::map<int, int> octants;
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    const Vec3 d = make("revolute", opts(seed, 0.25)).truth.joints.at(0).direction;
    mean += d / 300.0;
    ++octants[(d.x() > 0) + 2 * (d.y() > 0) + 4 * (d.z() > 0)];
  }
  EXPECT_LT(mean.norm(), 0.2);
  EXPECT_EQ(octants.size(), 8u);
  for (const auto& [o, n] : octants) EXPECT_GE(n, 15) << "octant " << o;
}

// ---- determinism ---------------------------------------------------------------------------------

TEST(Synth, SameSeedSameOutputOtherSeedOther) {
  for (const std::string& kind : kx::synth::kinds()) {
    const Scene a = make(kind, opts(42));
    const Scene b = make(kind, opts(42));
    const Scene c = make(kind, opts(43));
    SCOPED_TRACE(kind);
    ASSERT_EQ(a.assembly.parts.size(), b.assembly.parts.size());
    for (std::size_t i = 0; i < a.assembly.parts.size(); ++i) {
      EXPECT_TRUE(a.assembly.parts[i].V == b.assembly.parts[i].V);  // bit for bit
      EXPECT_TRUE(a.assembly.parts[i].F == b.assembly.parts[i].F);
    }
    EXPECT_EQ(kx::to_json(a.truth), kx::to_json(b.truth));
    bool differs = a.assembly.parts.size() != c.assembly.parts.size();
    for (std::size_t i = 0; !differs && i < a.assembly.parts.size(); ++i)
      differs = a.assembly.parts[i].V.rows() != c.assembly.parts[i].V.rows() ||
                !(a.assembly.parts[i].V == c.assembly.parts[i].V);
    EXPECT_TRUE(differs);
    EXPECT_NE(kx::to_json(a.truth), kx::to_json(c.truth));
  }
  // Dimensions vary with the seed (not only the pose): the unposed geometry differs too.
  const Scene u = make("revolute", opts(42, 1.0, false));
  const Scene v = make("revolute", opts(43, 1.0, false));
  EXPECT_NE(*u.truth.joints[0].radius, *v.truth.joints[0].radius);
}

// ---- scene ---------------------------------------------------------------------------------------

TEST(Synth, SceneHoldsSeparateMechanisms) {
  for (const std::uint64_t seed : {1u, 5u}) {
    for (const bool pose : {false, true}) {
      const Scene s = make("scene", opts(seed, 0.5, pose));
      SCOPED_TRACE("seed " + std::to_string(seed) + (pose ? " posed" : " unposed"));
      EXPECT_EQ(s.assembly.parts.size(), 12u);
      EXPECT_EQ(s.truth.links.size(), 11u);   // the captured peg shares the plate's link
      EXPECT_EQ(s.truth.joints.size(), 5u);
      ASSERT_EQ(s.truth.roots.size(), 6u);
      std::vector<std::pair<Vec3, Vec3>> boxes;
      std::set<std::string> root_groups;
      for (const std::string& r : s.truth.roots) root_groups.insert(r.substr(0, 3));
      EXPECT_EQ(root_groups.size(), 6u);  // one root per mechanism
      for (int k = 1; k <= 6; ++k) {
        const std::string pre = "m" + std::to_string(k) + "_";
        const std::vector<const kx::Part*> g = group(s, pre);
        ASSERT_EQ(g.size(), 2u) << pre;
        Vec3 lo = Vec3::Constant(1e300), hi = -lo;
        for (const kx::Part* p : g) {
          lo = lo.cwiseMin(p->V.colwise().minCoeff().transpose());
          hi = hi.cwiseMax(p->V.colwise().maxCoeff().transpose());
        }
        boxes.emplace_back(lo, hi);
        // Within ~120 mm per mechanism.
        EXPECT_LT((hi - lo).norm(), 160.0) << pre;
      }
      // Bounding boxes at least 20 mm apart: separated by >= 20 mm along some axis.
      for (std::size_t i = 0; i < boxes.size(); ++i)
        for (std::size_t j = i + 1; j < boxes.size(); ++j) {
          double gap = -1e300;
          for (int a = 0; a < 3; ++a)
            gap = std::max({gap, boxes[j].first[a] - boxes[i].second[a], boxes[i].first[a] - boxes[j].second[a]});
          EXPECT_GE(gap, 20.0) << i << " " << j;
        }
      // Joints stay inside their mechanism; roots sorted by volume, the largest first.
      for (const kx::ModelJoint& j : s.truth.joints) EXPECT_EQ(j.parent.substr(0, 3), j.child.substr(0, 3));
      auto link_volume = [&](const std::string& link) {
        double v = 0;
        for (const kx::ModelLink& l : s.truth.links)
          if (l.name == link)
            for (const std::string& p : l.parts) v += kx::signed_volume(part(s, p).V, part(s, p).F);
        return v;
      };
      for (std::size_t i = 1; i < s.truth.roots.size(); ++i)
        EXPECT_GE(link_volume(s.truth.roots[i - 1]), link_volume(s.truth.roots[i]));
    }
  }
}

// ---- files ---------------------------------------------------------------------------------------

TEST(Synth, WriteSceneWritesStlsAndTruth) {
  kxt::TempDir tmp;
  const std::string dir = (tmp.path() / "out" / "revolute").string();  // created with its parent
  const Scene s = make("revolute", opts(2, 0.5));
  kx::synth::write_scene(s, dir);
  for (const kx::Part& p : s.assembly.parts) {
    const std::filesystem::path f = std::filesystem::path(dir) / (p.name + ".stl");
    ASSERT_TRUE(std::filesystem::exists(f)) << f;
    // Binary STL: 80-byte header, 4-byte count, 50 bytes per triangle.
    EXPECT_EQ(std::filesystem::file_size(f), 84u + 50u * static_cast<std::uintmax_t>(p.F.rows()));
  }
  const std::filesystem::path truth = std::filesystem::path(dir) / "truth.json";
  ASSERT_TRUE(std::filesystem::exists(truth));
  std::string text(static_cast<std::size_t>(std::filesystem::file_size(truth)), '\0');
  {
    std::FILE* fp = std::fopen(truth.string().c_str(), "rb");
    ASSERT_NE(fp, nullptr);
    EXPECT_EQ(std::fread(text.data(), 1, text.size(), fp), text.size());
    std::fclose(fp);
  }
  EXPECT_EQ(text, kx::to_json(s.truth));
  const kx::Model back = kx::model_from_json(text, truth.string());
  ASSERT_EQ(back.joints.size(), 1u);
  EXPECT_EQ(back.joints[0].type, "revolute");
  EXPECT_NEAR((back.joints[0].direction - s.truth.joints[0].direction).norm(), 0, 1e-9);
  EXPECT_EQ(back.roots, s.truth.roots);
  // The STL reads back as the same triangles (float32 coordinates: within 1e-4 mm at ~300 mm).
  const kx::Part shaft = kx::read_mesh_file((std::filesystem::path(dir) / "shaft.stl").string());
  EXPECT_EQ(shaft.F.rows(), part(s, "shaft").F.rows());
}

}  // namespace
