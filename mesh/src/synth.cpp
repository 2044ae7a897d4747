// Mechanisms with known joints (see synth.h).
//
// Conventions
// - Lengths are in mm.
// - Every part is a closed 2-manifold triangle mesh, each face counter-clockwise seen from outside, so its
//   signed volume is positive. Adjacent faces share vertices by index; no two vertices coincide.
// - Each mechanism is modelled in a local frame whose z axis is the joint axis, with the origin at the
//   centre of the parent's bearing (so the origin is the axis point nearest the contact's centroid).
//   make() then moves geometry and truth together by one rigid pose.
// - Parts are built from "chains" of rings: a ring is a closed polygon, counter-clockwise about the z axis
//   and star-shaped from it, placed at height z (or a single vertex on the axis). A chain lists the rings
//   of a part's cross-section outline in counter-clockwise order in the (radius, z) half-plane, e.g.
//   bottom centre -> bottom rim -> top rim -> top centre for a solid, or outer bottom -> outer top ->
//   inner top -> inner bottom (closed) for a block with a hole. Consecutive rings at different heights
//   are joined by a wall (equal vertex counts, vertex j to vertex j, subdivided along the wall); rings at
//   one height are joined by zipping the two polygons by angle (any vertex counts); an axis vertex is
//   joined to its ring by a fan. That order makes every face outward.

#include "kx/mesh/synth.h"

#include "kx/mesh/io.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <random>
#include <utility>

namespace kx::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2 * kPi;

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Polygon = std::vector<Vec2>;

// ---- random numbers ------------------------------------------------------------------------------

/// mt19937_64 is specified bit for bit by the standard; the mapping to doubles is ours, so a seed gives
/// the same geometry with every standard library.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : gen_(seed) {}
  std::uint64_t bits() { return gen_(); }
  /// Uniform in [0, 1): the top 53 bits of one draw.
  double unit() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * unit(); }
  /// Uniform in {0, ..., n-1}, n > 0.
  std::size_t index(std::size_t n) {
    const auto k = static_cast<std::size_t>(unit() * static_cast<double>(n));
    return std::min(k, n - 1);
  }

 private:
  std::mt19937_64 gen_;
};

// ---- resolution ----------------------------------------------------------------------------------

/// Segment counts at a resolution: every count is a base count at resolution 1 times the resolution.
struct Res {
  double r = 1;
  /// Segments of a full circle (at least 12).
  int circle(double base) const { return std::max(12, static_cast<int>(std::lround(base * r))); }
  /// Segments of a straight edge of `length` mm whose segments are about `spacing` mm at resolution 1
  /// (at least 2: a polygon zipped to a hole needs vertices between its corners).
  int edge(double length, double spacing) const {
    return std::max(2, static_cast<int>(std::ceil(length * r / spacing - 1e-9)));
  }
  /// Wall subdivision step (mm) for a nominal `step` at resolution 1.
  double step(double base) const { return base / r; }
};

/// n, or n + 1 where n equals `other`: mating surfaces must not share a segment count.
int distinct(int n, int other) { return n == other ? n + 1 : n; }

// ---- polygons (counter-clockwise about the origin) -----------------------------------------------

/// Regular n-gon inscribed in the circle of radius r, first vertex at angle `phase`.
Polygon circle(double r, int n, double phase) {
  Polygon p(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const double a = phase + kTwoPi * j / n;
    p[static_cast<std::size_t>(j)] = Vec2(r * std::cos(a), r * std::sin(a));
  }
  return p;
}

/// w x h rectangle centred on the origin, vertices exactly at its four corners, each side of width w cut
/// into nx segments and each side of height h into ny.
Polygon rectangle(double w, double h, int nx, int ny) {
  const std::array<Vec2, 4> c{Vec2(-w / 2, -h / 2), Vec2(w / 2, -h / 2), Vec2(w / 2, h / 2), Vec2(-w / 2, h / 2)};
  const std::array<int, 4> n{nx, ny, nx, ny};
  Polygon p;
  for (int s = 0; s < 4; ++s) {
    const Vec2& a = c[static_cast<std::size_t>(s)];
    const Vec2& b = c[static_cast<std::size_t>((s + 1) % 4)];
    const int k = n[static_cast<std::size_t>(s)];
    p.push_back(a);
    for (int i = 1; i < k; ++i) p.push_back(a + (b - a) * (static_cast<double>(i) / k));
  }
  return p;
}

/// D profile: the circle of radius r with a flat at x = d (0 < d < r). The two flat/arc junctions are
/// vertices, exactly on the circle; the arc gets about n_full * (its share of the circle) segments, the
/// flat n_flat segments.
Polygon d_profile(double r, double d, int n_full, int n_flat) {
  const double alpha = std::acos(d / r);
  const double h = std::sqrt(r * r - d * d);
  const int n_arc = std::max(4, static_cast<int>(std::lround(n_full * (kPi - alpha) / kPi)));
  Polygon p;
  p.emplace_back(d, h);  // junction, top of the flat
  for (int j = 1; j < n_arc; ++j) {
    const double a = alpha + (kTwoPi - 2 * alpha) * j / n_arc;
    p.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  p.emplace_back(d, -h);  // junction, bottom of the flat
  for (int i = 1; i < n_flat; ++i) p.emplace_back(d, -h + 2 * h * i / n_flat);
  return p;
}

// ---- meshes --------------------------------------------------------------------------------------

struct Mesh {
  std::vector<Vec3> v;
  std::vector<std::array<std::int32_t, 3>> f;
};

/// A closed polygon at height z; an empty polygon stands for the one vertex (0, 0, z) on the axis.
struct Ring {
  Polygon poly;
  double z = 0;
};

double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Angle of p about the origin in [0, 2 pi).
double angle_of(const Vec2& p) {
  double a = std::atan2(p.y(), p.x());
  if (a < 0) a += kTwoPi;
  return a;
}

/// Builds one part from chains of rings (see the file comment for the orientation convention).
class Builder {
 public:
  /// `wall_step`: the longest a wall segment may be (mm) before the wall is cut by intermediate rings.
  explicit Builder(double wall_step) : step_(wall_step) {}

  /// `closed`: the last ring joins the first (a part with a through hole); otherwise the chain starts
  /// and ends with axis vertices.
  void chain(const std::vector<Ring>& rings, bool closed) {
    std::vector<std::vector<std::int32_t>> idx;
    idx.reserve(rings.size());
    for (const Ring& r : rings) idx.push_back(place(r.poly, r.z));
    const std::size_t n = rings.size();
    const std::size_t links = closed ? n : n - 1;
    for (std::size_t k = 0; k < links; ++k) {
      const std::size_t l = (k + 1) % n;
      connect(rings[k], idx[k], rings[l], idx[l]);
    }
  }

  Mesh take() { return std::move(m_); }

 private:
  std::vector<std::int32_t> place(const Polygon& poly, double z) {
    std::vector<std::int32_t> idx;
    if (poly.empty()) {
      idx.push_back(add(Vec3(0, 0, z)));
      return idx;
    }
    idx.reserve(poly.size());
    for (const Vec2& p : poly) idx.push_back(add(Vec3(p.x(), p.y(), z)));
    return idx;
  }

  std::int32_t add(const Vec3& p) {
    m_.v.push_back(p);
    return static_cast<std::int32_t>(m_.v.size() - 1);
  }

  void tri(std::int32_t a, std::int32_t b, std::int32_t c) { m_.f.push_back({a, b, c}); }

  void connect(const Ring& a, const std::vector<std::int32_t>& ia, const Ring& b,
               const std::vector<std::int32_t>& ib) {
    if (a.poly.empty()) {  // fan from an axis vertex (a bottom cap)
      const std::size_t m = ib.size();
      for (std::size_t j = 0; j < m; ++j) tri(ia[0], ib[(j + 1) % m], ib[j]);
    } else if (b.poly.empty()) {  // fan to an axis vertex (a top cap)
      const std::size_t m = ia.size();
      for (std::size_t j = 0; j < m; ++j) tri(ia[j], ia[(j + 1) % m], ib[0]);
    } else if (a.z == b.z) {
      zip(a.poly, ia, b.poly, ib);
    } else {
      wall(a, ia, b, ib);
    }
  }

  /// Quads between two rings of equal vertex count, cut into k bands by intermediate rings so that no
  /// segment is longer than the wall step.
  void wall(const Ring& a, const std::vector<std::int32_t>& ia, const Ring& b, const std::vector<std::int32_t>& ib) {
    if (a.poly.size() != b.poly.size()) throw RuntimeFailure("synth: wall between rings of different sizes");
    double longest = std::abs(b.z - a.z);
    for (std::size_t j = 0; j < a.poly.size(); ++j)
      longest = std::max(longest, std::hypot((b.poly[j] - a.poly[j]).norm(), b.z - a.z));
    const int k = std::max(1, static_cast<int>(std::ceil(longest / step_ - 1e-9)));
    std::vector<std::int32_t> lo = ia;
    for (int s = 1; s <= k; ++s) {
      std::vector<std::int32_t> hi;
      if (s == k) {
        hi = ib;
      } else {
        const double t = static_cast<double>(s) / k;
        Polygon mid(a.poly.size());
        // a + (b - a) t: exactly a where a and b agree (a straight prism keeps its cross-section).
        for (std::size_t j = 0; j < a.poly.size(); ++j) mid[j] = a.poly[j] + (b.poly[j] - a.poly[j]) * t;
        hi = place(mid, a.z + (b.z - a.z) * t);
      }
      const std::size_t m = lo.size();
      for (std::size_t j = 0; j < m; ++j) {
        const std::size_t jn = (j + 1) % m;
        tri(lo[j], lo[jn], hi[jn]);
        tri(lo[j], hi[jn], hi[j]);
      }
      lo = std::move(hi);
    }
  }

  /// Triangulates the flat annulus between two polygons at one height by walking both in angle order.
  /// Valid where every triangle comes out with the same orientation: then they tile the annulus exactly
  /// once (checked, as a guard against dimensions that break the star-shape assumption).
  void zip(const Polygon& pa, const std::vector<std::int32_t>& ia, const Polygon& pb,
           const std::vector<std::int32_t>& ib) {
    const std::size_t n = pa.size(), m = pb.size();
    auto start = [](const Polygon& p) {
      std::size_t best = 0;
      for (std::size_t k = 1; k < p.size(); ++k)
        if (angle_of(p[k]) < angle_of(p[best])) best = k;
      return best;
    };
    const std::size_t sa = start(pa), sb = start(pb);
    // Unwrapped angle of the k-th vertex after the start (k = size gives the start again, plus 2 pi).
    auto unwrapped = [](const Polygon& p, std::size_t s, std::size_t k) {
      const double a = angle_of(p[(s + k) % p.size()]);
      return k == p.size() ? a + kTwoPi : a;
    };
    std::size_t i = 0, j = 0;
    int sign = 0;
    while (i < n || j < m) {
      const bool advance_a = j == m || (i < n && unwrapped(pa, sa, i + 1) <= unwrapped(pb, sb, j + 1));
      const std::size_t a0 = (sa + i) % n, b0 = (sb + j) % m;
      std::array<std::size_t, 3> t{};  // vertex ids: < n in pa, >= n in pb
      if (advance_a) {
        t = {a0, (sa + i + 1) % n, n + b0};
        ++i;
      } else {
        t = {a0, n + (sb + j + 1) % m, n + b0};
        ++j;
      }
      auto pt = [&](std::size_t q) { return q < n ? pa[q] : pb[q - n]; };
      auto id = [&](std::size_t q) { return q < n ? ia[q] : ib[q - n]; };
      const Vec2 e1 = pt(t[1]) - pt(t[0]), e2 = pt(t[2]) - pt(t[0]);
      const double c = cross2(e1, e2);
      const int s = c > 1e-9 * e1.norm() * e2.norm() ? 1 : c < -1e-9 * e1.norm() * e2.norm() ? -1 : 0;
      if (s == 0 || (sign != 0 && s != sign)) throw RuntimeFailure("synth: annulus zip produced a folded triangle");
      sign = s;
      tri(id(t[0]), id(t[1]), id(t[2]));
    }
  }

  double step_;
  Mesh m_;
};

/// Solid of revolution of an (r, z) profile, counter-clockwise in the (r, z) half-plane, starting and
/// ending on the axis (r = 0): n segments, first vertex of every ring at angle `phase`.
Mesh revolve(const std::vector<Vec2>& profile, int n, double phase, double wall_step) {
  std::vector<Ring> rings;
  for (const Vec2& rz : profile) rings.push_back({rz.x() == 0 ? Polygon{} : circle(rz.x(), n, phase), rz.y()});
  Builder b(wall_step);
  b.chain(rings, false);
  return b.take();
}

/// The region between `outer` and `inner` (a block with a through hole) extruded from z0 to z1.
Mesh prism_with_hole(const Polygon& outer, const Polygon& inner, double z0, double z1, double wall_step) {
  Builder b(wall_step);
  b.chain({{outer, z0}, {outer, z1}, {inner, z1}, {inner, z0}}, true);
  return b.take();
}

/// A solid prism of `poly` from z0 to z1, caps fanned from the axis.
Mesh solid_prism(const Polygon& poly, double z0, double z1, double wall_step) {
  Builder b(wall_step);
  b.chain({{{}, z0}, {poly, z0}, {poly, z1}, {{}, z1}}, false);
  return b.take();
}

// ---- mechanisms ----------------------------------------------------------------------------------

struct LocalPart {
  std::string name;
  Mesh mesh;
};

/// One mechanism in its own frame: parts (the root first), links, root link and joints.
struct Mechanism {
  std::vector<LocalPart> parts;
  std::vector<ModelLink> links;
  std::string root;
  std::vector<ModelJoint> joints;
};

/// Each part its own link.
std::vector<ModelLink> own_links(const std::vector<LocalPart>& parts) {
  std::vector<ModelLink> l;
  for (const LocalPart& p : parts) l.push_back({p.name, {p.name}});
  return l;
}

/// A joint about the local z axis through the origin.
ModelJoint joint(const std::string& parent, const std::string& child, const std::string& type,
                 std::optional<double> radius, const std::string& surface, double area) {
  ModelJoint j;
  j.name = parent + "__" + child;
  j.type = type;
  j.parent = parent;
  j.child = child;
  j.point = Vec3(0, 0, 0);
  j.direction = Vec3(0, 0, 1);
  j.contact_parts = {parent, child};
  j.contact_area = area;  // nominal area of the child's mating surfaces
  j.surface = surface;
  j.radius = radius;
  j.reason = "generator truth";
  return j;
}

/// Phases for two coaxial circles of n1 and n2 segments such that no vertex of one lies at the angle of
/// a vertex of the other: angle differences between the two vertex sets form a lattice of spacing
/// 2 pi gcd / (n1 n2), and the second phase sits between 1/4 and 3/4 of the way between lattice points.
std::pair<double, double> phases(Rng& rng, int n1, int n2) {
  const double p1 = rng.uniform(0, kTwoPi / n1);
  const double lattice = kTwoPi * std::gcd(n1, n2) / (static_cast<double>(n1) * n2);
  return {p1, p1 + rng.uniform(0.25, 0.75) * lattice};
}

/// Shaft with two shoulders turning in the round bore of a block. `clearance`: radial gap between
/// shaft and bore (0 for `revolute`). Volumes: the block is the larger for every draw (worst case
/// 30 x 30 x 12 block with a 7 mm bore, 8950 mm^3, against a 7 mm shaft with 10 mm collars, 8070 mm^3).
Mechanism revolute(Rng& rng, const Res& res, double clearance) {
  const double r = rng.uniform(4, 7);        // bore radius
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40);
  const double t = rng.uniform(12, 18);      // bracket thickness along the axis
  const double R = r + rng.uniform(1.5, 3);  // shoulder radius
  const double ls = rng.uniform(3, 5);       // shoulder length
  const double e1 = rng.uniform(4, 10), e2 = rng.uniform(4, 10);  // shaft beyond the shoulders
  const double rs = r - clearance;
  const int ns = res.circle(64), nb = distinct(res.circle(90), ns);
  const auto [ps, pb] = phases(rng, ns, nb);

  Mechanism m;
  m.parts.push_back({"bracket", prism_with_hole(rectangle(w, h, res.edge(w, 2.5), res.edge(h, 2.5)),
                                                 circle(r, nb, pb), -t / 2, t / 2, res.step(2.5))});
  const double a = t / 2, b = t / 2 + ls, c = t / 2 + ls + e2, d = -t / 2 - ls - e1;
  m.parts.push_back({"shaft", revolve({{0, d}, {rs, d}, {rs, -b}, {R, -b}, {R, -a}, {rs, -a}, {rs, a}, {R, a},
                                        {R, b}, {rs, b}, {rs, c}, {0, c}},
                                       ns, ps, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "bracket";
  const double area = kTwoPi * rs * t + 2 * kPi * (R * R - r * r);
  m.joints.push_back(joint("bracket", "shaft", "revolute", rs, "cylinder", area));
  return m;
}

/// Plain rod sliding and turning in a round tube, sticking out at both ends. Tube outer radius >= 2 r + 2
/// keeps the tube the larger: (Ro^2 - r^2) L > 3 r^2 L > r^2 (L + E) as E < 2 L.
Mechanism cylindrical(Rng& rng, const Res& res) {
  const double r = rng.uniform(4, 7);
  const double ro = 2 * r + rng.uniform(2, 4);
  const double len = rng.uniform(35, 50);
  const double extra = rng.uniform(20, 40);
  const double e1 = extra * rng.uniform(0.25, 0.75), e2 = extra - e1;
  const int ns = res.circle(64), nb = distinct(res.circle(90), ns), no = res.circle(72);
  const auto [ps, pb] = phases(rng, ns, nb);
  const double po = rng.uniform(0, kTwoPi / no);

  Mechanism m;
  m.parts.push_back({"tube", prism_with_hole(circle(ro, no, po), circle(r, nb, pb), -len / 2, len / 2, res.step(2.5))});
  const double z0 = -len / 2 - e1, z1 = len / 2 + e2;
  m.parts.push_back({"rod", revolve({{0, z0}, {r, z0}, {r, z1}, {0, z1}}, ns, ps, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "tube";
  m.joints.push_back(joint("tube", "rod", "cylindrical", r, "cylinder", kTwoPi * r * len));
  return m;
}

/// D-shaft sliding in a D-hole through a block, longer than the block. The block is the larger:
/// t (900 - 2 pi r^2) > pi r^2 E holds for t >= 15, r <= 7, E <= 40.
Mechanism dshaft(Rng& rng, const Res& res) {
  const double r = rng.uniform(4, 7);
  const double d = r * rng.uniform(0.55, 0.75);  // distance of the flat from the axis
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40);
  const double t = rng.uniform(15, 25);
  const double extra = rng.uniform(20, 40);
  const double e1 = extra * rng.uniform(0.25, 0.75), e2 = extra - e1;
  const double flat = 2 * std::sqrt(r * r - d * d);
  const int ns = res.circle(64), nb = distinct(res.circle(90), ns);
  const int fs = res.edge(flat, 0.9), fb = distinct(res.edge(flat, 0.6), fs);

  Mechanism m;
  m.parts.push_back({"block", prism_with_hole(rectangle(w, h, res.edge(w, 2.5), res.edge(h, 2.5)),
                                               d_profile(r, d, nb, fb), -t / 2, t / 2, res.step(2.5))});
  m.parts.push_back({"dshaft", solid_prism(d_profile(r, d, ns, fs), -t / 2 - e1, t / 2 + e2, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "block";
  const double alpha = std::acos(d / r);
  m.joints.push_back(joint("block", "dshaft", "prismatic", r, "mixed", (r * (kTwoPi - 2 * alpha) + flat) * t));
  return m;
}

/// Rectangular bar sliding in a closed rectangular tube whose inner faces are the bar's faces; the bar
/// is longer. The channel is the larger: walls >= 5 mm give (2 t (a + b) + 4 t^2) L > a b (L + E).
Mechanism channel(Rng& rng, const Res& res) {
  const double a = rng.uniform(10, 16), b = rng.uniform(6, 10);  // bar cross-section
  const double t = rng.uniform(5, 7);                            // wall
  const double len = rng.uniform(40, 60);
  const double extra = rng.uniform(20, 40);
  const double e1 = extra * rng.uniform(0.25, 0.75), e2 = extra - e1;
  const int bx = res.edge(a, 1.6), by = res.edge(b, 1.6);
  const int cx = distinct(res.edge(a, 1.1), bx), cy = distinct(res.edge(b, 1.1), by);

  Mechanism m;
  const double ow = a + 2 * t, oh = b + 2 * t;  // outer cross-section
  m.parts.push_back({"channel", prism_with_hole(rectangle(ow, oh, res.edge(ow, 1.4), res.edge(oh, 1.4)),
                                                 rectangle(a, b, cx, cy), -len / 2, len / 2, res.step(2.5))});
  m.parts.push_back({"bar", solid_prism(rectangle(a, b, bx, by), -len / 2 - e1, len / 2 + e2, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "channel";
  m.joints.push_back(joint("channel", "bar", "prismatic", std::nullopt, "plane", 2 * (a + b) * len));
  return m;
}

/// Square peg through a matching square hole in a plate, held by square flanges touching both plate
/// faces: nothing can move, so plate and peg are one link. The plate is the larger: 756 t > 144 t + 2592.
Mechanism captured(Rng& rng, const Res& res) {
  const double s = rng.uniform(8, 12);      // peg side = hole side
  const double f = s + rng.uniform(3, 6);   // flange side
  const double lf = rng.uniform(2.5, 4);    // flange thickness
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40);
  const double t = rng.uniform(6, 12);      // plate thickness
  const int kp = res.edge(s, 1.2), kh = distinct(res.edge(s, 0.8), kp), kf = res.edge(f, 1.2);

  Mechanism m;
  m.parts.push_back({"plate", prism_with_hole(rectangle(w, h, res.edge(w, 2.5), res.edge(h, 2.5)),
                                               rectangle(s, s, kh, kh), -t / 2, t / 2, res.step(2.5))});
  const Polygon body = rectangle(s, s, kp, kp), flange = rectangle(f, f, kf, kf);
  const double a = t / 2, b = t / 2 + lf;
  Builder peg(res.step(3.0));
  peg.chain({{{}, -b}, {flange, -b}, {flange, -a}, {body, -a}, {body, a}, {flange, a}, {flange, b}, {{}, b}}, false);
  m.parts.push_back({"peg", peg.take()});
  m.links = {{"plate", {"plate", "peg"}}};
  m.root = "plate";
  return m;
}

Mechanism build(const std::string& kind, Rng& rng, const Res& res) {
  if (kind == "revolute") return revolute(rng, res, 0);
  if (kind == "clearance") return revolute(rng, res, 0.01);
  if (kind == "cylindrical") return cylindrical(rng, res);
  if (kind == "dshaft") return dshaft(rng, res);
  if (kind == "channel") return channel(rng, res);
  if (kind == "captured") return captured(rng, res);
  throw UsageError("synth: unknown kind '" + kind + "'");
}

// ---- poses and assembly --------------------------------------------------------------------------

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
};

/// Rotation uniform over SO(3) (Shoemake's uniform unit quaternion), translation uniform in a cube of
/// +-`reach` mm.
Pose random_pose(Rng& rng, double reach) {
  const double u1 = rng.unit(), u2 = rng.unit(), u3 = rng.unit();
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  const Eigen::Quaterniond q(b * std::cos(kTwoPi * u3), a * std::sin(kTwoPi * u2), a * std::cos(kTwoPi * u2),
                             b * std::sin(kTwoPi * u3));
  Pose p;
  p.R = q.normalized().toRotationMatrix();
  for (int k = 0; k < 3; ++k) p.t[k] = rng.uniform(-reach, reach);
  return p;
}

void apply(const Pose& p, Mechanism& m) {
  for (LocalPart& part : m.parts)
    for (Vec3& v : part.mesh.v) v = p.R * v + p.t;
  for (ModelJoint& j : m.joints) {
    j.point = p.R * j.point + p.t;
    j.direction = (p.R * j.direction).normalized();
  }
}

void prefix(const std::string& pre, Mechanism& m) {
  for (LocalPart& p : m.parts) p.name = pre + p.name;
  for (ModelLink& l : m.links) {
    l.name = pre + l.name;
    for (std::string& s : l.parts) s = pre + s;
  }
  m.root = pre + m.root;
  for (ModelJoint& j : m.joints) {
    j.parent = pre + j.parent;
    j.child = pre + j.child;
    j.name = j.parent + "__" + j.child;
    for (std::string& s : j.contact_parts) s = pre + s;
  }
}

Part to_part(const LocalPart& lp) {
  Part p;
  p.name = lp.name;
  p.source = lp.name + ".stl";
  p.V.resize(static_cast<Eigen::Index>(lp.mesh.v.size()), 3);
  for (std::size_t i = 0; i < lp.mesh.v.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = lp.mesh.v[i].transpose();
  p.F.resize(static_cast<Eigen::Index>(lp.mesh.f.size()), 3);
  for (std::size_t i = 0; i < lp.mesh.f.size(); ++i)
    for (int k = 0; k < 3; ++k) p.F(static_cast<Eigen::Index>(i), k) = lp.mesh.f[i][static_cast<std::size_t>(k)];
  return p;
}

/// Adds the mechanism's parts, links and joints to the scene; returns the volume of its root link, which
/// must be the largest link of the mechanism (the dimension ranges of each kind make sure of it).
double add(const Mechanism& m, Scene& s) {
  std::map<std::string, double> part_volume;
  for (const LocalPart& lp : m.parts) {
    Part p = to_part(lp);
    s.truth.parts.push_back({p.name, p.source, static_cast<long>(p.F.rows()), -1});
    part_volume[p.name] = signed_volume(p.V, p.F);
    s.assembly.parts.push_back(std::move(p));
    s.assembly.reports.emplace_back();
  }
  double root_volume = 0, largest_other = 0;
  for (const ModelLink& l : m.links) {
    double v = 0;
    for (const std::string& name : l.parts) v += part_volume.at(name);
    if (l.name == m.root)
      root_volume = v;
    else
      largest_other = std::max(largest_other, v);
  }
  if (!(root_volume > largest_other)) throw RuntimeFailure("synth: root " + m.root + " is not the largest link");
  s.truth.links.insert(s.truth.links.end(), m.links.begin(), m.links.end());
  s.truth.joints.insert(s.truth.joints.end(), m.joints.begin(), m.joints.end());
  return root_volume;
}

Scene start(const std::string& kind) {
  Scene s;
  s.assembly.source = kind;
  s.assembly.units = "mm";
  s.truth.units = "mm";
  s.truth.source = kind;
  return s;
}

/// Axis-aligned bounds of a mechanism's vertices.
std::pair<Vec3, Vec3> extent(const Mechanism& m) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const LocalPart& p : m.parts)
    for (const Vec3& v : p.mesh.v) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  return {lo, hi};
}

/// All single mechanisms in a seed-dependent order, laid out along x with gaps of 20 to 35 mm between
/// their bounding boxes; each turned by its own random rotation, the whole moved by one random shift.
Scene make_scene(const Options& opt, const Res& res) {
  Rng rng(opt.seed);
  std::vector<std::string> order{"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance"};
  for (std::size_t i = order.size() - 1; i > 0; --i) std::swap(order[i], order[rng.index(i + 1)]);

  std::vector<Mechanism> mechs;
  double cursor = 0;
  for (std::size_t k = 0; k < order.size(); ++k) {
    Rng sub(rng.bits());
    Mechanism m = build(order[k], sub, res);
    Pose p = random_pose(sub, 0);  // rotation only: the layout places it
    if (!opt.random_pose) p = Pose{};
    apply(p, m);
    const auto [lo, hi] = extent(m);
    Pose shift;
    const double y = rng.uniform(-40, 40), z = rng.uniform(-40, 40);
    shift.t = Vec3(cursor - lo.x(), y - (lo.y() + hi.y()) / 2, z - (lo.z() + hi.z()) / 2);
    apply(shift, m);
    cursor = hi.x() + shift.t.x() + rng.uniform(20, 35);
    prefix("m" + std::to_string(k + 1) + "_", m);
    mechs.push_back(std::move(m));
  }
  // The row centred on the origin, then (posed only) shifted as a whole.
  Pose global;
  global.t = Vec3(-cursor / 2, 0, 0);
  for (int k = 0; k < 3; ++k) {
    const double u = rng.uniform(-200, 200);  // drawn either way: posed and unposed share dimensions
    if (opt.random_pose) global.t[k] += u;
  }
  for (Mechanism& m : mechs) apply(global, m);

  Scene s = start("scene");
  std::vector<std::pair<double, std::string>> roots;
  for (const Mechanism& m : mechs) roots.emplace_back(add(m, s), m.root);
  std::sort(roots.begin(), roots.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  for (const auto& r : roots) s.truth.roots.push_back(r.second);
  return s;
}

}  // namespace

std::vector<std::string> kinds() {
  return {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance", "scene"};
}

Scene make(const std::string& kind, const Options& opt) {
  if (!std::isfinite(opt.resolution) || opt.resolution <= 0 || opt.resolution > 100)
    throw UsageError("synth: resolution must be in (0, 100], got " + std::to_string(opt.resolution));
  const Res res{opt.resolution};
  if (kind == "scene") return make_scene(opt, res);
  Rng rng(opt.seed);
  Mechanism m = build(kind, rng, res);  // throws UsageError on an unknown kind
  Pose p = random_pose(rng, 200);
  if (!opt.random_pose) p = Pose{};
  apply(p, m);
  Scene s = start(kind);
  add(m, s);
  s.truth.roots.push_back(m.root);
  return s;
}

void write_scene(const Scene& s, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir + ": cannot create folder: " + ec.message());
  for (const Part& p : s.assembly.parts)
    write_stl((fs::path(dir) / (p.name + ".stl")).string(), p.V, p.F, "kinex synth " + s.truth.source);
  write_file_atomic((fs::path(dir) / "truth.json").string(), to_json(s.truth));
}

}  // namespace kx::synth
