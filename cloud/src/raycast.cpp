#include "raycast.h"

#include <Eigen/Geometry>  // cross(): declared in Eigen/Core, defined here

#include <algorithm>
#include <cmath>
#include <numeric>

namespace kx::cloud {
namespace {

constexpr std::uint32_t kLeafSize = 4;

// Slab test of the segment origin + t dir, t in [0, tmax], against a box; inv = 1 / dir (inf where 0).
bool hits_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& o, const Eigen::Vector3d& inv, double tmax) {
  double t0 = 0, t1 = tmax;
  for (int k = 0; k < 3; ++k) {
    double a = (lo[k] - o[k]) * inv[k], b = (hi[k] - o[k]) * inv[k];
    if (std::isnan(a) || std::isnan(b)) {  // 0 * inf: the segment lies in the slab's boundary plane
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

}  // namespace

TriangleBvh::TriangleBvh(const Assembly& a) {
  std::vector<Eigen::Vector3d> centroids;
  for (std::size_t pi = 0; pi < a.parts.size(); ++pi) {
    const Part& p = a.parts[pi];
    for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
      const Eigen::Vector3d x = p.V.row(p.F(f, 0)).transpose(), y = p.V.row(p.F(f, 1)).transpose(), z = p.V.row(p.F(f, 2)).transpose();
      tri_.push_back({x, y - x, z - x, static_cast<std::uint32_t>(pi), static_cast<std::int32_t>(f)});
      centroids.push_back((x + y + z) / 3);
    }
  }
  if (!tri_.empty()) {
    nodes_.reserve(2 * tri_.size() / kLeafSize + 2);
    build(0, static_cast<std::uint32_t>(tri_.size()), centroids);
  }
}

std::uint32_t TriangleBvh::build(std::uint32_t first, std::uint32_t count, std::vector<Eigen::Vector3d>& centroids) {
  const auto at = static_cast<std::uint32_t>(nodes_.size());
  nodes_.emplace_back();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo, clo = lo, chi = hi;
  for (std::uint32_t i = first; i < first + count; ++i) {
    const Tri& t = tri_[i];
    for (const Eigen::Vector3d& v : {t.a, Eigen::Vector3d(t.a + t.e1), Eigen::Vector3d(t.a + t.e2)}) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    clo = clo.cwiseMin(centroids[i]);
    chi = chi.cwiseMax(centroids[i]);
  }
  nodes_[at].lo = lo;
  nodes_[at].hi = hi;
  Eigen::Index axis = 0;
  const double spread = (chi - clo).maxCoeff(&axis);
  if (count <= kLeafSize || !(spread > 0)) {
    nodes_[at].first = first;
    nodes_[at].count = count;
    return at;
  }
  // Median split along the centroids' longest extent, triangles and centroids permuted together.
  const std::uint32_t half = count / 2;
  std::vector<std::uint32_t> order(count);
  std::iota(order.begin(), order.end(), first);
  std::nth_element(order.begin(), order.begin() + half, order.end(),
                   [&](std::uint32_t x, std::uint32_t y) { return centroids[x][axis] < centroids[y][axis]; });
  std::vector<Tri> t(count);
  std::vector<Eigen::Vector3d> c(count);
  for (std::uint32_t i = 0; i < count; ++i) t[i] = tri_[order[i]], c[i] = centroids[order[i]];
  std::copy(t.begin(), t.end(), tri_.begin() + first);
  std::copy(c.begin(), c.end(), centroids.begin() + first);
  build(first, half, centroids);  // the left child is at + 1
  const std::uint32_t right = build(first + half, count - half, centroids);
  nodes_[at].first = right;
  nodes_[at].count = 0;
  return at;
}

bool TriangleBvh::blocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double margin, std::size_t skip_part,
                          Eigen::Index skip_face) const {
  if (nodes_.empty()) return false;
  const Eigen::Vector3d d = to - from;
  const double len = d.norm();
  if (!(len > margin)) return false;
  const Eigen::Vector3d dir = d / len;
  const double tmax = len - margin;
  const Eigen::Vector3d inv = dir.cwiseInverse();
  std::uint32_t stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (!hits_box(n.lo, n.hi, from, inv, tmax)) continue;
    if (n.count == 0) {
      const auto self = static_cast<std::uint32_t>(&n - nodes_.data());
      if (top + 2 > 128) return true;  // cannot happen with median splits (depth ~ log2 of the count)
      stack[top++] = n.first;
      stack[top++] = self + 1;
      continue;
    }
    for (std::uint32_t i = n.first; i < n.first + n.count; ++i) {
      const Tri& t = tri_[i];
      if (t.part == skip_part && t.face == skip_face) continue;
      // Moller-Trumbore.
      const Eigen::Vector3d pv = dir.cross(t.e2);
      const double det = t.e1.dot(pv);
      if (!(std::abs(det) > 1e-300)) continue;
      const double id = 1.0 / det;
      const Eigen::Vector3d tv = from - t.a;
      const double u = tv.dot(pv) * id;
      if (u < 0 || u > 1) continue;
      const Eigen::Vector3d qv = tv.cross(t.e1);
      const double v = dir.dot(qv) * id;
      if (v < 0 || u + v > 1) continue;
      const double s = t.e2.dot(qv) * id;
      if (s > 0 && s < tmax) return true;
    }
  }
  return false;
}

}  // namespace kx::cloud
