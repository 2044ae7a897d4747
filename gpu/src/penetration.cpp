#include "penetration.h"

#include "kernels/trimath.h"

#include <cmath>
#include <algorithm>

namespace kx::gpu {
namespace {

// Squared distance from p to a stored box, straight from its single-precision fields.
double point_obb_d2(const ObbF& b, const Eigen::Vector3d& p) {
  const double d[3] = {p.x() - b.c[0], p.y() - b.c[1], p.z() - b.c[2]};
  const double r2[3] = {static_cast<double>(b.r0[1]) * b.r1[2] - static_cast<double>(b.r0[2]) * b.r1[1],
                        static_cast<double>(b.r0[2]) * b.r1[0] - static_cast<double>(b.r0[0]) * b.r1[2],
                        static_cast<double>(b.r0[0]) * b.r1[1] - static_cast<double>(b.r0[1]) * b.r1[0]};
  const double q[3] = {d[0] * b.r0[0] + d[1] * b.r0[1] + d[2] * b.r0[2], d[0] * b.r1[0] + d[1] * b.r1[1] + d[2] * b.r1[2],
                       d[0] * r2[0] + d[1] * r2[1] + d[2] * r2[2]};
  double s = 0;
  for (int i = 0; i < 3; ++i) {
    const double x = std::abs(q[i]) - b.e[i];
    if (x > 0) s += x * x;
  }
  return s;
}

// How far x lies outside the interval spanned by a, b and c (0 within it).
double box_gap(double x, double a, double b, double c) {
  const double lo = std::min(a, std::min(b, c)), hi = std::max(a, std::max(b, c));
  return x < lo ? lo - x : x > hi ? x - hi : 0.0;
}

kx_v3 v3(const Eigen::Vector3d& x) { return kx_mk(x.x(), x.y(), x.z()); }

}  // namespace

Nearest closest(const Vertices& V, const Faces& F, const ObbTree& tree, const Eigen::Vector3d& p, double radius, double enough,
                std::int64_t hint) {
  Nearest out;
  double best_facing = -1;  // |cos| between (p - c) and the face normal, to break ties at edges and vertices
  const auto& nodes = tree.nodes();
  const auto& order = tree.order();
  // (node, its squared distance), reused across calls on this thread.
  thread_local std::vector<std::pair<std::int32_t, double>> stack;
  stack.clear();
  stack.emplace_back(0, point_obb_d2(nodes[0].box, p));
  const kx_v3 P = v3(p);
  // Distances equal within rounding (an edge or a vertex nearest, met through several faces) are ties;
  // rounding grows with the coordinates' magnitude.
  const double tie_eps = 1e-10 * (1.0 + p.cwiseAbs().maxCoeff());
  double best = radius;
  double beyond2 = INFINITY;  // nearest box left unopened, squared
  // One face looked at; true when the search may end (a face within `enough`).
  auto consider = [&](std::uint32_t f) {
    kx_v3 T[3];
    for (int c = 0; c < 3; ++c) T[c] = v3(V.row(F(f, c)).transpose());
    // Nothing farther than the best so far (and its ties) can change the answer: the triangle's bounding
    // box, nearer than the triangle, rules most of a leaf out before the exact distance is worked out.
    const double reach = best + 2 * tie_eps, reach2 = reach * reach;
    const double gx = box_gap(P.x, T[0].x, T[1].x, T[2].x), gy = box_gap(P.y, T[0].y, T[1].y, T[2].y),
                 gz = box_gap(P.z, T[0].z, T[1].z, T[2].z);
    // A face passed over bounds the distance from below as a box left unopened does.
    const double g2 = gx * gx + gy * gy + gz * gz;
    if (g2 > reach2) {
      beyond2 = std::min(beyond2, g2);
      return false;
    }
    const kx_v3 c = kx_closest_on_tri(P, T[0], T[1], T[2]);
    const kx_v3 d = kx_sub(P, c);
    const double d2 = kx_dot(d, d);
    if (d2 > reach2) {
      beyond2 = std::min(beyond2, d2);
      return false;
    }
    const kx_v3 nrm = kx_tri_normal(T);
    const double len = std::sqrt(d2);
    const double side = len > 0 ? kx_dot(d, nrm) / len : 0.0;
    // Same distance within rounding: keep the face that sees p most squarely (at a convex edge or
    // vertex every nearest face sees an outside point from its front).
    const bool tie = out.found && std::abs(len - best) <= tie_eps;
    if ((len < best && !tie) || (tie && std::abs(side) > best_facing)) {
      if (!tie || len < best) best = len;
      best_facing = std::abs(side);
      out.found = true;
      out.dist = best;
      out.face = static_cast<std::int64_t>(f);
      // A point in the nearest face's plane (|side| ~ 0) is on the boundary, not inside.
      out.inside = side < -1e-6;
      out.normal = Eigen::Vector3d(nrm.x, nrm.y, nrm.z);
      if (best <= enough) {
        out.early = true;
        return true;
      }
    }
    return false;
  };
  // A face near p already known (a neighbouring sample's): it bounds the search from the start.
  if (hint >= 0 && hint < F.rows() && consider(static_cast<std::uint32_t>(hint))) return out;
  while (!stack.empty()) {
    const auto [id, d2n] = stack.back();
    stack.pop_back();
    const double reach2 = (best + tie_eps) * (best + tie_eps);
    if (d2n > reach2) {
      beyond2 = std::min(beyond2, d2n);
      continue;
    }
    const ObbNode& n = nodes[static_cast<std::size_t>(id)];
    if (!n.leaf()) {
      // Nearer child last, so it is searched first; children beyond the best so far are not pushed.
      const double dl = point_obb_d2(nodes[static_cast<std::size_t>(n.left())].box, p);
      const double dr = point_obb_d2(nodes[static_cast<std::size_t>(n.right())].box, p);
      const bool left_first = dl < dr;
      const std::pair<std::int32_t, double> a{left_first ? n.right() : n.left(), left_first ? dr : dl};
      const std::pair<std::int32_t, double> b{left_first ? n.left() : n.right(), left_first ? dl : dr};
      if (a.second <= reach2) stack.push_back(a);
      else beyond2 = std::min(beyond2, a.second);
      if (b.second <= reach2) stack.push_back(b);
      else beyond2 = std::min(beyond2, b.second);
      continue;
    }
    for (std::uint32_t k = n.first; k < n.first + n.count; ++k)
      if (consider(order[k])) return out;
  }
  if (!out.found) out.beyond = std::max(radius, std::sqrt(beyond2));
  return out;
}

SurfaceSamples::SurfaceSamples(const Part& p) : part_(&p) {
  edges_.reserve(static_cast<std::size_t>(p.F.rows()) * 3);
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      std::uint32_t u = static_cast<std::uint32_t>(p.F(f, k)), v = static_cast<std::uint32_t>(p.F(f, (k + 1) % 3));
      if (u > v) std::swap(u, v);
      edges_.push_back({u, v});
    }
  std::sort(edges_.begin(), edges_.end());
  edges_.erase(std::unique(edges_.begin(), edges_.end()), edges_.end());
  edges_.shrink_to_fit();
}

Eigen::Vector3d SurfaceSamples::at(std::size_t i) const {
  const auto nv = static_cast<std::size_t>(part_->V.rows()), nf = static_cast<std::size_t>(part_->F.rows());
  if (i < nv) return part_->V.row(static_cast<Eigen::Index>(i)).transpose();
  if (i < nv + nf) {
    const auto f = static_cast<Eigen::Index>(i - nv);
    return (part_->V.row(part_->F(f, 0)) + part_->V.row(part_->F(f, 1)) + part_->V.row(part_->F(f, 2))).transpose() / 3.0;
  }
  const auto& e = edges_[i - nv - nf];
  return 0.5 * (part_->V.row(e[0]) + part_->V.row(e[1])).transpose();
}

}  // namespace kx::gpu
