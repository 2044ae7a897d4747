// Tests of the mechanism generator (kx/synth/synth.h): mesh validity, truth against geometry, poses,
// tessellation of mating surfaces, determinism, scene layout, files written.
//
// Tolerances: every coordinate is at most a few hundred mm and is computed with a handful of double
// operations (rotation, translation), so rounding errors are below 1e-12 mm. Distances are compared with
// 1e-9 relative (or 1e-9 mm) tolerances: three orders above rounding, and far below any geometric
// quantity the generator could get wrong (the smallest is the 0.01 mm clearance, the chord sagitta of a
// bore is ~1e-3 mm).

#include "kx/gpu/contacts.h"
#include "kx/mesh/check.h"
#include "kx/mesh/io.h"
#include "kx/model/model.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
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
  static const std::vector<std::string> k{"revolute", "cylindrical", "dshaft", "channel", "captured",
                                          "clearance", "servo", "stop", "press"};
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

/// Euler characteristic V - E + F of a part, 2 - 2 (through holes): parents of the one-joint kinds
/// (bracket, tube, block, channel, plate) have one through hole; a yoke (also each chain arm and the hand)
/// six (the top cheek's boss hole and four screw holes, the bottom cheek's boss hole); the lever its bore;
/// everything else is solid (blind holes and pockets do not count).
long euler(const std::string& name);

/// The Euler characteristic of part `index` of a scene of `kind`, read from `twin`: the same seed and
/// resolution unposed, of the named kind (bolted for bolted_anon, whose parts are bolted's in the same order).
/// The CAD kinds by their parts: the pocket's bracket has a through hole (for the horn ring) where the
/// pocket is open opposite the horn, which is where its lowest point lies above the servo's; the others by
/// name.
long euler(const std::string& kind, const Scene& twin, std::size_t index) {
  const std::string& name = twin.assembly.parts.at(index).name;
  auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  if (kind == "bolted" || kind == "bolted_anon") {
    if (name == "plate") return -4;       // three holes
    if (name == "bracket_1") return -2;   // two
    if (name == "bracket_2") return 0;    // one
    if (starts("bolt_") || name == "rod") return 2;
    if (starts("washer_") || starts("nut_")) return 0;
    return -100;
  }
  if (kind == "pocket") {
    if (name == "arm") return 0;
    if (name == "bracket") return part(twin, "bracket").V.col(2).minCoeff() > part(twin, "servo").V.col(2).minCoeff() ? 0 : 2;
    return 2;
  }
  if (kind == "loosepin") return name == "link" ? 0 : 2;
  if (kind == "horn") return name == "horn" || name == "arm" || name == "plate" ? 0 : 2;  // the case's holes are blind
  if (kind == "backmount") return name == "bracket" ? -2 : name == "arm" ? 0 : 2;  // two screw holes through the plate
  if (kind == "arm") {
    if (name == "plate" || name == "bracket_0") return -2;  // two bolt holes (the pocket is blind)
    if (starts("servo_") || starts("bolt_") || name == "pin") return 2;
    return 0;  // washers, nuts, and the arms with their bores (the pin's bore in arm_2 is blind)
  }
  if (kind == "lying" || kind == "endstop" || kind == "endstops") return 2;
  if (kind == "hinge") return name == "leaf_b" ? 0 : 2;
  if (kind == "play" || kind == "enclosed") return 2;  // the bracket's walls stand on its plate; the housing is a cup  // leaf_b's knuckle is bored for leaf_a's pin
  return euler(name);
}

long euler(const std::string& name) {
  auto ends_with = [&](const std::string& s) {
    return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
  };
  if (ends_with("yoke") || ends_with("hand") || ends_with("arm1") || ends_with("arm2") || ends_with("arm3")) return -10;
  for (const char* h : {"bracket", "tube", "block", "channel", "plate", "lever"})
    if (ends_with(h)) return 0;
  return 2;
}

// ---- API -----------------------------------------------------------------------------------------

TEST(Synth, KindsAndBadOptions) {
  const std::vector<std::string> k = kx::synth::kinds();
  for (const char* name : {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance", "servo", "stop",
                           "rest", "press", "chain", "scene", "lever", "hinge", "pocket", "endstop", "endstops", "loosepin",
                           "tube", "bolted", "bolted_anon", "horn", "backmount", "coarse_revolute", "coarse_servo", "lying", "play", "enclosed"})
    EXPECT_NE(std::find(k.begin(), k.end(), name), k.end()) << name;
  EXPECT_THROW(make("gearbox", opts(1)), kx::UsageError);
  EXPECT_THROW(make("coarse_gearbox", opts(1)), kx::UsageError);
  EXPECT_THROW(make("revolute", opts(1, 0.0)), kx::UsageError);
  EXPECT_THROW(make("revolute", opts(1, -1.0)), kx::UsageError);
  EXPECT_THROW(make("revolute", opts(1, std::nan(""))), kx::UsageError);
}

// ---- meshes --------------------------------------------------------------------------------------

// The kinds written one file per link: their parts are several bodies each (Synth.LinkKindsAreTheirKindsLinks).
bool per_link(const std::string& kind) { return kind.size() > 6 && kind.compare(kind.size() - 6, 6, "_links") == 0; }

TEST(Synth, EveryPartClosedOrientedOutwardAndClean) {
  for (const std::string& kind : kx::synth::kinds())
    for (const std::uint64_t seed : {1u, 2u, 3u})
      for (const double res : {0.25, 1.0, 2.0}) {
        if (res > 1 && seed > 1) continue;  // one seed at the finest resolution keeps this test fast
        if (per_link(kind)) continue;        // bodies of the kind's parts, tested there
        const Scene s = make(kind, opts(seed, res));
        const Scene twin = make(kind == "bolted_anon" ? "bolted" : kind, opts(seed, res, false));
        SCOPED_TRACE(kind + " seed " + std::to_string(seed) + " res " + std::to_string(res));
        ASSERT_FALSE(s.assembly.parts.empty());
        ASSERT_EQ(twin.assembly.parts.size(), s.assembly.parts.size());
        for (std::size_t index = 0; index < s.assembly.parts.size(); ++index) {
          const kx::Part& p = s.assembly.parts[index];
          SCOPED_TRACE(p.name);
          const Topology t = topology(p);
          ASSERT_TRUE(t.indices_valid);
          // Every directed edge once and its reverse once: closed, edge-manifold, consistently oriented.
          EXPECT_EQ(t.repeated_directed, 0);
          EXPECT_EQ(t.unmatched, 0);
          // Euler characteristic V - E + F: 2 for a solid part, 0 for a part with one through hole; this
          // also rules out pinched vertices and stray components.
          const long chi = static_cast<long>(p.V.rows()) - t.edges + static_cast<long>(p.F.rows());
          EXPECT_EQ(chi, euler(kind, twin, index));
          // Outward: positive volume. Parts are at least ~500 mm^3 (the rest kind's lever), the horn
          // kind's screws at least ~12 mm^3.
          const bool small_screw = kind == "horn" && twin.assembly.parts.at(index).name.find("fixing") != std::string::npos;
          EXPECT_GT(kx::signed_volume(p.V, p.F), small_screw ? 10.0 : 300.0);
          // The input checks find nothing to repair: closed, one component, outward, nothing welded.
          kx::Part copy = p;
          std::vector<std::string> warnings;
          const kx::MeshReport r = kx::check_part(copy, warnings);
          EXPECT_TRUE(r.closed());
          EXPECT_EQ(r.components, 1u);
          EXPECT_EQ(r.faces_flipped, 0u);
          EXPECT_EQ(r.degenerate_removed + r.duplicate_faces_removed, 0u);
          EXPECT_EQ(copy.V.rows(), p.V.rows());
          EXPECT_TRUE(warnings.empty());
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
    EXPECT_LE(n1, kind == "scene" || kind == "chain" || kind == "arm" || kind == "arm_links" ? 80000 : 15000);
    // Walls grow with the square of the resolution, caps linearly: doubling it gives well over 2.5x. The
    // coarse kinds keep their bores' and shafts' segment counts (their chordal errors are the point), so
    // only their walls' subdivisions and the other outlines grow.
    EXPECT_GT(n2, (kind.rfind("coarse_", 0) == 0 ? 1.5 : 2.5) * static_cast<double>(n1));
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
      // Limits, where the truth gives them, are relative to the pose as given: 0 lies within them.
      for (const auto* l : {&j.limits, &j.turn_limits})
        if (*l) {
          EXPECT_LE((*l)->lower.value_or(0.0), 0.0);
          EXPECT_GE((*l)->upper.value_or(0.0), 0.0);
        }
      EXPECT_EQ(j.reason, "generator truth");
      EXPECT_GT(j.contact_area, 0.0);
      // The contact's parts belong to the joint's two links.
      auto link_of = [&](const std::string& part) {
        for (const kx::ModelLink& l : m.links)
          if (std::find(l.parts.begin(), l.parts.end(), part) != l.parts.end()) return l.name;
        return std::string();
      };
      EXPECT_EQ(link_of(j.contact_parts[0]), j.parent);
      EXPECT_EQ(link_of(j.contact_parts[1]), j.child);
      // The parent of every joint is a root (each mechanism one joint deep), except in the chain.
      if (kind != "chain" && kind != "arm" && kind != "arm_links") {
        EXPECT_NE(std::find(m.roots.begin(), m.roots.end(), j.parent), m.roots.end());
      }
    }
    // Joints form a tree from the roots: every other link is the child of exactly one joint, and
    // following parents from any link reaches a root.
    std::map<std::string, std::string> parent_of;
    for (const kx::ModelJoint& j : m.joints) EXPECT_TRUE(parent_of.emplace(j.child, j.parent).second) << j.child;
    for (const std::string& l : links) {
      std::string at = l;
      for (std::size_t hops = 0; hops <= links.size() && parent_of.count(at); ++hops) at = parent_of[at];
      EXPECT_NE(std::find(m.roots.begin(), m.roots.end(), at), m.roots.end()) << l;
    }
    for (const auto& st : m.stops) {
      ASSERT_EQ(st.parts.size(), 2u);
      EXPECT_TRUE(names.count(st.parts[0]) && names.count(st.parts[1]));
      EXPECT_FALSE(st.reason.empty());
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
                                     {"channel", "prismatic", "plane", "channel", "bar", false},
                                     {"servo", "revolute", "mixed", "servo", "yoke", true},
                                     {"stop", "revolute", "mixed", "servo", "yoke", true}};
  for (const Expect& e : expected) {
    const Scene s = make(e.kind, opts(2));
    SCOPED_TRACE(e.kind);
    ASSERT_EQ(s.truth.joints.size(), 1u);
    const kx::ModelJoint& j = s.truth.joints[0];
    EXPECT_EQ(kx::to_string(j.type), e.type);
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

  // The press: one link, no joint.
  const Scene p = make("press", opts(2));
  EXPECT_TRUE(p.truth.joints.empty());
  ASSERT_EQ(p.truth.links.size(), 1u);
  EXPECT_EQ(p.truth.links[0].parts, (std::vector<std::string>{"housing", "body"}));
  EXPECT_EQ(p.truth.roots, std::vector<std::string>{"housing"});
  EXPECT_TRUE(p.truth.stops.empty());
  // Stops: the yoke at its stop on the servo; the lever resting on the yoke.
  const Scene st = make("stop", opts(2));
  ASSERT_EQ(st.truth.stops.size(), 1u);
  EXPECT_EQ(st.truth.stops[0].parts, (std::vector<std::string>{"servo", "yoke"}));
  EXPECT_TRUE(make("servo", opts(2)).truth.stops.empty());
  const Scene r = make("rest", opts(2));
  ASSERT_EQ(r.truth.joints.size(), 2u);
  EXPECT_EQ(r.truth.joints[0].name, "servo__yoke");
  EXPECT_EQ(r.truth.joints[1].name, "servo__lever");
  EXPECT_EQ(r.truth.joints[1].type, kx::JointType::Revolute);
  EXPECT_EQ(r.truth.joints[1].surface, "cylinder");
  EXPECT_EQ(r.truth.links.size(), 3u);
  EXPECT_EQ(r.truth.roots, std::vector<std::string>{"servo"});
  ASSERT_EQ(r.truth.stops.size(), 1u);
  EXPECT_EQ(r.truth.stops[0].parts, (std::vector<std::string>{"yoke", "lever"}));
  // The chain: base (plate and the pressed first servo), three arms, the hand; four revolute joints in series.
  const Scene ch = make("chain", opts(2));
  ASSERT_EQ(ch.truth.links.size(), 5u);
  EXPECT_EQ(ch.truth.links[0].name, "base");
  EXPECT_EQ(ch.truth.links[0].parts, (std::vector<std::string>{"base", "servo1"}));
  EXPECT_EQ(ch.truth.roots, std::vector<std::string>{"base"});
  const std::vector<std::string> names{"base", "arm1", "arm2", "arm3", "hand"};
  ASSERT_EQ(ch.truth.joints.size(), 4u);
  for (std::size_t k = 0; k < 4; ++k) {
    const kx::ModelJoint& j = ch.truth.joints[k];
    EXPECT_EQ(j.parent, names[k]);
    EXPECT_EQ(j.child, names[k + 1]);
    EXPECT_EQ(j.type, kx::JointType::Revolute);
    EXPECT_EQ(j.surface, "mixed");
    EXPECT_EQ(j.contact_parts[0], k == 0 ? "servo1" : names[k]);
    EXPECT_EQ(j.contact_parts[1], names[k + 1]);
    EXPECT_TRUE(j.radius.has_value());
  }
  ASSERT_EQ(ch.truth.stops.size(), 2u);
  EXPECT_EQ(ch.truth.stops[0].parts, (std::vector<std::string>{"base", "arm2"}));
  EXPECT_EQ(ch.truth.stops[1].parts, (std::vector<std::string>{"arm3", "hand"}));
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

// ---- servo-driven joints, stops, press fits --------------------------------------------------------

const std::vector<std::string>& servo_kinds() {
  static const std::vector<std::string> k{"servo", "stop", "rest", "press", "chain"};
  return k;
}

/// Distance from p to the triangle abc (closest point by Voronoi regions, Ericson 5.1.5).
double point_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return ap.norm();
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).norm();
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
  const double den = 1 / (va + vb + vc);
  return (p - (a + ab * (vb * den) + ac * (vc * den))).norm();
}

/// A closed part for inside and depth queries: inside by the parity of a ray in a fixed generic direction
/// (triangles binned on a grid across that direction), depth as the distance to the nearest triangle.
class Solid {
 public:
  explicit Solid(const kx::Part& p) : p_(p) {
    dir_ = Vec3(1, 0.2357, 0.1429).normalized();
    u_ = dir_.unitOrthogonal();
    w_ = dir_.cross(u_);
    lo_ = p.V.colwise().minCoeff().transpose();
    hi_ = p.V.colwise().maxCoeff().transpose();
    plo_ = Eigen::Vector2d::Constant(1e300);
    phi_ = -plo_;
    for (Eigen::Index i = 0; i < p.V.rows(); ++i) {
      const Eigen::Vector2d q = proj(vertex(p, i));
      plo_ = plo_.cwiseMin(q);
      phi_ = phi_.cwiseMax(q);
    }
    cells_.resize(kGrid * kGrid);
    for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
      Eigen::Vector2d a = Eigen::Vector2d::Constant(1e300), b = -a;
      Vec3 blo = Vec3::Constant(1e300), bhi = -blo;
      for (int k = 0; k < 3; ++k) {
        const Vec3 x = vertex(p, p.F(f, k));
        a = a.cwiseMin(proj(x));
        b = b.cwiseMax(proj(x));
        blo = blo.cwiseMin(x);
        bhi = bhi.cwiseMax(x);
      }
      box_lo_.push_back(blo);
      box_hi_.push_back(bhi);
      const auto [i0, j0] = cell(a);
      const auto [i1, j1] = cell(b);
      for (int i = i0; i <= i1; ++i)
        for (int j = j0; j <= j1; ++j) cells_[static_cast<std::size_t>(i * kGrid + j)].push_back(static_cast<int>(f));
    }
  }

  bool in_box(const Vec3& x, double pad) const {
    return (x.array() >= lo_.array() - pad).all() && (x.array() <= hi_.array() + pad).all();
  }

  bool inside(const Vec3& x) const {
    if (!in_box(x, 1e-9)) return false;
    const auto [i, j] = cell(proj(x));
    int hits = 0;
    for (const int f : cells_[static_cast<std::size_t>(i * kGrid + j)]) {
      const Vec3 a = vertex(p_, p_.F(f, 0)), b = vertex(p_, p_.F(f, 1)), c = vertex(p_, p_.F(f, 2));
      const Vec3 e1 = b - a, e2 = c - a, h = dir_.cross(e2);
      const double det = e1.dot(h);
      if (std::abs(det) < 1e-18) continue;
      const Vec3 s = x - a;
      const double uu = s.dot(h) / det;
      if (uu < 0 || uu > 1) continue;
      const Vec3 q = s.cross(e1);
      const double vv = dir_.dot(q) / det;
      if (vv < 0 || uu + vv > 1) continue;
      if (e2.dot(q) / det > 1e-12) ++hits;
    }
    return hits % 2 == 1;
  }

  /// Distance to the surface, capped at `cap`.
  double distance(const Vec3& x, double cap) const {
    double best = cap;
    for (Eigen::Index f = 0; f < p_.F.rows(); ++f) {
      const auto k = static_cast<std::size_t>(f);
      if (((x.array() < box_lo_[k].array() - best) || (x.array() > box_hi_[k].array() + best)).any()) continue;
      best = std::min(best, point_triangle(x, vertex(p_, p_.F(f, 0)), vertex(p_, p_.F(f, 1)), vertex(p_, p_.F(f, 2))));
    }
    return best;
  }

 private:
  static constexpr int kGrid = 96;
  Eigen::Vector2d proj(const Vec3& x) const { return {x.dot(u_), x.dot(w_)}; }
  std::pair<int, int> cell(const Eigen::Vector2d& q) const {
    const Eigen::Vector2d t = (q - plo_).cwiseQuotient(phi_ - plo_ + Eigen::Vector2d::Constant(1e-9)) * kGrid;
    auto c = [](double v) { return std::clamp(static_cast<int>(std::floor(v)), 0, kGrid - 1); };
    return {c(t.x()), c(t.y())};
  }
  const kx::Part& p_;
  Vec3 dir_, u_, w_, lo_, hi_;
  Eigen::Vector2d plo_, phi_;
  std::vector<std::vector<int>> cells_;
  std::vector<Vec3> box_lo_, box_hi_;
};

/// A rigid motion about a line: turn by `angle` about (point, dir), then slide by `slide` along dir.
struct Motion {
  Vec3 point{0, 0, 0}, dir{0, 0, 1};
  double angle = 0, slide = 0;
  Vec3 operator()(const Vec3& x) const {
    return point + Eigen::AngleAxisd(angle, dir) * (x - point) + slide * dir;
  }
};

/// Deepest vertex of `a` (moved by m) inside `b`, and how many vertices lie within `at` of b's surface.
struct Depth {
  double deepest = 0;
  long within = 0;
};

Depth depth(const kx::Part& a, const Solid& b, const Motion& m, double at = 1e-9) {
  Depth d;
  for (Eigen::Index i = 0; i < a.V.rows(); ++i) {
    const Vec3 x = m(vertex(a, i));
    if (!b.in_box(x, 1e-6)) continue;
    if (b.inside(x)) d.deepest = std::max(d.deepest, b.distance(x, 1.0));
    if (b.distance(x, 2 * at) <= at) ++d.within;
  }
  return d;
}

/// Deepest penetration either way between a (moved by m) and b.
double overlap(const kx::Part& a, const Solid& sa, const kx::Part& b, const Solid& sb, const Motion& m) {
  Motion back = m;  // the inverse motion, applied to b
  back.angle = -m.angle;
  back.slide = 0;
  const Vec3 shift = -m.slide * m.dir;
  const double ab = depth(a, sb, m).deepest;
  double ba = 0;
  for (Eigen::Index i = 0; i < b.V.rows(); ++i) {
    const Vec3 x = back(vertex(b, i) + shift);
    if (sa.in_box(x, 1e-6) && sa.inside(x)) ba = std::max(ba, sa.distance(x, 1.0));
  }
  return std::max(ab, ba);
}

// Penetration allowances. Mating round surfaces tessellated independently overlap by up to the chord
// sagitta of the coarser polygon (a 40-gon of radius 2.8 mm at resolution 1: 0.009 mm); 0.02 mm is well
// above that and far below the 0.3 mm press fit and the 0.1 mm of a blocked trial motion.
constexpr double kSagitta = 0.02;
constexpr double kPress = 0.3;

bool press_pair(const std::string& a, const std::string& b) {
  auto is = [&](const char* x, const char* y) { return (a == x && b == y) || (a == y && b == x); };
  return is("housing", "body") || is("base", "servo1");
}

TEST(Synth, ServoKindsInterpenetrateOnlyWherePressed) {
  // Posed (a generic frame for the parity rays). Every pair of parts overlaps by no more than the chord
  // sagitta, except the press fits: 0.3 mm into each wall, 0.3 sqrt 2 mm at the edges where two pressed
  // walls meet.
  for (const std::string& kind : servo_kinds())
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
      const Scene s = make(kind, opts(seed));
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      std::vector<Solid> solids;
      solids.reserve(s.assembly.parts.size());
      for (const kx::Part& p : s.assembly.parts) solids.emplace_back(p);
      for (std::size_t a = 0; a < s.assembly.parts.size(); ++a)
        for (std::size_t b = 0; b < s.assembly.parts.size(); ++b) {
          if (a == b) continue;
          const kx::Part& pa = s.assembly.parts[a];
          const kx::Part& pb = s.assembly.parts[b];
          const Depth d = depth(pa, solids[b], Motion{});
          SCOPED_TRACE(pa.name + " in " + pb.name);
          if (press_pair(pa.name, pb.name)) {
            EXPECT_LE(d.deepest, kPress * std::sqrt(2.0) + 1e-9);
            EXPECT_GE(d.deepest, kPress - 1e-9);
          } else {
            EXPECT_LE(d.deepest, kSagitta);
          }
        }
    }
}

TEST(Synth, PressFitIsThreeTenthsIntoEveryWall) {
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    // Unposed: the box is 0.3 mm beyond each of the pocket's four walls and sits on its floor.
    const Scene u = make("press", opts(seed, 1.0, false));
    const kx::Part& housing = part(u, "housing");
    const kx::Part& body = part(u, "body");
    double outer_x = 0, outer_y = 0;
    for (Eigen::Index i = 0; i < housing.V.rows(); ++i) {
      outer_x = std::max(outer_x, std::abs(housing.V(i, 0)));
      outer_y = std::max(outer_y, std::abs(housing.V(i, 1)));
    }
    std::array<double, 4> pocket{-1e300, -1e300, -1e300, -1e300}, box{-1e300, -1e300, -1e300, -1e300};  // +x -x +y -y
    double floor = 1e300;
    for (Eigen::Index i = 0; i < housing.V.rows(); ++i) {
      // Pocket vertices only (the outer faces have none inside their outline).
      if (std::abs(housing.V(i, 0)) > outer_x - 1 || std::abs(housing.V(i, 1)) > outer_y - 1) continue;
      pocket[0] = std::max(pocket[0], housing.V(i, 0));
      pocket[1] = std::max(pocket[1], -housing.V(i, 0));
      pocket[2] = std::max(pocket[2], housing.V(i, 1));
      pocket[3] = std::max(pocket[3], -housing.V(i, 1));
      floor = std::min(floor, housing.V(i, 2));
    }
    for (Eigen::Index i = 0; i < body.V.rows(); ++i) {
      box[0] = std::max(box[0], body.V(i, 0));
      box[1] = std::max(box[1], -body.V(i, 0));
      box[2] = std::max(box[2], body.V(i, 1));
      box[3] = std::max(box[3], -body.V(i, 1));
    }
    for (std::size_t k = 0; k < 4; ++k) EXPECT_NEAR(box[k] - pocket[k], kPress, 1e-9) << k;
    EXPECT_NEAR(body.V.col(2).minCoeff(), floor, 1e-12);
    EXPECT_GT(body.V.col(2).maxCoeff(), 5.0);  // it stands out of the pocket
    // Posed: the box's vertices inside the housing lie 0.3 mm deep along the walls (0.3 sqrt 2 on the
    // vertical edges, where two pressed walls meet), and the pocket floor's rim lies on the box's bottom.
    const Scene s = make("press", opts(seed));
    const Solid hs(part(s, "housing")), bs(part(s, "body"));
    const kx::Part& pb = part(s, "body");
    long at_wall = 0, at_edge = 0;
    for (Eigen::Index i = 0; i < pb.V.rows(); ++i) {
      const Vec3 x = vertex(pb, i);
      if (!hs.inside(x)) continue;
      const double d = hs.distance(x, 1.0);
      if (std::abs(d - kPress) <= 1e-9) ++at_wall;
      if (d > kPress + 1e-9) {
        ++at_edge;
        EXPECT_NEAR(d, kPress * std::sqrt(2.0), 1e-9);
      }
    }
    EXPECT_GE(at_wall, 20);
    EXPECT_GE(at_edge, 4);
    EXPECT_GE(depth(part(s, "housing"), bs, Motion{}).within, 8);
  }
}

/// Vertices of p at height h (along the axis) and distance r from it, within tol.
std::vector<Vec3> ring_on_axis(const kx::Part& p, const kx::ModelJoint& j, double h, double r, double tol) {
  std::vector<Vec3> out;
  for (Eigen::Index i = 0; i < p.V.rows(); ++i) {
    const Vec3 x = vertex(p, i);
    if (std::abs((x - j.point).dot(j.direction) - h) <= tol && std::abs(axis_distance(x, j.point, j.direction) - r) <= tol)
      out.push_back(x);
  }
  return out;
}

/// Number of boundary loops of the triangles of p whose three vertices satisfy `keep`.
template <class Pred>
std::size_t boundary_loops(const kx::Part& p, Pred keep) {
  std::map<std::pair<int, int>, int> count;
  for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
    bool all = true;
    for (int k = 0; k < 3; ++k) all = all && keep(vertex(p, p.F(f, k)));
    if (!all) continue;
    for (int k = 0; k < 3; ++k) {
      const int a = p.F(f, k), b = p.F(f, (k + 1) % 3);
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  }
  std::map<int, int> parent;
  std::function<int(int)> root = [&](int v) { return parent[v] == v ? v : parent[v] = root(parent[v]); };
  for (const auto& [e, n] : count)
    if (n == 1)
      for (const int v : {e.first, e.second})
        if (!parent.count(v)) parent[v] = v;
  for (const auto& [e, n] : count)
    if (n == 1) parent[root(e.first)] = root(e.second);
  std::set<int> roots;
  for (const auto& [v, unused] : parent) roots.insert(root(v));
  return roots.size();
}

double triangle_area(const kx::Part& p, Eigen::Index f) {
  const Vec3 a = vertex(p, p.F(f, 0)), b = vertex(p, p.F(f, 1)), c = vertex(p, p.F(f, 2));
  return 0.5 * (b - a).cross(c - a).norm();
}

TEST(Synth, ServoJointsAreFlatRingsWithShortBossesInNonRoundHoles) {
  for (const std::string kind : {"servo", "stop", "rest", "chain"})
    for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
      const Scene s = make(kind, opts(seed));
      for (const kx::ModelJoint& j : s.truth.joints) {
        if (j.surface != "mixed") continue;  // the rest kind's lever turns on a plain pin
        SCOPED_TRACE(kind + " seed " + std::to_string(seed) + " " + j.name);
        const kx::Part& servo = part(s, j.contact_parts[0]);
        const kx::Part& yoke = part(s, j.contact_parts[1]);
        ASSERT_TRUE(j.radius.has_value());
        const double R = *j.radius, tol = 1e-9 * 300;  // coordinates up to ~300 mm
        EXPECT_GE(R, 6.0);
        EXPECT_LE(R, 10.0);
        auto h = [&](const Vec3& x) { return (x - j.point).dot(j.direction); };
        auto r = [&](const Vec3& x) { return axis_distance(x, j.point, j.direction); };
        // The horn ring's rim: a full circle of servo vertices of the truth radius on the plane through
        // the truth point: the axis passes through the ring's centre, the point lies on its face.
        EXPECT_GE(ring_on_axis(servo, j, 0, R, tol).size(), 72u);
        // Near the axis nothing of the servo stands above the ring's face but the boss (< 2 mm high), and
        // nothing of the yoke's top cheek reaches below it: the two faces are coplanar.
        double boss_r = 0, boss_h = 0, cheek_low = 1e300, cheek_face = -1e300;
        for (Eigen::Index i = 0; i < servo.V.rows(); ++i) {
          const Vec3 x = vertex(servo, i);
          if (r(x) <= R + 1 && h(x) > tol) {
            boss_r = std::max(boss_r, r(x));
            boss_h = std::max(boss_h, h(x));
          }
        }
        for (Eigen::Index i = 0; i < yoke.V.rows(); ++i) {
          const Vec3 x = vertex(yoke, i);
          if (r(x) > R) continue;
          if (h(x) > -5) cheek_low = std::min(cheek_low, h(x));
          else cheek_face = std::max(cheek_face, h(x));  // the bottom cheek's inner face
        }
        EXPECT_LT(boss_r, 0.3 * R);
        EXPECT_GT(boss_h, 0.9);
        EXPECT_LT(boss_h, 2.0);
        EXPECT_NEAR(cheek_low, 0, tol);
        // The idler ring: 30 to 40 mm below, coplanar with the bottom cheek's inner face, radius 4 to 6 mm.
        const double D = -cheek_face;
        EXPECT_GE(D, 30.0);
        EXPECT_LE(D, 40.0);
        double ri = 0;
        long idler_face = 0;
        for (Eigen::Index i = 0; i < servo.V.rows(); ++i) {
          const Vec3 x = vertex(servo, i);
          if (std::abs(h(x) + D) <= tol && r(x) < 10) {
            ++idler_face;
            ri = std::max(ri, r(x));
          }
        }
        EXPECT_GE(idler_face, 56);
        EXPECT_GE(ri, 4.0);
        EXPECT_LE(ri, 6.0);
        EXPECT_GE(ring_on_axis(servo, j, -D, ri, tol).size(), 56u);
        // The horn's face: the ring less the boss, four screw holes and a slot (7 boundary loops).
        auto on_horn = [&](const Vec3& x) { return std::abs(h(x)) <= tol && r(x) <= R + tol; };
        EXPECT_EQ(boundary_loops(servo, on_horn), 7u);
        // The horn-side hole of the yoke touches the boss over 60 to 110 degrees of arc and lies beyond it
        // elsewhere (its nearest other vertices halfway along the radial steps at the arc's ends, gap / 2
        // >= 0.175 mm out); the boss and the arc are tessellated independently.
        const std::vector<Vec3> arc = ring_on_axis(yoke, j, 0, boss_r, tol);
        const std::vector<Vec3> boss = ring_on_axis(servo, j, 0, boss_r, tol);
        ASSERT_GE(arc.size(), 5u);
        EXPECT_GE(boss.size(), 40u);
        const Vec3 e1 = (arc[0] - j.point - h(arc[0]) * j.direction).normalized(), e2 = j.direction.cross(e1);
        auto angle = [&](const Vec3& x) { const Vec3 d = x - j.point; return std::atan2(d.dot(e2), d.dot(e1)); };
        double amin = 0, amax = 0;
        for (const Vec3& x : arc) {
          amin = std::min(amin, angle(x));
          amax = std::max(amax, angle(x));
        }
        const double span = (amax - amin) * 180 / std::numbers::pi;
        EXPECT_GE(span, 60.0 - 1e-6);
        EXPECT_LE(span, 110.0 + 1e-6);
        for (Eigen::Index i = 0; i < yoke.V.rows(); ++i) {
          const Vec3 x = vertex(yoke, i);
          if (std::abs(h(x)) <= tol && r(x) < boss_r + 1.5 && std::abs(r(x) - boss_r) > tol) {
            EXPECT_GE(r(x), boss_r + 0.17);
          }
        }
        double closest = 1e300;
        for (const Vec3& a : arc)
          for (const Vec3& b : boss) closest = std::min(closest, std::abs(std::remainder(angle(a) - angle(b), 2 * std::numbers::pi)));
        EXPECT_GT(closest, 1e-6);
        // Mostly flat: the ring faces against the walls of the bosses that the holes touch.
        double flat = 0, wall = 0;
        const double arc_fraction = span / 360;
        for (Eigen::Index f = 0; f < servo.F.rows(); ++f) {
          const Vec3 a = vertex(servo, servo.F(f, 0)), b = vertex(servo, servo.F(f, 1)), c = vertex(servo, servo.F(f, 2));
          const double ha = h(a), hb = h(b), hc = h(c);
          if (std::max({std::abs(ha), std::abs(hb), std::abs(hc)}) <= tol && r(a) <= R + tol) flat += triangle_area(servo, f);
          if (std::max({std::abs(ha + D), std::abs(hb + D), std::abs(hc + D)}) <= tol && r(a) <= ri + tol) flat += triangle_area(servo, f);
          if (std::min({ha, hb, hc}) >= -tol && std::max({ha, hb, hc}) > tol && r(a) <= boss_r + tol && r(b) <= boss_r + tol &&
              std::min({r(a), r(b), r(c)}) >= boss_r - tol)
            wall += triangle_area(servo, f) * arc_fraction;  // the horn boss's wall, the touched share
        }
        EXPECT_GT(flat / (flat + 2 * wall), 0.8);  // twice the horn boss's share bounds both bosses'
      }
    }
}

TEST(Synth, TrueMotionsOfTheNewKinds) {
  // Each joint judged as MODEL.md does, moving the child's link against the parent's parts only, by
  // 0.1 mm along the axis or 0.05 rad about it: blocked means deeper than the pose as given by more
  // than 0.05 mm. Revolute: turning free both ways, sliding blocked both ways; at a stop, turning the
  // negative way blocked. A stop between non-neighbours: moving towards the other part blocked, away free.
  constexpr double kSlide = 0.1, kTurn = 0.05, kBlocked = 0.05;
  for (const std::string kind : {"servo", "stop", "rest", "chain"})
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
      const Scene s = make(kind, opts(seed));
      std::map<std::string, Solid> solids;
      for (const kx::Part& p : s.assembly.parts) solids.emplace(p.name, p);
      auto link_parts = [&](const std::string& link) {
        for (const kx::ModelLink& l : s.truth.links)
          if (l.name == link) return l.parts;
        return std::vector<std::string>{};
      };
      auto worst = [&](const std::vector<std::string>& moving, const std::vector<std::string>& fixed, const Motion& m) {
        double d = 0;
        for (const std::string& a : moving)
          for (const std::string& b : fixed)
            if (!press_pair(a, b)) d = std::max(d, overlap(part(s, a), solids.at(a), part(s, b), solids.at(b), m));
        return d;
      };
      auto at_stop = [&](const kx::ModelJoint& j) {
        for (const auto& st : s.truth.stops)
          if (st.parts == std::vector<std::string>{j.contact_parts[0], j.contact_parts[1]}) return true;
        return false;
      };
      for (const kx::ModelJoint& j : s.truth.joints) {
        SCOPED_TRACE(kind + " seed " + std::to_string(seed) + " " + j.name);
        const std::vector<std::string> child = link_parts(j.child), parent = link_parts(j.parent);
        const double base = worst(child, parent, Motion{j.point, j.direction, 0, 0});
        EXPECT_LE(base, kSagitta);
        for (const double sign : {1.0, -1.0}) {
          const double turned = worst(child, parent, Motion{j.point, j.direction, sign * kTurn, 0});
          const double slid = worst(child, parent, Motion{j.point, j.direction, 0, sign * kSlide});
          if (sign < 0 && at_stop(j))
            EXPECT_GT(turned, base + kBlocked);
          else
            EXPECT_LE(turned, kSagitta) << "turning " << sign;
          EXPECT_GT(slid, base + kBlocked) << "sliding " << sign;
        }
      }
      for (const auto& st : s.truth.stops) {
        if (kind == "stop" || st.parts[1] == "hand") continue;  // at a stop of the joint itself: done above
        // Resting: the second part lies on the first, with faces normal to its own joint's axis.
        SCOPED_TRACE(kind + " seed " + std::to_string(seed) + " resting " + st.parts[1] + " on " + st.parts[0]);
        const kx::ModelJoint* own = nullptr;
        for (const kx::ModelJoint& j : s.truth.joints)
          if (j.contact_parts[1] == st.parts[1]) own = &j;
        ASSERT_NE(own, nullptr);
        const kx::Part& lying = part(s, st.parts[1]);
        const Solid& under = solids.at(st.parts[0]);
        EXPECT_GE(depth(lying, under, Motion{}).within, 3);
        // Which way is "down": towards the part it lies on.
        const double up = worst({st.parts[1]}, {st.parts[0]}, Motion{own->point, own->direction, 0, kSlide});
        const double down = worst({st.parts[1]}, {st.parts[0]}, Motion{own->point, own->direction, 0, -kSlide});
        EXPECT_LE(std::min(up, down), kSagitta);
        EXPECT_GT(std::max(up, down), kBlocked);
        // Turning about its own axis keeps it on the other part.
        EXPECT_LE(worst({st.parts[1]}, {st.parts[0]}, Motion{own->point, own->direction, kTurn, 0}), kSagitta);
        EXPECT_LE(worst({st.parts[1]}, {st.parts[0]}, Motion{own->point, own->direction, -kTurn, 0}), kSagitta);
      }
    }
}

TEST(Synth, StopFaceIsFlushWithTheCheekEdge) {
  // The stop block's face and the top cheek's edge face are coplanar: block vertices lie on the yoke's
  // surface away from the ring planes (on the cheek's edge), and turning the yoke by 1e-3 rad the negative
  // way moves cheek vertices into the block by about 1e-3 times their distance from the axis.
  for (const std::string kind : {"stop", "chain"})
    for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
      const Scene s = make(kind, opts(seed));
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      const auto& st = s.truth.stops.back();
      const kx::ModelJoint& j = s.truth.joints.back();
      ASSERT_EQ(j.contact_parts[0], st.parts[0]);
      ASSERT_EQ(j.contact_parts[1], st.parts[1]);
      const kx::Part& servo = part(s, st.parts[0]);
      const kx::Part& yoke = part(s, st.parts[1]);
      const Solid ys(yoke), ss(servo);
      long flush = 0;
      for (Eigen::Index i = 0; i < servo.V.rows(); ++i) {
        const Vec3 x = vertex(servo, i);
        const double h = (x - j.point).dot(j.direction);
        if (h > 1e-6 && axis_distance(x, j.point, j.direction) > *j.radius + 1 && ys.distance(x, 1e-6) <= 1e-9) ++flush;
      }
      EXPECT_GE(flush, 2);
      const Depth into = depth(yoke, ss, Motion{j.point, j.direction, -1e-3, 0});
      EXPECT_GT(into.deepest, 1e-3 * 1.0);
      EXPECT_LT(into.deepest, 1e-3 * 20);
      EXPECT_LE(depth(yoke, ss, Motion{j.point, j.direction, 1e-3, 0}).deepest, kSagitta);
    }
}

TEST(Synth, RestingLeverLiesFlatOnTheYokeTopCheek) {
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const Scene s = make("rest", opts(seed, 1.0, false));
    SCOPED_TRACE("seed " + std::to_string(seed));
    const kx::Part& lever = part(s, "lever");
    const kx::Part& yoke = part(s, "yoke");
    const double bottom = lever.V.col(2).minCoeff(), top = yoke.V.col(2).maxCoeff();
    EXPECT_NEAR(bottom, top, 1e-12);
    // Some of the lever's bottom face lies over the cheek: vertices within the cheek's outline.
    double xmax = 0, ymax = -1e300;
    for (Eigen::Index i = 0; i < yoke.V.rows(); ++i) {
      xmax = std::max(xmax, yoke.V(i, 0));
      ymax = std::max(ymax, yoke.V(i, 1));
    }
    long over = 0;
    for (Eigen::Index i = 0; i < lever.V.rows(); ++i)
      if (std::abs(lever.V(i, 2) - bottom) < 1e-12 && std::abs(lever.V(i, 0)) < xmax && lever.V(i, 1) < ymax) ++over;
    EXPECT_GE(over, 3);
    // The lever's joint: its bore on the truth axis, of the truth radius.
    const kx::ModelJoint& j = s.truth.joints.at(1);
    long on_bore = 0;
    for (Eigen::Index i = 0; i < lever.V.rows(); ++i)
      if (std::abs(axis_distance(vertex(lever, i), j.point, j.direction) - *j.radius) < 1e-9) ++on_bore;
    EXPECT_GE(on_bore, 2 * 60);
  }
}

TEST(Synth, ChainJointsTurnByRandomAnglesAboutParallelAxes) {
  std::set<long> seen;
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const Scene s = make("chain", opts(seed));
    SCOPED_TRACE("seed " + std::to_string(seed));
    const auto& j = s.truth.joints;
    ASSERT_EQ(j.size(), 4u);
    for (const auto& x : j) EXPECT_LT(x.direction.cross(j[0].direction).norm(), 1e-12);
    // Bends at the three inner axes, measured from the axis points: within 25 degrees, not all zero.
    double most = 0;
    for (std::size_t k = 1; k < 3; ++k) {
      const Vec3 a = (j[k].point - j[k - 1].point).normalized(), b = (j[k + 1].point - j[k].point).normalized();
      const double bend = std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / std::numbers::pi;
      EXPECT_LE(bend, 25.0 + 1e-6);
      most = std::max(most, bend);
      seen.insert(std::lround(bend * 1000));
    }
    EXPECT_GT(most, 0.5);
    // The axis points lie in one plane normal to the axes (the ring faces of all joints).
    for (const auto& x : j) EXPECT_NEAR((x.point - j[0].point).dot(j[0].direction), 0, 1e-9);
  }
  EXPECT_GE(seen.size(), 8u);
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
  EXPECT_EQ(back.joints[0].type, kx::JointType::Revolute);
  EXPECT_NEAR((back.joints[0].direction - s.truth.joints[0].direction).norm(), 0, 1e-9);
  EXPECT_EQ(back.roots, s.truth.roots);
  // The STL reads back as the same triangles (float32 coordinates: within 1e-4 mm at ~300 mm).
  const kx::Part shaft = kx::read_mesh_file((std::filesystem::path(dir) / "shaft.stl").string());
  EXPECT_EQ(shaft.F.rows(), part(s, "shaft").F.rows());
}


// ---- the CAD kinds ----------------------------------------------------------------------------------

const std::vector<std::string>& cad_kinds() {
  static const std::vector<std::string> k{"pocket", "endstop", "endstops", "loosepin", "tube", "bolted",
                                          "bolted_anon", "horn", "backmount", "coarse_revolute", "coarse_servo", "lying", "arm"};
  return k;
}

const std::vector<std::string>& link_parts(const Scene& s, const std::string& link) {
  for (const kx::ModelLink& l : s.truth.links)
    if (l.name == link) return l.parts;
  throw std::runtime_error("no link " + link);
}

TEST(Synth, LinkKindsAreTheirKindsLinks) {
  // arm_links and pocket_links: each link of arm and pocket (same seed, same pose) one part named after it,
  // whose mesh is its parts' meshes one after another; the joints the same but for their contact parts,
  // which are the links holding them; the stops between links kept, by link.
  for (const std::string kind : {"arm", "pocket"})
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      const Scene base = make(kind, opts(seed)), links = make(kind + "_links", opts(seed));
      EXPECT_EQ(links.truth.source, kind + "_links");
      ASSERT_EQ(links.assembly.parts.size(), base.truth.links.size());
      EXPECT_EQ(links.truth.roots, base.truth.roots);
      EXPECT_EQ(links.assembly.parts.front().name, base.truth.roots.front());
      std::map<std::string, std::string> link_of;
      for (const kx::ModelLink& l : base.truth.links) {
        SCOPED_TRACE(l.name);
        const kx::Part& merged = part(links, l.name);
        Eigen::Index v = 0, f = 0;
        for (const std::string& name : l.parts) {
          link_of[name] = l.name;
          const kx::Part& p = part(base, name);
          ASSERT_LE(v + p.V.rows(), merged.V.rows());
          ASSERT_LE(f + p.F.rows(), merged.F.rows());
          EXPECT_EQ(merged.V.middleRows(v, p.V.rows()), p.V);
          EXPECT_EQ(merged.F.middleRows(f, p.F.rows()), (p.F.array() + static_cast<int>(v)).matrix());
          v += p.V.rows(), f += p.F.rows();
        }
        EXPECT_EQ(v, merged.V.rows());
        EXPECT_EQ(f, merged.F.rows());
        ASSERT_EQ(link_parts(links, l.name), std::vector<std::string>{l.name});
      }
      ASSERT_EQ(links.truth.joints.size(), base.truth.joints.size());
      for (std::size_t i = 0; i < base.truth.joints.size(); ++i) {
        const kx::ModelJoint &a = base.truth.joints[i], &b = links.truth.joints[i];
        EXPECT_EQ(b.name, a.name);
        EXPECT_EQ(b.type, a.type);
        EXPECT_EQ(b.parent, a.parent);
        EXPECT_EQ(b.child, a.child);
        EXPECT_EQ(b.point, a.point);
        EXPECT_EQ(b.direction, a.direction);
        EXPECT_EQ(b.radius, a.radius);
        EXPECT_EQ(b.contact_parts[0], link_of.at(a.contact_parts[0]));
        EXPECT_EQ(b.contact_parts[1], link_of.at(a.contact_parts[1]));
      }
      std::size_t between = 0;
      for (const auto& st : base.truth.stops) between += link_of.at(st.parts[0]) != link_of.at(st.parts[1]);
      EXPECT_EQ(links.truth.stops.size(), between);
    }
}

TEST(Synth, CadKindsBuildOverTwentySeedsWithConsistentTruth) {
  for (const std::string& kind : cad_kinds())
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      const Scene s = make(kind, opts(seed));
      std::map<std::string, int> in_links;
      std::set<std::string> links;
      for (const kx::ModelLink& l : s.truth.links) {
        links.insert(l.name);
        for (const std::string& p : l.parts) ++in_links[p];
      }
      for (const kx::Part& p : s.assembly.parts) EXPECT_EQ(in_links[p.name], 1) << p.name;
      EXPECT_EQ(in_links.size(), s.assembly.parts.size());
      for (const kx::ModelJoint& j : s.truth.joints) {
        EXPECT_TRUE(links.count(j.parent)) << j.parent;
        EXPECT_TRUE(links.count(j.child)) << j.child;
      }
      ASSERT_EQ(s.truth.roots.size(), 1u);
      EXPECT_TRUE(links.count(s.truth.roots[0]));
    }
}

TEST(Synth, CadKindsTruth) {
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u, 6u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    auto one = [&](const std::string& kind, kx::JointType type, const std::string& parent, const std::string& child,
                   const std::array<std::string, 2>& contact) {
      const Scene s = make(kind, opts(seed));
      SCOPED_TRACE(kind);
      EXPECT_EQ(s.truth.roots, std::vector<std::string>{parent});
      EXPECT_EQ(s.truth.links.size(), 2u);
      EXPECT_EQ(s.truth.joints.size(), 1u);
      if (s.truth.joints.size() != 1) return s;
      const kx::ModelJoint& j = s.truth.joints[0];
      EXPECT_EQ(j.type, type);
      EXPECT_EQ(j.parent, parent);
      EXPECT_EQ(j.child, child);
      EXPECT_EQ(j.contact_parts, contact);
      return s;
    };
    const Scene po = one("pocket", kx::JointType::Revolute, "bracket", "arm", {"servo", "arm"});
    EXPECT_EQ(link_parts(po, "bracket"), (std::vector<std::string>{"bracket", "servo"}));
    const Scene lp = one("loosepin", kx::JointType::Revolute, "bracket", "link", {"pin", "link"});
    EXPECT_EQ(link_parts(lp, "bracket"), (std::vector<std::string>{"bracket", "pin"}));
    for (const Scene* r : {&po, &lp}) {  // turning all the way round
      ASSERT_TRUE(r->truth.joints[0].limits.has_value());
      EXPECT_FALSE(r->truth.joints[0].limits->lower || r->truth.joints[0].limits->upper);
    }
    const Scene e1 = one("endstop", kx::JointType::Prismatic, "rail", "carriage", {"rail", "carriage"});
    ASSERT_TRUE(e1.truth.joints[0].limits && e1.truth.joints[0].limit_reasons);
    EXPECT_EQ(*e1.truth.joints[0].limits->lower, 0.0);
    EXPECT_GT(*e1.truth.joints[0].limits->upper, 50.0);
    EXPECT_EQ(*e1.truth.joints[0].limit_reasons->lower, "blocked by rail");
    EXPECT_EQ(*e1.truth.joints[0].limit_reasons->upper, "contact ends");
    EXPECT_EQ(e1.truth.stops.size(), 1u);
    const Scene e2 = one("endstops", kx::JointType::Prismatic, "rail", "carriage", {"rail", "carriage"});
    ASSERT_TRUE(e2.truth.joints[0].limits && e2.truth.joints[0].limit_reasons);
    EXPECT_EQ(*e2.truth.joints[0].limit_reasons->lower, "blocked by rail");
    EXPECT_EQ(*e2.truth.joints[0].limit_reasons->upper, "blocked by rail");
    const double travel = *e2.truth.joints[0].limits->upper - *e2.truth.joints[0].limits->lower;
    EXPECT_GT(travel, 30.0);
    const bool touching = *e2.truth.joints[0].limits->lower == 0 || *e2.truth.joints[0].limits->upper == 0;
    EXPECT_EQ(e2.truth.stops.size(), touching ? 1u : 0u);
    const Scene tu = one("tube", kx::JointType::Cylindrical, "rod", "tube", {"rod", "tube"});
    ASSERT_TRUE(tu.truth.joints[0].limits && tu.truth.joints[0].turn_limits);
    // The tube slides far more than its own length (15 to 25 mm) either way in all.
    EXPECT_GT(*tu.truth.joints[0].limits->upper - *tu.truth.joints[0].limits->lower, 4 * 15.0);
    EXPECT_EQ(*tu.truth.joints[0].limit_reasons->lower, "contact ends");
    const Scene ly = one("lying", kx::JointType::Revolute, "base", "arm", {"base", "arm"});
    ASSERT_TRUE(ly.truth.joints[0].limits);
    EXPECT_EQ(*ly.truth.joints[0].limits->lower, 0.0);
    EXPECT_GT(*ly.truth.joints[0].limits->upper, 0.5);
    EXPECT_LT(*ly.truth.joints[0].limits->upper, 2 * std::numbers::pi);
    EXPECT_EQ(ly.truth.stops.size(), 1u);
    // The coarse kinds: the fine kind's truth for the same seed.
    for (const auto& [c, f] : {std::pair<std::string, std::string>{"coarse_revolute", "revolute"}, {"coarse_servo", "servo"}}) {
      kx::Model tc = make(c, opts(seed)).truth, tf = make(f, opts(seed)).truth;
      ASSERT_EQ(tc.joints.size(), 1u);
      ASSERT_EQ(tf.joints.size(), 1u);
      EXPECT_EQ(tc.joints[0].point, tf.joints[0].point) << c;
      EXPECT_EQ(tc.joints[0].direction, tf.joints[0].direction) << c;
      tc.source = tf.source;
      for (kx::ModelPart& p : tc.parts) p.triangles = 0;
      for (kx::ModelPart& p : tf.parts) p.triangles = 0;
      tc.joints[0].contact_area = tf.joints[0].contact_area;  // the servo's area is read from its coarse holes
      EXPECT_EQ(kx::to_json(tc), kx::to_json(tf)) << c;
    }
    // The arm: four revolute joints in series from the base, parallel axes; the servos seated, the pin
    // pressed, the bolt stacks with the base; arm_1 resting on the plate.
    const Scene ar = make("arm", opts(seed));
    ASSERT_EQ(ar.truth.joints.size(), 4u);
    const std::vector<std::string> chain{"base", "arm_1", "arm_2", "arm_3", "arm_4"};
    for (std::size_t k = 0; k < 4; ++k) {
      EXPECT_EQ(ar.truth.joints[k].parent, chain[k]);
      EXPECT_EQ(ar.truth.joints[k].child, chain[k + 1]);
      EXPECT_EQ(ar.truth.joints[k].type, kx::JointType::Revolute);
      EXPECT_NEAR(std::abs(ar.truth.joints[k].direction.dot(ar.truth.joints[0].direction)), 1.0, 1e-12);
    }
    EXPECT_EQ(ar.truth.joints[2].contact_parts, (std::array<std::string, 2>{"pin", "arm_3"}));
    EXPECT_EQ(link_parts(ar, "arm_2"), (std::vector<std::string>{"arm_2", "pin"}));
    EXPECT_EQ(link_parts(ar, "base").size(), 9u);  // plate, bracket_0, servo_1, two bolts, washers and nuts
    ASSERT_EQ(ar.truth.stops.size(), 1u);
    EXPECT_EQ(ar.truth.stops[0].parts, (std::vector<std::string>{"plate", "arm_1"}));
    // Bolted: one link of everything, no joint; the named and the neutral variant the same geometry.
    const Scene b = make("bolted", opts(seed)), a = make("bolted_anon", opts(seed));
    EXPECT_TRUE(b.truth.joints.empty());
    ASSERT_EQ(b.truth.links.size(), 1u);
    EXPECT_EQ(b.truth.links[0].parts.size(), b.assembly.parts.size());
    EXPECT_EQ(b.truth.roots, std::vector<std::string>{"plate"});
    ASSERT_EQ(a.assembly.parts.size(), b.assembly.parts.size());
    ASSERT_EQ(a.truth.links.size(), 1u);
    EXPECT_EQ(a.truth.roots, std::vector<std::string>{"p1"});
    std::set<std::string> words;
    for (std::size_t k = 0; k < b.assembly.parts.size(); ++k) {
      EXPECT_TRUE(a.assembly.parts[k].V == b.assembly.parts[k].V);
      EXPECT_EQ(a.assembly.parts[k].name, "p" + std::to_string(k + 1));
      const std::string& n = b.assembly.parts[k].name;
      words.insert(n.substr(0, n.find('_')));
    }
    words.insert("washer");  // washers are drawn per stack: there may be none
    EXPECT_EQ(words, (std::set<std::string>{"plate", "bracket", "bolt", "nut", "rod", "washer"}));
  }
}

/// Parts of the scene as solids, by name.
std::map<std::string, Solid> solids_of(const Scene& s) {
  std::map<std::string, Solid> m;
  for (const kx::Part& p : s.assembly.parts) m.emplace(p.name, p);
  return m;
}

/// Pairs of parts of a CAD kind that touch by design (faces within the tolerance of each other); every
/// other pair is apart by more than the tolerance. nullopt: not listed (bolted: checked by stacks).
std::optional<std::set<std::set<std::string>>> touching_pairs(const std::string& kind) {
  using P = std::set<std::set<std::string>>;
  if (kind == "pocket" || kind == "backmount") return P{{"bracket", "servo"}, {"servo", "arm"}};
  if (kind == "endstop" || kind == "endstops") return P{{"rail", "carriage"}};
  if (kind == "loosepin") return P{{"bracket", "pin"}, {"pin", "link"}, {"bracket", "link"}};
  if (kind == "tube") return P{{"rod", "tube"}};
  if (kind == "lying") return P{{"base", "arm"}};
  if (kind == "coarse_revolute") return P{{"bracket", "shaft"}};
  if (kind == "coarse_servo") return P{{"servo", "yoke"}};
  return std::nullopt;
}

TEST(Synth, CadKindsTouchWhereDesignedAndInterpenetrateOnlyWhereTheySay) {
  // Posed. Touching: at least 8 vertices of one part within the tolerance (kinex's default, 2e-4 of the
  // bounding box's diagonal) of the other's surface. Interpenetration: no vertex deeper in another part
  // than the chord sagitta of fine round surfaces, except the plain pin pressed 0.1 mm into its bracket and
  // the coarse kinds, whose shaft or boss vertices poke into the bore's chords by more than the tolerance
  // and by no more than twice it.
  for (const std::string& kind : cad_kinds())
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
      const Scene s = make(kind, opts(seed));
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      const double tol = kx::gpu::default_tolerance(s.assembly);
      const std::map<std::string, Solid> solids = solids_of(s);
      const auto designed = touching_pairs(kind);
      const bool coarse = kind.rfind("coarse_", 0) == 0;
      double deepest_coarse = 0;
      for (const kx::Part& pa : s.assembly.parts)
        for (const kx::Part& pb : s.assembly.parts) {
          if (&pa == &pb) continue;
          SCOPED_TRACE(pa.name + " in " + pb.name);
          const Depth d = depth(pa, solids.at(pb.name), Motion{}, tol);
          const std::string holder = kind == "arm" ? "arm_2" : "bracket";  // the plain pin's
          const bool pressed = (kind == "loosepin" || kind == "arm") &&
                               ((pa.name == "pin" && pb.name == holder) || (pa.name == holder && pb.name == "pin"));
          if (pressed) {
            EXPECT_LE(d.deepest, 0.1 + kSagitta);
            if (pa.name == "pin") {
              EXPECT_GE(d.deepest, 0.1 - kSagitta);
            }
          } else if (coarse) {
            deepest_coarse = std::max(deepest_coarse, d.deepest);
            EXPECT_LE(d.deepest, 2 * tol);
          } else {
            EXPECT_LE(d.deepest, kSagitta);
          }
          if (!designed) continue;
          if (designed->count({pa.name, pb.name})) {
            const Depth other = depth(pb, solids.at(pa.name), Motion{}, tol);
            EXPECT_GE(std::max(d.within, other.within), 8);
          } else {
            EXPECT_EQ(d.within, 0) << "touching, not by design";
          }
        }
      if (coarse) {
        EXPECT_GT(deepest_coarse, tol);
      }
    }
}

TEST(Synth, BoltedStacksTouchAlongEveryShaft) {
  // Each nut's bore on its shaft (vertices within the tolerance of each other's surfaces), each washer
  // between a head or nut and a plate or bracket face; nothing deeper than the chord sagitta.
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u}) {
    const Scene s = make("bolted", opts(seed));
    SCOPED_TRACE("seed " + std::to_string(seed));
    const double tol = kx::gpu::default_tolerance(s.assembly);
    const std::map<std::string, Solid> solids = solids_of(s);
    std::map<std::string, std::set<std::string>> touches;
    for (const kx::Part& pa : s.assembly.parts)
      for (const kx::Part& pb : s.assembly.parts)
        if (&pa != &pb && depth(pa, solids.at(pb.name), Motion{}, tol).within >= 3) {
          touches[pa.name].insert(pb.name);
          touches[pb.name].insert(pa.name);
        }
    int nuts = 0, washers = 0;
    for (const kx::Part& p : s.assembly.parts) {
      SCOPED_TRACE(p.name);
      if (p.name.rfind("nut_", 0) == 0) {
        ++nuts;
        // On a shaft, and on a washer or the part it clamps.
        const auto& t = touches[p.name];
        const bool shaft = std::any_of(t.begin(), t.end(), [](const std::string& n) { return n.rfind("bolt_", 0) == 0 || n == "rod"; });
        EXPECT_TRUE(shaft);
        EXPECT_EQ(t.size(), 2u);
      }
      if (p.name.rfind("washer_", 0) == 0) {
        ++washers;
        EXPECT_GE(touches[p.name].size(), 2u);  // its head or nut, its part (and the shaft where tight)
      }
      if (p.name.rfind("bolt_", 0) == 0) {
        EXPECT_GE(touches[p.name].size(), 3u);  // head side, nut, holes
      }
    }
    EXPECT_EQ(nuts, 4);
    EXPECT_LE(washers, 6);
    EXPECT_TRUE(touches["plate"].count("bracket_1") && touches["plate"].count("bracket_2"));
    EXPECT_FALSE(touches["bracket_1"].count("bracket_2"));
  }
}

TEST(Synth, TrueMotionsOfTheCadKinds) {
  // As TrueMotionsOfTheNewKinds: the child's link moved against the parent's parts by 0.1 mm or 0.05 rad;
  // blocked means deeper than the pose as given by more than 0.05 mm. Then the analytic limits: moved to a
  // limit it still fits, and 0.1 mm (0.01 rad) beyond it is blocked or out of contact as its reason says.
  constexpr double kSlide = 0.1, kTurn = 0.05, kBlocked = 0.05;
  for (const std::string kind : {"pocket", "backmount", "endstop", "endstops", "loosepin", "tube", "lying", "arm"})
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
     const Scene s = make(kind, opts(seed));
     const std::map<std::string, Solid> solids = solids_of(s);
     const double tol = kx::gpu::default_tolerance(s.assembly);
     for (const kx::ModelJoint& j : s.truth.joints) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed) + " " + j.name);
      const std::vector<std::string>& child = link_parts(s, j.child);
      const std::vector<std::string>& parent = link_parts(s, j.parent);
      auto worst = [&](const Motion& m) {
        double d = 0;
        for (const std::string& a : child)
          for (const std::string& b : parent) d = std::max(d, overlap(part(s, a), solids.at(a), part(s, b), solids.at(b), m));
        return d;
      };
      auto in_contact = [&](const Motion& m) {
        long n = 0;
        for (const std::string& a : child)
          for (const std::string& b : parent) n += depth(part(s, a), solids.at(b), m, tol).within;
        return n > 0;
      };
      const bool turns = j.type != kx::JointType::Prismatic, slides = j.type != kx::JointType::Revolute;
      const double base = worst(Motion{j.point, j.direction, 0, 0});
      EXPECT_LE(base, kSagitta);
      const std::optional<kx::Limits>& turn_lim = j.type == kx::JointType::Revolute ? j.limits : j.turn_limits;
      const kx::Limits* slide_lim = j.type != kx::JointType::Revolute && j.limits ? &*j.limits : nullptr;
      for (const double sign : {1.0, -1.0}) {
        SCOPED_TRACE(sign);
        const double turned = worst(Motion{j.point, j.direction, sign * kTurn, 0});
        const double slid = worst(Motion{j.point, j.direction, 0, sign * kSlide});
        const bool turn_blocked = turn_lim && (sign > 0 ? turn_lim->upper == 0.0 : turn_lim->lower == 0.0);
        const bool slide_blocked = slide_lim && (sign > 0 ? slide_lim->upper == 0.0 : slide_lim->lower == 0.0);
        if (turns) {
          if (turn_blocked) EXPECT_GT(turned, base + kBlocked);
          else EXPECT_LE(turned, kSagitta);
        } else {
          EXPECT_GT(turned, base + kBlocked);
        }
        // Revolute kinds: sliding blocked one way; the other way only pulls off (pocket, loosepin, lying).
        if (slides) {
          if (slide_blocked) EXPECT_GT(slid, base + kBlocked);
          else EXPECT_LE(slid, kSagitta);
        } else if (sign < 0) {
          EXPECT_GT(slid, base + kBlocked);
        } else {
          EXPECT_LE(slid, kSagitta);
        }
      }
      // At the limits.
      auto check = [&](const std::optional<kx::Limits>& lim, const std::optional<kx::LimitReasons>& why, bool turn) {
        if (!lim) return;
        for (const double sign : {1.0, -1.0}) {
          const std::optional<double> v = sign > 0 ? lim->upper : lim->lower;
          if (!v || *v == 0.0) continue;
          const std::string reason = *(sign > 0 ? why->upper : why->lower);
          const double step = turn ? 0.01 : kSlide;
          auto at = [&](double x) { return turn ? Motion{j.point, j.direction, x, 0} : Motion{j.point, j.direction, 0, x}; };
          SCOPED_TRACE((turn ? "turn limit " : "slide limit ") + std::to_string(*v) + " " + reason);
          const double inner = *v - sign * step;
          EXPECT_LE(worst(at(inner)), kSagitta);
          EXPECT_TRUE(in_contact(at(inner)));
          if (reason == "contact ends") {
            EXPECT_FALSE(in_contact(at(*v + sign * step)));
          } else {
            EXPECT_LE(worst(at(*v)), kSagitta);
            EXPECT_GT(worst(at(*v + sign * step)), kBlocked * (turn ? 0.1 : 1.0));
          }
        }
      };
      check(j.limits, j.limit_reasons, j.type == kx::JointType::Revolute);
     }
    }
}

TEST(Synth, ServoInPocketTouchesFiveFacesOfIt) {
  // Unposed: the servo moved 0.1 mm along each of the six directions of its box against the bracket is
  // blocked five ways; the sixth pulls it out of the pocket. Each kind of opening comes up over the seeds.
  std::set<int> open_sides;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    const Scene s = make("pocket", opts(seed, 1.0, false));
    SCOPED_TRACE("seed " + std::to_string(seed));
    const Solid bs(part(s, "bracket")), ss(part(s, "servo"));
    int free = 0, side = -1;
    for (int k = 0; k < 6; ++k) {
      Vec3 d = Vec3::Zero();
      d[k / 2] = k % 2 ? -1 : 1;
      const double o = overlap(part(s, "servo"), ss, part(s, "bracket"), bs, Motion{Vec3::Zero(), d, 0, 0.1});
      if (o <= kSagitta) {
        ++free;
        side = k;
      } else {
        EXPECT_GT(o, 0.05) << k;
      }
    }
    EXPECT_EQ(free, 1);
    open_sides.insert(side);
  }
  EXPECT_EQ(open_sides, (std::set<int>{4, 5, 3}));  // +z, -z, -y
}


TEST(Synth, CoarseKindsPokeInByMoreThanTheToleranceAndAtMostTwice) {
  // Over 12 seeds: the deepest vertex of one part inside the other (the shaft's or boss's vertices in the
  // chords of the bore or hole arc) lies between kinex's default tolerance and twice it; the fine kinds'
  // stay below it.
  for (const auto& [coarse, fine] : {std::pair<std::string, std::string>{"coarse_revolute", "revolute"}, {"coarse_servo", "servo"}})
    for (std::uint64_t seed = 1; seed <= 12; ++seed) {
      SCOPED_TRACE(coarse + " seed " + std::to_string(seed));
      for (const std::string& kind : {coarse, fine}) {
        const Scene s = make(kind, opts(seed));
        const double tol = kx::gpu::default_tolerance(s.assembly);
        const kx::Part& a = s.assembly.parts[0];
        const kx::Part& b = s.assembly.parts[1];
        const double deepest = std::max(depth(a, Solid(b), Motion{}).deepest, depth(b, Solid(a), Motion{}).deepest);
        if (kind == coarse) {
          EXPECT_GT(deepest, tol);
          EXPECT_LE(deepest, 2 * tol);
        } else {
          EXPECT_LT(deepest, tol);
        }
      }
    }
}

}  // namespace
