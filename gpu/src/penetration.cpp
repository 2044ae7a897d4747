#include "penetration.h"

#include "kernels/trimath.h"
#include "kx/core/union_find.h"

#include <Eigen/Geometry>

#include <bit>
#include <cmath>
#include <algorithm>
#include <map>
#include <stdexcept>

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

// closest() in one search: everything within radius is looked at until a face within `enough` is met.
Nearest search(const Vertices& V, const Faces& F, const ObbTree& tree, const Eigen::Vector3d& p, double radius, double enough,
               Hint hint) {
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
  // One face looked at, in leaf `leaf`; true when the search may end (a face within `enough`). A face
  // whose box lies farther than sqrt(cap2) is passed over as if not looked at (it is left to the descent).
  auto consider = [&](std::uint32_t f, std::int32_t leaf, double cap2 = INFINITY) {
    kx_v3 T[3];
    for (int c = 0; c < 3; ++c) T[c] = v3(V.row(F(f, c)).transpose());
    // Nothing farther than the best so far (and its ties) can change the answer: the triangle's bounding
    // box, nearer than the triangle, rules most of a leaf out before the exact distance is worked out.
    const double reach = best + 2 * tie_eps, reach2 = reach * reach;
    const double gx = box_gap(P.x, T[0].x, T[1].x, T[2].x), gy = box_gap(P.y, T[0].y, T[1].y, T[2].y),
                 gz = box_gap(P.z, T[0].z, T[1].z, T[2].z);
    // A face passed over bounds the distance from below as a box left unopened does.
    const double g2 = gx * gx + gy * gy + gz * gz;
    if (g2 > cap2) return false;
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
      out.leaf = leaf;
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
  // A face near p already known (a neighbouring sample's) bounds the search from the start. Where the
  // search may end at a face within `enough`, the rest of that face's leaf is looked at next, for one:
  // neighbours' nearest faces are mostly in the same leaf, and then the tree is not descended at all.
  // (Faces whose box is farther than `enough` are left to the descent.)
  const bool face_hint = hint.face >= 0 && hint.face < F.rows();
  const ObbNode* h = hint.leaf >= 0 && static_cast<std::size_t>(hint.leaf) < nodes.size() && nodes[static_cast<std::size_t>(hint.leaf)].leaf()
                         ? &nodes[static_cast<std::size_t>(hint.leaf)]
                         : nullptr;
  // The leaf is reported with the face only where it holds it.
  const bool holds = h && face_hint && std::find(order.begin() + h->first, order.begin() + h->first + h->count, static_cast<std::uint32_t>(hint.face)) != order.begin() + h->first + h->count;
  if (face_hint && consider(static_cast<std::uint32_t>(hint.face), holds ? hint.leaf : -1)) return out;
  if (enough >= 0 && h)
    for (std::uint32_t k = h->first; k < h->first + h->count; ++k)
      if (order[k] != hint.face && consider(order[k], hint.leaf, enough * enough)) return out;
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
      if (consider(order[k], id)) return out;
  }
  if (!out.found) out.beyond = std::max(radius, std::sqrt(beyond2));
  return out;
}

}  // namespace

Nearest closest(const Vertices& V, const Faces& F, const ObbTree& tree, const Eigen::Vector3d& p, double radius, double enough,
                Hint hint, bool near_first) {
  // Near first: within `enough` only (boxes and faces beyond it, which cannot end the search, are passed
  // over unopened), and the face it ends at is the one the whole search would have ended at (the same
  // order, less what holds no such face). Only where there is none is everything within the radius looked at.
  if (near_first && enough >= 0 && enough < radius) {
    const Nearest near = search(V, F, tree, p, enough, enough, hint);
    if (near.early) return near;
    return search(V, F, tree, p, radius, -1, hint);
  }
  return search(V, F, tree, p, radius, enough, hint);
}

NearCache::NearCache(std::size_t slots, std::size_t parts) : inv_cell_(parts, 0.0) {
  std::size_t n = 1;
  while (n < slots) n <<= 1;
  slots_ = n;
  words_.reset(new std::atomic<std::uint64_t>[n * kWords]());
  sequences_.reset(new Sequence[kGroups]);
}

void NearCache::keep(int part, double cell) {
  if (part >= 0 && static_cast<std::size_t>(part) < inv_cell_.size() && cell > 0 && std::isfinite(cell))
    inv_cell_[static_cast<std::size_t>(part)] = 1.0 / cell;
}

std::size_t NearCache::slot(int part, const Eigen::Vector3d& x) const {
  const double s = inv_cell_[static_cast<std::size_t>(part)];
  auto cell = [&](double v) { return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(std::clamp(v * s, -1e18, 1e18)))); };
  std::uint64_t h = static_cast<std::uint64_t>(part) * 0x9e3779b97f4a7c15ull;
  for (std::uint64_t c : {cell(x.x()), cell(x.y()), cell(x.z())}) {
    h ^= c + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    h *= 0xbf58476d1ce4e5b9ull;
  }
  h ^= h >> 31;
  return static_cast<std::size_t>(h) & (slots_ - 1);
}

double NearCache::clearance(int part, const Eigen::Vector3d& x) const {
  if (!kept(part)) return 0;
  const std::size_t k = slot(part, x);
  const std::atomic<std::uint32_t>& seq = sequences_[k % kGroups].n;
  std::uint64_t w[kWords];
  for (;;) {
    const std::uint32_t before = seq.load(std::memory_order_acquire);
    if (before & 1) continue;  // being written
    for (std::size_t i = 0; i < kWords; ++i) w[i] = words_[k * kWords + i].load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (seq.load(std::memory_order_relaxed) == before) break;
  }
  if (w[3] >> 32 != static_cast<std::uint64_t>(part) + 1) return 0;
  const Eigen::Vector3d c(std::bit_cast<double>(w[0]), std::bit_cast<double>(w[1]), std::bit_cast<double>(w[2]));
  const float free = std::bit_cast<float>(static_cast<std::uint32_t>(w[3] & 0xffffffffu));
  // The float radius and the distance as computed are both within this of the true ones.
  const double slack = 1e-9 * (1.0 + x.cwiseAbs().maxCoeff());
  return static_cast<double>(free) - (x - c).norm() - slack;
}

void NearCache::put(int part, const Eigen::Vector3d& x, float free) {
  if (!kept(part) || !(free > 0) || !std::isfinite(free) || !x.allFinite()) return;
  const std::size_t k = slot(part, x);
  std::atomic<std::uint32_t>& seq = sequences_[k % kGroups].n;
  std::uint32_t n = seq.load(std::memory_order_relaxed);
  for (;;) {
    if (n & 1) {
      n = seq.load(std::memory_order_relaxed);
      continue;
    }
    if (seq.compare_exchange_weak(n, n + 1, std::memory_order_acquire, std::memory_order_relaxed)) break;
  }
  std::atomic_thread_fence(std::memory_order_release);
  words_[k * kWords + 0].store(std::bit_cast<std::uint64_t>(x.x()), std::memory_order_relaxed);
  words_[k * kWords + 1].store(std::bit_cast<std::uint64_t>(x.y()), std::memory_order_relaxed);
  words_[k * kWords + 2].store(std::bit_cast<std::uint64_t>(x.z()), std::memory_order_relaxed);
  words_[k * kWords + 3].store((static_cast<std::uint64_t>(part) + 1) << 32 | std::bit_cast<std::uint32_t>(free), std::memory_order_relaxed);
  seq.store(n + 2, std::memory_order_release);
}

SurfaceSamples::SurfaceSamples(const Part& p) : part_(&p) {
  // Every face's edges, (lower, higher) vertex with the direction the face runs it in the lowest bit.
  const Eigen::Index nf = p.F.rows(), nv = p.V.rows();
  if (nv >= (Eigen::Index{1} << 31)) throw std::length_error("a part of 2^31 vertices or more");
  std::vector<std::uint64_t> keyed;
  keyed.reserve(static_cast<std::size_t>(nf) * 3);
  bool valid = nf >= 4;
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      std::uint64_t u = static_cast<std::uint32_t>(p.F(f, k)), v = static_cast<std::uint32_t>(p.F(f, (k + 1) % 3));
      valid = valid && u != v;
      const std::uint64_t up = u > v;
      if (u > v) std::swap(u, v);
      keyed.push_back(u << 33 | v << 1 | up);
    }
  std::sort(keyed.begin(), keyed.end());
  // Closed and consistently oriented: each edge twice, once each way.
  bool closed = valid && keyed.size() % 2 == 0;
  for (std::size_t i = 0; closed && i < keyed.size(); i += 2)
    closed = keyed[i] >> 1 == keyed[i + 1] >> 1 && (keyed[i] & 1) == 0 && (keyed[i + 1] & 1) == 1 &&
             (i + 2 == keyed.size() || keyed[i + 2] >> 1 != keyed[i] >> 1);
  edges_.reserve(closed ? keyed.size() / 2 : keyed.size());
  for (std::size_t i = 0; i < keyed.size(); ++i)
    if (i == 0 || keyed[i] >> 1 != keyed[i - 1] >> 1)
      edges_.push_back({static_cast<std::uint32_t>(keyed[i] >> 33), static_cast<std::uint32_t>(keyed[i] >> 1 & 0xffffffffull)});
  edges_.shrink_to_fit();
  keyed = {};
  if (!closed) return;
  // Bodies: vertices joined by edges; each one's bounding box, apart from every other's.
  UnionFind bodies_of(static_cast<std::size_t>(nv));
  for (const auto& e : edges_) bodies_of.unite(static_cast<int>(e[0]), static_cast<int>(e[1]));
  std::map<int, Eigen::AlignedBox3d> bodies;
  constexpr std::size_t kMaxBodies = 256;  // more: not looked at, and not taken for one solid
  for (Eigen::Index i = 0; i < nv; ++i) {
    bodies[bodies_of.find(static_cast<int>(i))].extend(Eigen::Vector3d(p.V.row(i).transpose()));
    if (bodies.size() > kMaxBodies) return;
  }
  for (auto i = bodies.begin(); i != bodies.end(); ++i)
    for (auto j = std::next(i); j != bodies.end(); ++j)
      if (i->second.intersects(j->second)) return;
  one_solid_ = true;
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
