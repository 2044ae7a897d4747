// Flat faces with holes, and the ring-built solids (see mesher.h).
#include "mesher.h"

namespace kx::synth::detail {
namespace {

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


}  // namespace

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


}  // namespace kx::synth::detail
