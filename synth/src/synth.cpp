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
// - Parts of the servo kinds are stacks of prisms along z built from loops (a counter-clockwise polygon
//   at one height): walls between equal loops, and flat faces between an outer loop and the loops of
//   holes or of features standing on the face, triangulated on their boundary vertices (holes bridged to
//   the outline, ears clipped, edges flipped to constrained Delaunay). Features stacked on a face lie
//   strictly inside it, so every edge is shared by exactly two faces.

#include "kx/synth/synth.h"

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

  /// A closed polygon placed at height z, with the ids of its vertices.
  struct Loop {
    Polygon poly;
    double z = 0;
    std::vector<std::int32_t> ids;
  };

  Loop loop(Polygon poly, double z) {
    Loop l{std::move(poly), z, {}};
    l.ids = place(l.poly, z);
    return l;
  }

  /// Wall from loop a to loop b (equal vertex counts). With both counter-clockwise, a below b gives an
  /// outer wall (facing away from the loop's inside), a above b a hole wall (facing into it).
  void wall(const Loop& a, const Loop& b) { wall(Ring{a.poly, a.z}, a.ids, Ring{b.poly, b.z}, b.ids); }

  /// The flat face inside `outer` and outside every hole, all at one height and counter-clockwise,
  /// facing +z (`up`) or -z. Holes must lie strictly inside `outer` and apart from one another.
  void face(const Loop& outer, const std::vector<const Loop*>& holes, bool up);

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

// ---- flat faces with holes -----------------------------------------------------------------------
//
// A face is triangulated on its boundary vertices only (no vertex is added, so walls meeting it share
// every edge): holes are joined to the outline by bridges, the resulting polygon is cut into ears, and
// edge flips then make the triangulation constrained-Delaunay (no needle triangles across large faces).

struct FacePoint {
  Vec2 p;
  std::int32_t id;
};

double orient(const Vec2& a, const Vec2& b, const Vec2& c) { return cross2(b - a, c - a); }

double signed_area(const Polygon& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) a += cross2(p[i], p[(i + 1) % p.size()]);
  return a / 2;
}

/// Direction d strictly inside the interior angle at b of the path a -> b -> c (interior on its left).
bool in_wedge(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const Vec2 u = a - b, w = c - b;
  if (cross2(b - a, c - b) > 0) return cross2(w, d) > 0 && cross2(d, u) > 0;
  return !(cross2(u, d) >= 0 && cross2(d, w) >= 0);
}

/// Closed segments pq and rs meet (areas below eps count as collinear).
bool segments_meet(const Vec2& p, const Vec2& q, const Vec2& r, const Vec2& s, double eps) {
  const double d1 = orient(p, q, r), d2 = orient(p, q, s), d3 = orient(r, s, p), d4 = orient(r, s, q);
  auto opposite = [eps](double x, double y) { return (x > eps && y < -eps) || (x < -eps && y > eps); };
  if (opposite(d1, d2) && opposite(d3, d4)) return true;
  auto on = [eps](const Vec2& a, const Vec2& b, const Vec2& x, double d) {
    if (std::abs(d) > eps) return false;
    const Vec2 ab = b - a;
    const double t = (x - a).dot(ab);
    return t >= -eps && t <= ab.squaredNorm() + eps;
  };
  return on(p, q, r, d1) || on(p, q, s, d2) || on(r, s, p, d3) || on(r, s, q, d4);
}

/// Segment ph meets an edge of the closed loop that has neither end at p or h.
bool crosses(const Vec2& p, const Vec2& h, const std::vector<FacePoint>& loop, double eps, double tiny) {
  for (std::size_t k = 0; k < loop.size(); ++k) {
    const Vec2& a = loop[k].p;
    const Vec2& b = loop[(k + 1) % loop.size()].p;
    auto at = [tiny](const Vec2& x, const Vec2& y) { return (x - y).norm() <= tiny; };
    if (at(a, p) || at(a, h) || at(b, p) || at(b, h)) continue;
    if (segments_meet(p, h, a, b, eps)) return true;
  }
  return false;
}

/// One polygon from an outline (counter-clockwise) and holes (counter-clockwise, reversed here): each
/// hole, rightmost first, is cut open at its rightmost vertex and joined to the nearest vertex it sees.
std::vector<FacePoint> bridge_holes(std::vector<FacePoint> poly, std::vector<std::vector<FacePoint>> holes,
                                    double eps, double tiny) {
  for (auto& h : holes) std::reverse(h.begin(), h.end());
  auto rightmost = [](const std::vector<FacePoint>& h) {
    std::size_t best = 0;
    for (std::size_t k = 1; k < h.size(); ++k)
      if (h[k].p.x() > h[best].p.x() || (h[k].p.x() == h[best].p.x() && h[k].p.y() < h[best].p.y())) best = k;
    return best;
  };
  std::vector<std::size_t> order(holes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return holes[a][rightmost(holes[a])].p.x() > holes[b][rightmost(holes[b])].p.x();
  });
  std::vector<bool> merged(holes.size(), false);
  for (const std::size_t hi : order) {
    const std::vector<FacePoint>& hole = holes[hi];
    const std::size_t m = hole.size(), h = rightmost(hole);
    const Vec2 H = hole[h].p;
    const std::size_t n = poly.size();
    std::vector<std::size_t> cand(n);
    std::iota(cand.begin(), cand.end(), 0);
    std::stable_sort(cand.begin(), cand.end(),
                     [&](std::size_t a, std::size_t b) { return (poly[a].p - H).squaredNorm() < (poly[b].p - H).squaredNorm(); });
    std::optional<std::size_t> pick;
    for (const std::size_t i : cand) {
      const Vec2 P = poly[i].p;
      if (!in_wedge(poly[(i + n - 1) % n].p, P, poly[(i + 1) % n].p, H - P)) continue;
      if (!in_wedge(hole[(h + m - 1) % m].p, H, hole[(h + 1) % m].p, P - H)) continue;
      bool blocked = crosses(P, H, poly, eps, tiny) || crosses(P, H, hole, eps, tiny);
      for (std::size_t o = 0; o < holes.size() && !blocked; ++o)
        if (o != hi && !merged[o]) blocked = crosses(P, H, holes[o], eps, tiny);
      if (!blocked) {
        pick = i;
        break;
      }
    }
    if (!pick) throw RuntimeFailure("synth: no bridge from a hole to its face's outline");
    std::vector<FacePoint> next(poly.begin(), poly.begin() + static_cast<std::ptrdiff_t>(*pick + 1));
    for (std::size_t k = 0; k <= m; ++k) next.push_back(hole[(h + k) % m]);
    next.push_back(poly[*pick]);
    next.insert(next.end(), poly.begin() + static_cast<std::ptrdiff_t>(*pick + 1), poly.end());
    poly = std::move(next);
    merged[hi] = true;
  }
  return poly;
}

/// Ear clipping of a counter-clockwise polygon that may touch itself at bridge vertices.
std::vector<std::array<std::int32_t, 3>> ear_clip(const std::vector<FacePoint>& poly, double eps, double tiny) {
  const std::size_t n = poly.size();
  std::vector<std::size_t> prev(n), next(n);
  for (std::size_t k = 0; k < n; ++k) {
    prev[k] = (k + n - 1) % n;
    next[k] = (k + 1) % n;
  }
  auto convex = [&](std::size_t a, std::size_t b, std::size_t c) {
    const Vec2 e1 = poly[b].p - poly[a].p, e2 = poly[c].p - poly[b].p;
    return cross2(e1, e2) > 1e-9 * e1.norm() * e2.norm();
  };
  auto is_ear = [&](std::size_t b) {
    const std::size_t a = prev[b], c = next[b];
    if (!convex(a, b, c)) return false;
    const Vec2 &A = poly[a].p, &B = poly[b].p, &C = poly[c].p;
    for (std::size_t v = next[c]; v != a; v = next[v]) {
      const Vec2& X = poly[v].p;
      if ((X - A).norm() <= tiny || (X - B).norm() <= tiny || (X - C).norm() <= tiny) continue;
      if (orient(A, B, X) >= -eps && orient(B, C, X) >= -eps && orient(C, A, X) >= -eps) return false;
    }
    return true;
  };
  std::vector<std::array<std::int32_t, 3>> tris;
  std::size_t left = n, i = 0, misses = 0;
  while (left > 3) {
    if (is_ear(i)) {
      const std::size_t a = prev[i], c = next[i];
      tris.push_back({poly[a].id, poly[i].id, poly[c].id});
      next[a] = c;
      prev[c] = a;
      --left;
      i = a;
      misses = 0;
    } else {
      i = next[i];
      if (++misses > left) throw RuntimeFailure("synth: a face could not be triangulated");
    }
  }
  if (!convex(prev[i], i, next[i])) throw RuntimeFailure("synth: a face ended in a degenerate triangle");
  tris.push_back({poly[prev[i]].id, poly[i].id, poly[next[i]].id});
  return tris;
}

/// Flips interior edges until every one is locally Delaunay (ties on common circles are kept).
void delaunay_flips(std::vector<std::array<std::int32_t, 3>>& tris, const std::map<std::int32_t, Vec2>& at) {
  auto key = [](std::int32_t a, std::int32_t b) {
    return static_cast<std::uint64_t>(std::min(a, b)) << 32 | static_cast<std::uint32_t>(std::max(a, b));
  };
  for (int pass = 0; pass < 10000; ++pass) {
    std::map<std::uint64_t, std::vector<std::size_t>> edges;
    for (std::size_t t = 0; t < tris.size(); ++t)
      for (int k = 0; k < 3; ++k) edges[key(tris[t][static_cast<std::size_t>(k)], tris[t][static_cast<std::size_t>((k + 1) % 3)])].push_back(t);
    std::vector<bool> touched(tris.size(), false);
    bool flipped = false;
    for (const auto& [e, ts] : edges) {
      if (ts.size() > 2) throw RuntimeFailure("synth: a face triangulation is not manifold");
      if (ts.size() < 2 || touched[ts[0]] || touched[ts[1]]) continue;
      std::array<std::int32_t, 3>& t1 = tris[ts[0]];
      std::array<std::int32_t, 3>& t2 = tris[ts[1]];
      const auto a0 = static_cast<std::int32_t>(e >> 32), b0 = static_cast<std::int32_t>(e & 0xffffffffu);
      // t1 = (a, b, c) and t2 = (b, a, d), both counter-clockwise.
      std::size_t k1 = 0;
      while (k1 < 3 && !((t1[k1] == a0 && t1[(k1 + 1) % 3] == b0) || (t1[k1] == b0 && t1[(k1 + 1) % 3] == a0))) ++k1;
      const std::int32_t a = t1[k1], b = t1[(k1 + 1) % 3], c = t1[(k1 + 2) % 3];
      std::size_t k2 = 0;
      while (k2 < 3 && !(t2[k2] == b && t2[(k2 + 1) % 3] == a)) ++k2;
      if (k2 == 3) throw RuntimeFailure("synth: a face triangulation is not consistently oriented");
      const std::int32_t d = t2[(k2 + 2) % 3];
      const Vec2 &A = at.at(a), &B = at.at(b), &C = at.at(c), &D = at.at(d);
      const double l2 = std::max({(A - B).squaredNorm(), (B - C).squaredNorm(), (C - A).squaredNorm(),
                                  (A - D).squaredNorm(), (B - D).squaredNorm()});
      const Vec2 ad = A - D, bd = B - D, cd = C - D;
      const double in = ad.squaredNorm() * cross2(bd, cd) - bd.squaredNorm() * cross2(ad, cd) + cd.squaredNorm() * cross2(ad, bd);
      if (in <= 1e-9 * l2 * l2) continue;
      if (orient(A, D, C) <= 1e-9 * l2 || orient(D, B, C) <= 1e-9 * l2) continue;
      t1 = {a, d, c};
      t2 = {d, b, c};
      touched[ts[0]] = touched[ts[1]] = true;
      flipped = true;
    }
    if (!flipped) return;
  }
  throw RuntimeFailure("synth: edge flips did not settle");
}

void Builder::face(const Loop& outer, const std::vector<const Loop*>& holes, bool up) {
  auto points = [](const Loop& l) {
    if (!(signed_area(l.poly) > 0)) throw RuntimeFailure("synth: face loop is not counter-clockwise");
    std::vector<FacePoint> p;
    for (std::size_t k = 0; k < l.poly.size(); ++k) p.push_back({l.poly[k], l.ids[k]});
    return p;
  };
  Vec2 lo = outer.poly[0], hi = lo;
  for (const Vec2& p : outer.poly) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double scale = (hi - lo).norm();
  const double eps = 1e-12 * scale * scale, tiny = 1e-9 * scale;
  std::vector<std::vector<FacePoint>> hp;
  std::map<std::int32_t, Vec2> at;
  for (std::size_t k = 0; k < outer.ids.size(); ++k) at[outer.ids[k]] = outer.poly[k];
  for (const Loop* h : holes) {
    if (h->z != outer.z) throw RuntimeFailure("synth: face loops at different heights");
    hp.push_back(points(*h));
    for (std::size_t k = 0; k < h->ids.size(); ++k) at[h->ids[k]] = h->poly[k];
  }
  std::vector<std::array<std::int32_t, 3>> tris = ear_clip(bridge_holes(points(outer), std::move(hp), eps, tiny), eps, tiny);
  delaunay_flips(tris, at);
  for (const auto& t : tris) {
    if (up)
      tri(t[0], t[1], t[2]);
    else
      tri(t[0], t[2], t[1]);
  }
}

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

/// A rigid motion x -> R x + t.
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
};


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
  std::vector<Model::PartsReason> stops;
};

/// Each part its own link.
std::vector<ModelLink> own_links(const std::vector<LocalPart>& parts) {
  std::vector<ModelLink> l;
  for (const LocalPart& p : parts) l.push_back({p.name, {p.name}});
  return l;
}

/// A joint about the local z axis through the origin.
ModelJoint joint(const std::string& parent, const std::string& child, JointType type,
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

/// Limits of the truth, with their reasons: a side given as nullopt is free.
void set_limits(ModelJoint& j, std::optional<double> lower, std::optional<double> upper, bool turn, const std::string& why_lower,
                const std::string& why_upper) {
  Limits l{lower, upper};
  LimitReasons r;
  if (lower) r.lower = why_lower;
  if (upper) r.upper = why_upper;
  (turn ? j.turn_limits : j.limits) = l;
  if (lower || upper) (turn ? j.turn_limit_reasons : j.limit_reasons) = r;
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
  m.joints.push_back(joint("bracket", "shaft", JointType::Revolute, rs, "cylinder", area));
  set_limits(m.joints.back(), std::nullopt, std::nullopt, false, "", "");  // turns all the way round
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
  m.joints.push_back(joint("tube", "rod", JointType::Cylindrical, r, "cylinder", kTwoPi * r * len));
  // The rod slides until its end leaves the tube (the contact ends); it turns all the way round.
  set_limits(m.joints.back(), -(len + e2), len + e1, false, "contact ends", "contact ends");
  set_limits(m.joints.back(), std::nullopt, std::nullopt, true, "", "");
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
  m.joints.push_back(joint("block", "dshaft", JointType::Prismatic, r, "mixed", (r * (kTwoPi - 2 * alpha) + flat) * t));
  set_limits(m.joints.back(), -(t + e2), t + e1, false, "contact ends", "contact ends");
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
  m.joints.push_back(joint("channel", "bar", JointType::Prismatic, std::nullopt, "plane", 2 * (a + b) * len));
  set_limits(m.joints.back(), -(len + e2), len + e1, false, "contact ends", "contact ends");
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

// ---- servo-driven joints -------------------------------------------------------------------------
//
// The joints of servo-driven arms as CAD exporters give them. The servo's output horn is a flat ring (four
// blind screw holes and a slot in it) with a short boss at its centre; the idler side carries a second,
// smaller flat ring with a boss. A U bracket (the yoke) wraps the servo: the inner faces of its two cheeks
// lie flat on the two rings, and each boss sits in a non-round hole of its cheek that touches it over only
// part of its arc (a hexagon beyond the boss elsewhere). Frame of one joint: z is the axis, the origin the
// centre of the horn ring's face (z = 0), the idler ring's face at z = -D. The body lies between the two
// rings, its rounded end about the axis and its length along +y; the yoke's web lies beyond the rounded end,
// on the -y side, and its cheeks reach over the body along +y. The servo is the parent (the larger), the
// yoke the child; the joint's radius is the horn ring's.

struct Servo {
  double Rh, th, rb, hb;            // horn ring radius and thickness; boss radius and height (< 2 mm)
  double rp, rsh, rsc, psi;         // screw pitch radius; horn and cheek hole radii; angle of the first hole
  double slot_w, slot_r1, slot_r2;  // slot half width and the radii of its end centres (at psi + 45 deg)
  double hole_depth;                // of the blind holes and the slot in the horn
  double D;                         // horn ring face to idler ring face
  double Ri, ti, rbi, hbi;          // idler ring radius and thickness; idler boss radius and height
  double rho, L;                    // body half width (= radius of its rounded end); axis to the far end
  double gap, span_h, dir_h, span_i, dir_i;  // non-round holes: hexagon beyond the boss, touching arc
  double rho_w, tw, lip, cw2, yc, tc;  // yoke: web inner face, web thickness, cheek beyond the web, cheek
                                       // half width, cheek reach along +y, cheek thickness
  double inset;                     // chain links: the web's ends (at the cheeks) inset from its middle
  int n_horn, n_boss, n_idler, n_iboss, n_screw_h, n_screw_c, n_slot, n_arc_h, n_arc_i, n_half;
  double ph_horn, ph_boss, ph_idler, ph_iboss;
};

/// A phase for an n-gon that keeps its vertices away from the given angles: the best of 16 shifts of a
/// random phase (the smallest angle difference at least a quarter of the n-gon's step in practice).
double phase_away(Rng& rng, int n, const std::vector<double>& angles) {
  const double step = kTwoPi / n, base = rng.uniform(0, step);
  double best = base, best_gap = -1;
  for (int k = 0; k < 16; ++k) {
    const double p = base + step * k / 16;
    double gap = 1e300;
    for (const double a : angles) {
      const double d = std::remainder(a - p, step);
      gap = std::min(gap, std::abs(d));
    }
    if (gap > best_gap) {
      best_gap = gap;
      best = p;
    }
  }
  return best;
}

/// Vertex angles of an arc of n segments from a0 over `span`.
std::vector<double> arc_angles(double a0, double span, int n) {
  std::vector<double> a;
  for (int j = 0; j <= n; ++j) a.push_back(a0 + span * j / n);
  return a;
}

Servo draw_servo(Rng& rng, const Res& res) {
  Servo s{};
  s.Rh = rng.uniform(6, 10);
  s.th = rng.uniform(2, 3);
  s.rb = 0.28 * s.Rh;
  s.hb = rng.uniform(1.0, 1.8);
  s.gap = rng.uniform(0.35, 0.6);
  s.rsc = 0.1 * s.Rh + rng.uniform(0.1, 0.2);
  s.rsh = s.rsc - rng.uniform(0.15, 0.25);
  const double hex = (s.rb + s.gap) / std::cos(kPi / 6);  // the horn-side hole's farthest point
  const double lo = hex + 0.5 + s.rsc, hi = s.Rh - 0.6 - s.rsc;
  s.rp = lo + rng.uniform(0.3, 0.7) * (hi - lo);
  s.psi = rng.uniform(0, kPi / 2);
  s.slot_w = rng.uniform(0.35, 0.5);
  s.slot_r1 = s.rb + 0.4 + s.slot_w;
  s.slot_r2 = s.Rh - 0.6 - s.slot_w;
  s.hole_depth = 0.7 * s.th;
  s.D = rng.uniform(30, 40);
  s.Ri = rng.uniform(4, 6);
  s.ti = rng.uniform(1, 2);
  s.rbi = 0.3 * s.Ri;
  s.hbi = rng.uniform(0.8, 1.5);
  s.rho = rng.uniform(16.5, 17.5);
  s.span_h = rng.uniform(60, 110) * kPi / 180;
  s.dir_h = rng.uniform(0, kTwoPi);
  s.span_i = rng.uniform(60, 110) * kPi / 180;
  s.dir_i = rng.uniform(0, kTwoPi);
  s.rho_w = s.rho + rng.uniform(0.8, 1.2);
  s.tw = rng.uniform(2.5, 3.5);
  s.lip = rng.uniform(1.2, 1.6);
  s.cw2 = s.Rh + rng.uniform(2, 2.5);
  s.yc = s.Rh + rng.uniform(3, 4.5);
  s.tc = rng.uniform(2.5, 3.5);
  s.inset = rng.uniform(0.5, 0.8);
  // Long enough for a foot or a pin beyond the cheeks' sweep, and for the housing of a chain's base.
  s.L = std::max(rng.uniform(30, 36), std::hypot(s.yc, s.cw2) + 9.5);
  s.n_horn = res.circle(72);
  s.n_boss = res.circle(40);
  s.n_idler = res.circle(56);
  s.n_iboss = res.circle(32);
  s.n_screw_h = res.circle(16);
  s.n_screw_c = distinct(res.circle(20), s.n_screw_h);
  s.n_slot = std::max(4, res.circle(16) / 2);
  s.n_arc_h = std::max(4, static_cast<int>(std::lround(res.circle(56) * s.span_h / kTwoPi)));
  s.n_arc_i = std::max(4, static_cast<int>(std::lround(res.circle(44) * s.span_i / kTwoPi)));
  s.n_half = std::max(6, res.circle(96) / 2);
  s.ph_horn = rng.uniform(0, kTwoPi / s.n_horn);
  s.ph_idler = rng.uniform(0, kTwoPi / s.n_idler);
  s.ph_boss = phase_away(rng, s.n_boss, arc_angles(s.dir_h - s.span_h / 2, s.span_h, s.n_arc_h));
  s.ph_iboss = phase_away(rng, s.n_iboss, arc_angles(s.dir_i - s.span_i / 2, s.span_i, s.n_arc_i));
  return s;
}

Polygon shifted(Polygon p, const Vec2& d) {
  for (Vec2& x : p) x += d;
  return p;
}

Polygon turned(Polygon p, double angle) {
  const Eigen::Rotation2Dd r(angle);
  for (Vec2& x : p) x = r * x;
  return p;
}

/// Appends a and the k - 1 points evenly between a and b (not b).
void segment(Polygon& p, const Vec2& a, const Vec2& b, int k) {
  p.push_back(a);
  for (int i = 1; i < k; ++i) p.push_back(a + (b - a) * (static_cast<double>(i) / k));
}

/// Closed polygon through the corners (counter-clockwise), each side cut into segments of about
/// `spacing` mm at resolution 1.
Polygon polyline(const std::vector<Vec2>& corners, const Res& res, double spacing) {
  Polygon p;
  for (std::size_t k = 0; k < corners.size(); ++k) {
    const Vec2& a = corners[k];
    const Vec2& b = corners[(k + 1) % corners.size()];
    segment(p, a, b, res.edge((b - a).norm(), spacing));
  }
  return p;
}

/// Rectangle [x0, x1] x [y0, y1], corners exact.
Polygon box(double x0, double x1, double y0, double y1, const Res& res, double spacing) {
  return polyline({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, res, spacing);
}

/// Outline about an axis at the origin: the half disc of radius rho on the -y side and the rectangle
/// |x| <= rho, 0 <= y <= len; with tab_w > 0 the far end carries the tab |x| <= tab_w up to len + tab_len.
Polygon rounded_outline(double rho, double len, int n_half, const Res& res, double tab_w = 0, double tab_len = 0) {
  std::vector<Vec2> c{{rho, 0}, {rho, len}};
  if (tab_w > 0) {
    for (const Vec2& t : {Vec2(tab_w, len), Vec2(tab_w, len + tab_len), Vec2(-tab_w, len + tab_len), Vec2(-tab_w, len)})
      c.push_back(t);
  }
  c.emplace_back(-rho, len);
  Polygon p;
  for (std::size_t k = 0; k + 1 < c.size(); ++k) segment(p, c[k], c[k + 1], res.edge((c[k + 1] - c[k]).norm(), 2.5));
  segment(p, c.back(), Vec2(-rho, 0), res.edge(len, 2.5));
  p.emplace_back(-rho, 0);
  for (int j = 1; j < n_half; ++j) {
    const double a = kPi + kPi * j / n_half;
    p.emplace_back(rho * std::cos(a), rho * std::sin(a));
  }
  return p;
}

/// Hole for a boss of radius r: an arc of radius r over `span` about the direction `dir` (where the boss
/// touches it), elsewhere a hexagon of inscribed radius r + gap with corners at dir + k 60 deg, joined to
/// the arc's ends by radial steps. span < 110 deg keeps the steps 5 deg or more from the nearest corners.
Polygon boss_hole(double r, double gap, double span, double dir, int n_arc, const Res& res) {
  Polygon p;
  for (const double a : arc_angles(dir - span / 2, span, n_arc)) p.emplace_back(r * std::cos(a), r * std::sin(a));
  p.pop_back();
  auto hex_at = [&](double a) -> Vec2 {  // the hexagon's boundary at angle a; its sides' normals at dir + 30 + k 60
    const double rel = std::remainder(a - dir - kPi / 6, kPi / 3);
    return Vec2(std::cos(a), std::sin(a)) * ((r + gap) / std::cos(rel));
  };
  const double a1 = dir + span / 2;
  std::vector<Vec2> c{Vec2(r * std::cos(a1), r * std::sin(a1)), hex_at(a1)};
  for (int k = 1; k <= 5; ++k) {
    const double a = dir + k * kPi / 3;
    c.push_back(Vec2(std::cos(a), std::sin(a)) * ((r + gap) / std::cos(kPi / 6)));
  }
  c.push_back(hex_at(dir - span / 2 + kTwoPi));
  for (std::size_t k = 0; k + 1 < c.size(); ++k) segment(p, c[k], c[k + 1], res.edge((c[k + 1] - c[k]).norm(), 0.8));
  p.push_back(c.back());
  return p;
}

/// Stadium of half width w whose end centres lie at radii r1 < r2 along the direction `dir`.
Polygon slot(double r1, double r2, double w, double dir, int n_end) {
  const Vec2 e(std::cos(dir), std::sin(dir));
  Polygon p;
  for (int j = 0; j <= n_end; ++j) {
    const double a = dir - kPi / 2 + kPi * j / n_end;
    p.push_back(r2 * e + w * Vec2(std::cos(a), std::sin(a)));
  }
  for (int j = 0; j <= n_end; ++j) {
    const double a = dir + kPi / 2 + kPi * j / n_end;
    p.push_back(r1 * e + w * Vec2(std::cos(a), std::sin(a)));
  }
  return p;
}

Vec2 screw_centre(const Servo& s, int k) {
  const double a = s.psi + k * kPi / 2;
  return s.rp * Vec2(std::cos(a), std::sin(a));
}

using Loop = Builder::Loop;

/// Adds a servo whose axis passes through q: the horn (ring, boss, blind screw holes and slot) on top, the
/// idler ring and boss below, the body of outline `outline` (absolute) between. `top` and `bottom`: loops of
/// other features standing on the body's top face (z = -th) or hanging from its bottom face (z = -D + ti).
void servo_body(Builder& b, const Servo& s, const Vec2& q, const Polygon& outline,
                const std::vector<const Loop*>& top, const std::vector<const Loop*>& bottom) {
  const Loop body_lo = b.loop(outline, -s.D + s.ti), body_hi = b.loop(outline, -s.th);
  b.wall(body_lo, body_hi);
  const Polygon horn = shifted(circle(s.Rh, s.n_horn, s.ph_horn), q);
  const Loop horn_lo = b.loop(horn, -s.th), horn_hi = b.loop(horn, 0);
  b.wall(horn_lo, horn_hi);
  std::vector<const Loop*> holes{&horn_lo};
  holes.insert(holes.end(), top.begin(), top.end());
  b.face(body_hi, holes, true);

  const Polygon boss = shifted(circle(s.rb, s.n_boss, s.ph_boss), q);
  const Loop boss_lo = b.loop(boss, 0), boss_hi = b.loop(boss, s.hb);
  b.wall(boss_lo, boss_hi);
  b.face(boss_hi, {}, true);
  std::vector<Polygon> pits;
  for (int k = 0; k < 4; ++k) pits.push_back(shifted(circle(s.rsh, s.n_screw_h, s.psi), q + screw_centre(s, k)));
  pits.push_back(shifted(slot(s.slot_r1, s.slot_r2, s.slot_w, s.psi + kPi / 4, s.n_slot), q));
  std::vector<Loop> pit_top;
  pit_top.reserve(pits.size());
  std::vector<const Loop*> ring_holes{&boss_lo};
  for (const Polygon& pit : pits) {
    pit_top.push_back(b.loop(pit, 0));
    const Loop floor = b.loop(pit, -s.hole_depth);
    b.wall(pit_top.back(), floor);
    b.face(floor, {}, true);
  }
  for (const Loop& l : pit_top) ring_holes.push_back(&l);
  b.face(horn_hi, ring_holes, true);

  const Polygon idler = shifted(circle(s.Ri, s.n_idler, s.ph_idler), q);
  const Loop idler_lo = b.loop(idler, -s.D), idler_hi = b.loop(idler, -s.D + s.ti);
  b.wall(idler_lo, idler_hi);
  holes = {&idler_hi};
  holes.insert(holes.end(), bottom.begin(), bottom.end());
  b.face(body_lo, holes, false);
  const Polygon iboss = shifted(circle(s.rbi, s.n_iboss, s.ph_iboss), q);
  const Loop iboss_hi = b.loop(iboss, -s.D), iboss_lo = b.loop(iboss, -s.D - s.hbi);
  b.wall(iboss_lo, iboss_hi);
  b.face(iboss_lo, {}, false);
  b.face(idler_lo, {&iboss_hi}, false);
}

/// The cheek outline (both cheeks) and the horn-side and idler-side holes of a yoke.
Polygon cheek_outline(const Servo& s, const Res& res) { return box(-s.cw2, s.cw2, -(s.rho_w + s.tw + s.lip), s.yc, res, 2.0); }
Polygon horn_hole(const Servo& s, const Res& res) { return boss_hole(s.rb, s.gap, s.span_h, s.dir_h, s.n_arc_h, res); }
Polygon idler_hole(const Servo& s, const Res& res) { return boss_hole(s.rbi, s.gap, s.span_i, s.dir_i, s.n_arc_i, res); }

/// Loops where a chain link's yoke meets its servo body: the web's ends at the body's bottom and top faces.
struct Necks {
  Loop bottom, top;
};

/// Adds a yoke about the axis at the origin: the top cheek over the horn ring (z in [0, tc]) with the
/// boss hole and four screw clearance holes, the bottom cheek under the idler ring (z in [-D - tc, -D])
/// with its boss hole, and the web between them beyond the servo's rounded end. Alone, the web is one
/// block from cheek to cheek. In a chain link (`necks`) the web's middle is the far end of the link's own
/// servo body (the tab of its outline) and its two ends, inset, join it to the cheeks: their loops at the
/// body's faces are returned.
std::optional<Necks> yoke(Builder& b, const Servo& s, const Res& res, bool necks) {
  const Polygon cheek = cheek_outline(s, res);
  const double wx = s.cw2 - s.lip;
  const Polygon web = necks ? box(-(wx - s.inset), wx - s.inset, -(s.rho_w + s.tw + s.inset), -(s.rho_w + s.inset), res, 2.0)
                            : box(-wx, wx, -(s.rho_w + s.tw), -s.rho_w, res, 2.0);
  std::optional<Necks> out;
  std::optional<Loop> web_lo, web_hi;
  if (necks) {
    const Loop a = b.loop(web, -s.D), a1 = b.loop(web, -s.D + s.ti);
    b.wall(a, a1);
    const Loop c0 = b.loop(web, -s.th), c = b.loop(web, 0);
    b.wall(c0, c);
    web_lo = a;
    web_hi = c;
    out = Necks{a1, c0};
  } else {
    web_lo = b.loop(web, -s.D);
    web_hi = b.loop(web, 0);
    b.wall(*web_lo, *web_hi);
  }
  // Top cheek.
  const Loop top_lo = b.loop(cheek, 0), top_hi = b.loop(cheek, s.tc);
  b.wall(top_lo, top_hi);
  std::vector<Polygon> holes{horn_hole(s, res)};
  for (int k = 0; k < 4; ++k) holes.push_back(shifted(circle(s.rsc, s.n_screw_c, s.psi + 0.5), screw_centre(s, k)));
  std::vector<Loop> hl, hh;
  hl.reserve(holes.size());
  hh.reserve(holes.size());
  for (const Polygon& h : holes) {
    hl.push_back(b.loop(h, 0));
    hh.push_back(b.loop(h, s.tc));
    b.wall(hh.back(), hl.back());
  }
  std::vector<const Loop*> down{&*web_hi}, up;
  for (std::size_t k = 0; k < holes.size(); ++k) {
    down.push_back(&hl[k]);
    up.push_back(&hh[k]);
  }
  b.face(top_lo, down, false);
  b.face(top_hi, up, true);
  // Bottom cheek.
  const Loop bot_lo = b.loop(cheek, -s.D - s.tc), bot_hi = b.loop(cheek, -s.D);
  b.wall(bot_lo, bot_hi);
  const Polygon ih = idler_hole(s, res);
  const Loop ih_lo = b.loop(ih, -s.D - s.tc), ih_hi = b.loop(ih, -s.D);
  b.wall(ih_hi, ih_lo);
  b.face(bot_lo, {&ih_lo}, false);
  b.face(bot_hi, {&ih_hi, &*web_lo}, true);
  return out;
}

/// Nominal area of a servo joint's contact on the yoke: the two rings less the holes over them, and the
/// arcs of the bosses' walls that the holes touch.
double servo_contact_area(const Servo& s, const Res& res) {
  const double slot_area = 2 * s.slot_w * (s.slot_r2 - s.slot_r1) + kPi * s.slot_w * s.slot_w;
  const double top = kPi * s.Rh * s.Rh - signed_area(horn_hole(s, res)) - 4 * kPi * s.rsc * s.rsc - slot_area;
  const double bottom = kPi * s.Ri * s.Ri - signed_area(idler_hole(s, res));
  return top + bottom + s.rb * s.span_h * s.hb + s.rbi * s.span_i * s.hbi;
}

/// Footprint of a stop block on a servo's body top face, against the edge x = cw2 of the top cheek of a
/// yoke turned by `angle` about the servo's axis at q: the rectangle [cw2, cw2 + w] x [y0, y1] in the
/// yoke's frame. Throws unless it lies 0.5 mm or more inside the body's (convex) outline.
Polygon stop_footprint(const Servo& s, const Res& res, double w, double y0, double y1, double angle, const Vec2& q) {
  const Polygon p = turned(box(s.cw2, s.cw2 + w, y0, y1, res, 1.0), angle);
  for (const Vec2& v : p)
    if ((v.y() >= 0 ? std::abs(v.x()) : v.norm()) > s.rho - 0.5 || v.y() > s.L - 0.5)
      throw RuntimeFailure("synth: stop block off the servo's top face");
  return shifted(p, q);
}

/// A stop block: its footprint extruded from the body's top face (z = -th) to z_top (within the
/// cheek's thickness); returns the bottom loop, a hole of the body's top face.
Loop stop_block(Builder& b, const Servo& s, const Polygon& footprint, double z_top) {
  const Loop lo = b.loop(footprint, -s.th), hi = b.loop(footprint, z_top);
  b.wall(lo, hi);
  b.face(hi, {}, true);
  return lo;
}

ModelJoint servo_joint(const std::string& parent, const std::string& child, const Servo& s, const Res& res) {
  return joint(parent, child, JointType::Revolute, s.Rh, "mixed", servo_contact_area(s, res));
}

/// Servo in its yoke (`servo`); with `stop`, a block on the servo's top face against the edge of the yoke's
/// top cheek: the yoke at its stop, turning it the negative way about the axis blocked (`stop`).
Mechanism servo_pair(Rng& rng, const Res& res, bool stop) {
  const Servo s = draw_servo(rng, res);
  Builder sb(res.step(2.5));
  std::vector<Loop> blocks;
  if (stop) {
    const double w = rng.uniform(1.2, 1.8), y0 = s.yc * rng.uniform(0.15, 0.25), y1 = s.yc * rng.uniform(0.4, 0.5);
    const double z_top = s.tc * rng.uniform(0.5, 0.8);
    blocks.push_back(stop_block(sb, s, stop_footprint(s, res, w, y0, y1, 0, Vec2::Zero()), z_top));
  }
  std::vector<const Loop*> top;
  for (const Loop& l : blocks) top.push_back(&l);
  servo_body(sb, s, Vec2::Zero(), rounded_outline(s.rho, s.L, s.n_half, res), top, {});
  Builder yb(res.step(2.5));
  yoke(yb, s, res, false);
  Mechanism m;
  m.parts.push_back({"servo", sb.take()});
  m.parts.push_back({"yoke", yb.take()});
  m.links = own_links(m.parts);
  m.root = "servo";
  m.joints.push_back(servo_joint("servo", "yoke", s, res));
  if (stop)
    m.stops.push_back({{"servo", "yoke"}, "yoke at its stop on servo: turning it the negative way about the joint axis is blocked, the other way free"});
  return m;
}

/// Servo in its yoke, and a lever turning on a shouldered pin that stands on the servo's top face beyond the
/// yoke: the lever lies with its bottom face on the yoke's top cheek, a part that is not its joint partner.
/// Truth: two revolute joints from the servo, the lever-yoke contact a stop.
Mechanism rest(Rng& rng, const Res& res) {
  const Servo s = draw_servo(rng, res);
  const double Rc = rng.uniform(2.5, 3.2), rpin = rng.uniform(1.5, 1.9), head = rng.uniform(1.5, 2.0);
  const double tl = rng.uniform(4, 5);
  const double yp = s.yc + 0.8 + Rc + rng.uniform(0, 0.5);  // pin axis; the column clears the cheek's edge
  const double Rl = rng.uniform(5, 6), overlap = rng.uniform(2, 2.5), tail = rng.uniform(4, 7);
  const double tip = s.yc - overlap;  // the lever's end over the cheek
  if (yp + Rc > s.L - 1) throw RuntimeFailure("synth: pin off the servo's top face");
  const int n_col = res.circle(40), n_pin = res.circle(48), n_bore = distinct(res.circle(60), n_pin);
  const auto [p_pin, p_bore] = phases(rng, n_pin, n_bore);
  const Vec2 c(0, yp);
  const double z1 = s.tc, z2 = s.tc + tl;  // lever bottom (on the cheek) and top

  Builder sb(res.step(2.5));
  const Polygon col = shifted(circle(Rc, n_col, 0), c), pin = shifted(circle(rpin, n_pin, p_pin), c);
  const Loop col_lo = sb.loop(col, -s.th), col_hi = sb.loop(col, z1);
  sb.wall(col_lo, col_hi);
  const Loop pin_lo = sb.loop(pin, z1), pin_hi = sb.loop(pin, z2);
  sb.face(col_hi, {&pin_lo}, true);
  sb.wall(pin_lo, pin_hi);
  const Loop head_lo = sb.loop(col, z2), head_hi = sb.loop(col, z2 + head);
  sb.face(head_lo, {&pin_hi}, false);
  sb.wall(head_lo, head_hi);
  sb.face(head_hi, {}, true);
  servo_body(sb, s, Vec2::Zero(), rounded_outline(s.rho, s.L, s.n_half, res), {&col_lo}, {});

  Builder yb(res.step(2.5));
  yoke(yb, s, res, false);

  Builder lb(res.step(2.5));
  const Polygon outline = shifted(turned(rounded_outline(Rl, yp + tail - tip, res.circle(48) / 2, res), kPi), Vec2(0, yp + tail));
  const Polygon bore = shifted(circle(rpin, n_bore, p_bore), c);
  const Loop o_lo = lb.loop(outline, z1), o_hi = lb.loop(outline, z2), b_lo = lb.loop(bore, z1), b_hi = lb.loop(bore, z2);
  lb.wall(o_lo, o_hi);
  lb.wall(b_hi, b_lo);
  lb.face(o_hi, {&b_hi}, true);
  lb.face(o_lo, {&b_lo}, false);

  Mechanism m;
  m.parts.push_back({"servo", sb.take()});
  m.parts.push_back({"yoke", yb.take()});
  m.parts.push_back({"lever", lb.take()});
  m.links = own_links(m.parts);
  m.root = "servo";
  m.joints.push_back(servo_joint("servo", "yoke", s, res));
  ModelJoint lever = joint("servo", "lever", JointType::Revolute, rpin, "cylinder", kTwoPi * rpin * tl + 2 * kPi * (Rc * Rc - rpin * rpin));
  lever.point = Vec3(0, yp, (z1 + z2) / 2);
  m.joints.push_back(lever);
  m.stops.push_back({{"yoke", "lever"}, "lever rests on yoke, which is not its joint partner"});
  return m;
}

/// A box pressed into the rectangular pocket of a housing: 0.3 mm larger than the pocket on every side,
/// seated on the pocket's floor, standing out above. Truth: one link.
constexpr double kPressFit = 0.3;

Mechanism press(Rng& rng, const Res& res) {
  const double pw = rng.uniform(20, 28), pl = rng.uniform(30, 40), pd = rng.uniform(8, 14);
  const double wx = rng.uniform(5, 7), wy = rng.uniform(5, 7), floor = rng.uniform(4, 6), above = rng.uniform(10, 20);
  Builder hb(res.step(2.5));
  const Polygon outer = box(-(pw / 2 + wx), pw / 2 + wx, -(pl / 2 + wy), pl / 2 + wy, res, 2.5);
  const Polygon pocket = box(-pw / 2, pw / 2, -pl / 2, pl / 2, res, 1.5);
  const Loop o_lo = hb.loop(outer, -(pd + floor)), o_hi = hb.loop(outer, 0), p_hi = hb.loop(pocket, 0),
             p_lo = hb.loop(pocket, -pd);
  hb.wall(o_lo, o_hi);
  hb.wall(p_hi, p_lo);
  hb.face(o_hi, {&p_hi}, true);
  hb.face(p_lo, {}, true);
  hb.face(o_lo, {}, false);
  Builder bb(res.step(2.5));
  const double f = kPressFit;
  const Polygon body = box(-(pw / 2 + f), pw / 2 + f, -(pl / 2 + f), pl / 2 + f, res, 2.0);
  const Loop b_lo = bb.loop(body, -pd), b_hi = bb.loop(body, above);
  bb.wall(b_lo, b_hi);
  bb.face(b_hi, {}, true);
  bb.face(b_lo, {}, false);
  Mechanism m;
  m.parts.push_back({"housing", hb.take()});
  m.parts.push_back({"body", bb.take()});
  m.links = {{"housing", {"housing", "body"}}};
  m.root = "housing";
  return m;
}

void move(Mesh& m, const Pose& p) {
  for (Vec3& v : m.v) v = p.R * v + p.t;
}

/// Four servo joints in series, all axes parallel (z), each joint turned by a random angle. The base: a
/// plate with a housing on it into which the first servo's far end is pressed (0.3 mm into the housing's
/// four walls, its end face on the housing's end wall). arm1..arm3: each one part, a yoke on the previous
/// servo whose web is the far end of its own servo's body. hand: a yoke on arm3's servo, at its stop
/// against a block on arm3's body (turning it the negative way blocked). arm2 has a foot (a square pad)
/// resting on the plate, which is not its joint partner. Joint angles: +-25 deg (the hand +-8 deg), within
/// the web's clearance of the previous body's rounded end. Each joint's axis point is the centre of its
/// horn ring's face; the random angles are drawn before the pose, so --no-pose keeps them.
Mechanism chain(Rng& rng, const Res& res) {
  const Servo s = draw_servo(rng, res);
  const double S = s.L + s.rho_w + s.tw;  // joint to joint
  const double sweep = std::hypot(s.yc, s.cw2);
  std::array<double, 4> angle{};
  for (int k = 0; k < 3; ++k) angle[static_cast<std::size_t>(k)] = rng.uniform(-25, 25) * kPi / 180;
  angle[3] = rng.uniform(-8, 8) * kPi / 180;
  const double stop_w = rng.uniform(1.2, 1.8), stop_y0 = s.yc * rng.uniform(0.15, 0.25),
               stop_y1 = s.yc * rng.uniform(0.4, 0.5), stop_top = s.tc * rng.uniform(0.5, 0.8);
  // The foot: a square pad (a round one would have a circular rim, which MODEL.md reads as a bearing) of
  // half side rf, its centre df from arm2's servo axis, beyond the sweep of arm3's bottom cheek.
  const double rf = rng.uniform(2, 2.5), df = sweep + 1.5 + rf * std::sqrt(2.0);
  const double zp = -s.D - s.tc - rng.uniform(1.5, 2.5), tp = rng.uniform(4, 6);  // plate top, thickness
  const double grip = std::min(rng.uniform(6, 9), s.L - sweep - 1.5), arm = rng.uniform(2.5, 3.5),
               end = rng.uniform(2.5, 3.5), mh = rng.uniform(0.8, 1.2), cap = rng.uniform(3, 4);
  const double plate_y1 = s.L + end + mh + rng.uniform(5, 10);

  // Frames: F1 turns about the base's axis; F(k) = F(k-1), moved to the next axis (0, -S), turned.
  std::array<Pose, 5> F{};
  for (std::size_t k = 1; k <= 4; ++k) {
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(angle[k - 1], Vec3::UnitZ()).toRotationMatrix();
    F[k].t = k == 1 ? Vec3::Zero() : Vec3(F[k - 1].t + F[k - 1].R * Vec3(0, -S, 0));
    F[k].R = F[k - 1].R * turn;
  }
  const Vec2 q(0, -S);
  const Polygon link_body = shifted(rounded_outline(s.rho, s.L, s.n_half, res, s.cw2 - s.lip, s.tw), q);

  Mechanism m;
  {  // base: plate, and on it the housing of the first servo's far end
    Builder b(res.step(2.5));
    const double px = 1.6 * S + 10;
    const Polygon plate = box(-px, px, -(2 * S + 15), plate_y1, res, 8.0);
    const double hx = s.rho - kPressFit + arm + mh, y0 = s.L - grip, y1 = s.L + end + mh;
    const Polygon h = box(-hx, hx, y0, y1, res, 2.5);
    const double nx = s.rho - kPressFit, ix = hx - mh, iy0 = y0 + mh, iy1 = y1 - mh;
    const Polygon u = polyline({{ix, iy0}, {ix, iy1}, {-ix, iy1}, {-ix, iy0}, {-nx, iy0}, {-nx, s.L}, {nx, s.L}, {nx, iy0}}, res, 2.0);
    const double zn0 = -s.D + s.ti + kPressFit, zn1 = -s.th - kPressFit;  // the pocket's floor and ceiling
    const Loop pl_lo = b.loop(plate, zp - tp), pl_hi = b.loop(plate, zp), h0 = b.loop(h, zp), h1 = b.loop(h, zn0),
               u1 = b.loop(u, zn0), u2 = b.loop(u, zn1), h2 = b.loop(h, zn1), h3 = b.loop(h, zn1 + cap);
    b.wall(pl_lo, pl_hi);
    b.face(pl_lo, {}, false);
    b.face(pl_hi, {&h0}, true);
    b.wall(h0, h1);
    b.face(h1, {&u1}, true);
    b.wall(u1, u2);
    b.face(h2, {&u2}, false);
    b.wall(h2, h3);
    b.face(h3, {}, true);
    m.parts.push_back({"base", b.take()});
  }
  {
    Builder b(res.step(2.5));
    servo_body(b, s, Vec2::Zero(), rounded_outline(s.rho, s.L, s.n_half, res), {}, {});
    m.parts.push_back({"servo1", b.take()});
  }
  for (int k = 1; k <= 3; ++k) {
    Builder b(res.step(2.5));
    const std::optional<Necks> n = yoke(b, s, res, true);
    std::vector<Loop> extra;
    extra.reserve(1);
    std::vector<const Loop*> top{&n->top}, bottom{&n->bottom};
    if (k == 2) {  // the foot, from the body's bottom face down to the plate
      const Vec2 c = q + Vec2(0, df);
      const Polygon foot = box(c.x() - rf, c.x() + rf, c.y() - rf, c.y() + rf, res, 1.0);
      const Loop f_lo = b.loop(foot, zp), f_hi = b.loop(foot, -s.D + s.ti);
      b.wall(f_lo, f_hi);
      b.face(f_lo, {}, false);
      extra.push_back(f_hi);
      bottom.push_back(&extra.back());
    }
    if (k == 3) {
      extra.push_back(stop_block(b, s, stop_footprint(s, res, stop_w, stop_y0, stop_y1, angle[3], q), stop_top));
      top.push_back(&extra.back());
    }
    servo_body(b, s, q, link_body, top, bottom);
    Mesh mesh = b.take();
    move(mesh, F[static_cast<std::size_t>(k)]);
    m.parts.push_back({"arm" + std::to_string(k), std::move(mesh)});
  }
  {
    Builder b(res.step(2.5));
    yoke(b, s, res, false);
    Mesh mesh = b.take();
    move(mesh, F[4]);
    m.parts.push_back({"hand", std::move(mesh)});
  }
  m.links = {{"base", {"base", "servo1"}}, {"arm1", {"arm1"}}, {"arm2", {"arm2"}}, {"arm3", {"arm3"}}, {"hand", {"hand"}}};
  m.root = "base";
  const std::array<std::string, 5> link{"base", "arm1", "arm2", "arm3", "hand"};
  for (std::size_t k = 1; k <= 4; ++k) {
    ModelJoint j = servo_joint(link[k - 1], link[k], s, res);
    j.point = F[k].t;
    j.direction = F[k].R * Vec3::UnitZ();
    if (k == 1) j.contact_parts = {"servo1", "arm1"};
    m.joints.push_back(j);
  }
  m.stops.push_back({{"base", "arm2"}, "arm2 rests on base, which is not its joint partner"});
  m.stops.push_back({{"arm3", "hand"}, "hand at its stop on arm3: turning it the negative way about the joint axis is blocked, the other way free"});
  return m;
}

/// A lever on a headed pin standing on a base plate, turning between two stop blocks on the plate: the
/// lever's bottom face lies on the plate, the pin's head holds it from above, and its sides meet the blocks'
/// faces square on at `upper` (turning the positive way about +z) and `lower`. Truth: a revolute joint
/// with both limits, each blocked by the base.
Mechanism lever(Rng& rng, const Res& res) {
  const double rho = rng.uniform(5, 7);          // the arm's half width, the radius of its round end
  const double len = rng.uniform(25, 35);        // the arm's length from the pivot
  const double rpin = rng.uniform(2, 3), Rc = rpin + rng.uniform(1, 1.5);
  const double tl = rng.uniform(4, 6), head = rng.uniform(1.5, 2.5), tp = rng.uniform(4, 6);
  const double d = rng.uniform(3, 5);            // a block's depth across the arm's side
  const double y1 = rho + rng.uniform(2, 4), y2 = len - rng.uniform(1, 3);  // along the arm
  const double hb = tl * rng.uniform(0.4, 0.8);  // block height, below the lever's top
  const double upper = rng.uniform(30, 70) * kPi / 180, lower = -rng.uniform(20, 70) * kPi / 180;
  const double wp = len + rho + d + 2;           // half side of the plate
  const int n_pin = res.circle(48), n_bore = distinct(res.circle(60), n_pin), n_head = res.circle(40);
  const auto [p_pin, p_bore] = phases(rng, n_pin, n_bore);

  Builder bb(res.step(2.5));
  // The block met turning the positive way lies beyond the arm's -x side, the other beyond its +x side,
  // each turned to the angle where the arm's side lies on its face.
  const Loop k1_lo = bb.loop(turned(box(-rho - d, -rho, y1, y2, res, 1.0), upper), 0), k1_hi = bb.loop(k1_lo.poly, hb);
  const Loop k2_lo = bb.loop(turned(box(rho, rho + d, y1, y2, res, 1.0), lower), 0), k2_hi = bb.loop(k2_lo.poly, hb);
  for (const auto* k : {&k1_lo, &k2_lo}) {
    const Loop& hi = k == &k1_lo ? k1_hi : k2_hi;
    bb.wall(*k, hi);
    bb.face(hi, {}, true);
  }
  const Polygon pin = circle(rpin, n_pin, p_pin), cap = circle(Rc, n_head, 0);
  const Loop pin_lo = bb.loop(pin, 0), pin_hi = bb.loop(pin, tl);
  bb.wall(pin_lo, pin_hi);
  const Loop head_lo = bb.loop(cap, tl), head_hi = bb.loop(cap, tl + head);
  bb.face(head_lo, {&pin_hi}, false);
  bb.wall(head_lo, head_hi);
  bb.face(head_hi, {}, true);
  const Polygon plate = box(-wp, wp, -wp, wp, res, 2.5);
  const Loop p_lo = bb.loop(plate, -tp), p_hi = bb.loop(plate, 0);
  bb.wall(p_lo, p_hi);
  bb.face(p_lo, {}, false);
  bb.face(p_hi, {&pin_lo, &k1_lo, &k2_lo}, true);

  Builder lb(res.step(2.5));
  const Polygon outline = rounded_outline(rho, len, res.circle(48) / 2, res);
  const Polygon bore = circle(rpin, n_bore, p_bore);
  const Loop o_lo = lb.loop(outline, 0), o_hi = lb.loop(outline, tl), b_lo = lb.loop(bore, 0), b_hi = lb.loop(bore, tl);
  lb.wall(o_lo, o_hi);
  lb.wall(b_hi, b_lo);
  lb.face(o_hi, {&b_hi}, true);
  lb.face(o_lo, {&b_lo}, false);

  Mechanism m;
  m.parts.push_back({"base", bb.take()});
  m.parts.push_back({"lever", lb.take()});
  m.links = own_links(m.parts);
  m.root = "base";
  m.joints.push_back(joint("base", "lever", JointType::Revolute, rpin, "mixed", kTwoPi * rpin * tl + kPi * (Rc * Rc - rpin * rpin)));
  m.joints.back().point = Vec3(0, 0, tl / 2);
  set_limits(m.joints.back(), lower, upper, false, "blocked by base", "blocked by base");
  return m;
}

Mechanism build(const std::string& kind, Rng& rng, const Res& res) {
  if (kind == "revolute") return revolute(rng, res, 0);
  if (kind == "clearance") return revolute(rng, res, 0.01);
  if (kind == "cylindrical") return cylindrical(rng, res);
  if (kind == "dshaft") return dshaft(rng, res);
  if (kind == "channel") return channel(rng, res);
  if (kind == "captured") return captured(rng, res);
  if (kind == "servo") return servo_pair(rng, res, false);
  if (kind == "stop") return servo_pair(rng, res, true);
  if (kind == "rest") return rest(rng, res);
  if (kind == "press") return press(rng, res);
  if (kind == "chain") return chain(rng, res);
  if (kind == "lever") return lever(rng, res);
  throw UsageError("synth: unknown kind '" + kind + "'");
}

// ---- poses and assembly --------------------------------------------------------------------------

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
  for (Model::PartsReason& st : m.stops)
    for (std::string& s : st.parts) s = pre + s;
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
  s.truth.stops.insert(s.truth.stops.end(), m.stops.begin(), m.stops.end());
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
  return {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance",
          "servo", "stop", "rest", "press", "chain", "lever", "scene"};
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
