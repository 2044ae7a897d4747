// The generator's mesher: random numbers and resolution, polygons, and closed triangle meshes built from
// rings (surfaces of revolution, prisms) and from loops (stacks of prisms with flat faces holding holes and
// features). See synth.cpp for the conventions every part follows.
#pragma once

#include "kx/core/errors.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace kx::synth::detail {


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
inline int distinct(int n, int other) { return n == other ? n + 1 : n; }

// ---- polygons (counter-clockwise about the origin) -----------------------------------------------

/// Regular n-gon inscribed in the circle of radius r, first vertex at angle `phase`.
inline Polygon circle(double r, int n, double phase) {
  Polygon p(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const double a = phase + kTwoPi * j / n;
    p[static_cast<std::size_t>(j)] = Vec2(r * std::cos(a), r * std::sin(a));
  }
  return p;
}

/// w x h rectangle centred on the origin, vertices exactly at its four corners, each side of width w cut
/// into nx segments and each side of height h into ny.
inline Polygon rectangle(double w, double h, int nx, int ny) {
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
inline Polygon d_profile(double r, double d, int n_full, int n_flat) {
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

inline double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Angle of p about the origin in [0, 2 pi).
inline double angle_of(const Vec2& p) {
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

/// Signed area of a polygon (positive counter-clockwise).
inline double signed_area(const Polygon& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) a += cross2(p[i], p[(i + 1) % p.size()]);
  return a / 2;
}

/// A solid of revolution about z from a (radius, z) profile, counter-clockwise in that half-plane.
Mesh revolve(const std::vector<Vec2>& profile, int n, double phase, double wall_step);
/// A prism from z0 to z1 of the outer polygon with the inner one as a through hole.
Mesh prism_with_hole(const Polygon& outer, const Polygon& inner, double z0, double z1, double wall_step);
/// A solid prism from z0 to z1.
Mesh solid_prism(const Polygon& poly, double z0, double z1, double wall_step);

}  // namespace kx::synth::detail
