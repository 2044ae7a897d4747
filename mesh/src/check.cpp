#include "kx/mesh/check.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <sstream>
#include <unordered_map>

namespace kx {
namespace {

std::string where(const Part& p) {
  return p.source.empty() ? "part '" + p.name + "'" : p.source + " (part '" + p.name + "')";
}

struct VecKey {
  std::array<std::uint64_t, 3> bits;
  bool operator==(const VecKey&) const = default;
};
struct VecKeyHash {
  std::size_t operator()(const VecKey& k) const {
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint64_t b : k.bits) {
      h ^= b + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    }
    return static_cast<std::size_t>(h);
  }
};

VecKey key_of(const double* p) {
  VecKey k{};
  for (int i = 0; i < 3; ++i) {
    const double v = p[i] == 0.0 ? 0.0 : p[i];  // +0 and -0 are one position
    std::memcpy(&k.bits[i], &v, sizeof v);
  }
  return k;
}

// Welds vertices at identical positions and drops unreferenced ones.
void weld(Part& p) {
  std::unordered_map<VecKey, std::int32_t, VecKeyHash> index;
  index.reserve(static_cast<std::size_t>(p.V.rows()));
  std::vector<std::int32_t> remap(static_cast<std::size_t>(p.V.rows()), -1);
  std::vector<char> used(static_cast<std::size_t>(p.V.rows()), 0);
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used[static_cast<std::size_t>(p.F(f, k))] = 1;
  Vertices out(p.V.rows(), 3);
  std::int32_t n = 0;
  for (Eigen::Index v = 0; v < p.V.rows(); ++v) {
    if (!used[static_cast<std::size_t>(v)]) continue;
    auto [it, inserted] = index.try_emplace(key_of(p.V.row(v).data()), n);
    if (inserted) out.row(n++) = p.V.row(v);
    remap[static_cast<std::size_t>(v)] = it->second;
  }
  out.conservativeResize(n, 3);
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) p.F(f, k) = remap[static_cast<std::size_t>(p.F(f, k))];
  p.V = std::move(out);
}

std::uint64_t edge_key(std::int32_t a, std::int32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

struct DisjointSet {
  std::vector<std::int32_t> parent;
  explicit DisjointSet(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  std::int32_t find(std::int32_t x) {
    while (parent[static_cast<std::size_t>(x)] != x) {
      parent[static_cast<std::size_t>(x)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
      x = parent[static_cast<std::size_t>(x)];
    }
    return x;
  }
  void unite(std::int32_t a, std::int32_t b) { parent[static_cast<std::size_t>(find(a))] = find(b); }
};

}  // namespace

MeshReport check_part(Part& p, std::vector<std::string>& warnings) {
  MeshReport r;
  if (p.V.rows() == 0 || p.F.rows() == 0) throw InputError(where(p) + ": no triangles (empty mesh)");
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (p.F(f, k) < 0 || p.F(f, k) >= p.V.rows()) {
        std::ostringstream s;
        s << where(p) << ": face " << f << " refers to vertex " << p.F(f, k) << ", but there are only "
          << p.V.rows() << " vertices";
        throw InputError(s.str());
      }
  for (Eigen::Index v = 0; v < p.V.rows(); ++v)
    for (int k = 0; k < 3; ++k) {
      const double c = p.V(v, k);
      if (!std::isfinite(c)) {
        std::ostringstream s;
        s << where(p) << ": vertex " << v << " has a non-finite coordinate (" << c << ")";
        throw InputError(s.str());
      }
      if (std::abs(c) > kMaxCoordinate) {
        std::ostringstream s;
        s << where(p) << ": vertex " << v << " has an absurd coordinate (" << c << "; limit "
          << kMaxCoordinate << " model units)";
        throw InputError(s.str());
      }
    }

  weld(p);

  // Degenerate triangles: repeated vertices or (numerically) zero area relative to the part's size.
  const double scale = (p.V.colwise().maxCoeff() - p.V.colwise().minCoeff()).norm();
  const double min_double_area = 1e-24 * scale * scale;
  std::vector<std::array<std::int32_t, 3>> kept;
  kept.reserve(static_cast<std::size_t>(p.F.rows()));
  for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
    std::array<std::int32_t, 3> t{p.F(f, 0), p.F(f, 1), p.F(f, 2)};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++r.degenerate_removed;
      continue;
    }
    const Eigen::Vector3d a = p.V.row(t[0]).transpose(), b = p.V.row(t[1]).transpose(), c = p.V.row(t[2]).transpose();
    if ((b - a).cross(c - a).norm() <= min_double_area) {
      ++r.degenerate_removed;
      continue;
    }
    kept.push_back(t);
  }
  if (kept.empty())
    throw InputError(where(p) + ": only degenerate (zero-area) triangles, " + std::to_string(p.F.rows()) + " of them");

  // Duplicate faces (same three vertices, either orientation).
  {
    std::vector<std::size_t> order(kept.size());
    std::iota(order.begin(), order.end(), 0);
    auto sorted = [&](std::size_t i) {
      auto t = kept[i];
      std::sort(t.begin(), t.end());
      return t;
    };
    std::vector<std::array<std::int32_t, 3>> keys(kept.size());
    for (std::size_t i = 0; i < kept.size(); ++i) keys[i] = sorted(i);
    std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return keys[x] < keys[y] || (keys[x] == keys[y] && x < y); });
    std::vector<char> drop(kept.size(), 0);
    for (std::size_t i = 1; i < order.size(); ++i)
      if (keys[order[i]] == keys[order[i - 1]]) drop[order[i]] = 1;
    std::size_t w = 0;
    for (std::size_t i = 0; i < kept.size(); ++i)
      if (!drop[i]) kept[w++] = kept[i];
      else ++r.duplicate_faces_removed;
    kept.resize(w);
  }

  // Edge -> faces incidence.
  const std::size_t nf = kept.size();
  std::unordered_map<std::uint64_t, std::vector<std::int32_t>> edges;
  edges.reserve(nf * 2);
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) edges[edge_key(kept[f][k], kept[f][(k + 1) % 3])].push_back(static_cast<std::int32_t>(f));
  for (const auto& [e, fs] : edges) {
    if (fs.size() == 1) ++r.boundary_edges;
    else if (fs.size() > 2) ++r.nonmanifold_edges;
  }

  // Orientation: propagate across manifold edges (two faces must traverse the edge in opposite
  // directions), then per component choose outward where closed, else the majority as given.
  auto has_directed = [&](std::size_t f, std::int32_t a, std::int32_t b) {
    for (int k = 0; k < 3; ++k)
      if (kept[f][k] == a && kept[f][(k + 1) % 3] == b) return true;
    return false;
  };
  std::vector<signed char> flip(nf, -1);  // -1 unvisited, 0 keep, 1 flip (relative to the seed face)
  std::vector<std::int32_t> component(nf, -1);
  DisjointSet comps(nf);
  for (const auto& [e, fs] : edges)
    for (std::size_t i = 1; i < fs.size(); ++i) comps.unite(fs[0], fs[i]);
  std::vector<std::int32_t> stack;
  std::int32_t ncomp = 0;
  for (std::size_t seed = 0; seed < nf; ++seed) {
    if (flip[seed] != -1) continue;
    flip[seed] = 0;
    component[seed] = ncomp;
    stack.assign(1, static_cast<std::int32_t>(seed));
    while (!stack.empty()) {
      const std::size_t f = static_cast<std::size_t>(stack.back());
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        std::int32_t a = kept[f][k], b = kept[f][(k + 1) % 3];
        if (flip[f]) std::swap(a, b);  // direction of this edge in f's final orientation
        const auto& fs = edges[edge_key(a, b)];
        if (fs.size() != 2) continue;
        const std::size_t g = static_cast<std::size_t>(fs[0] == static_cast<std::int32_t>(f) ? fs[1] : fs[0]);
        if (flip[g] != -1) continue;
        // g must traverse b->a in its final orientation.
        flip[g] = has_directed(g, b, a) ? 0 : 1;
        component[g] = ncomp;
        stack.push_back(static_cast<std::int32_t>(g));
      }
    }
    ++ncomp;
  }
  r.components = static_cast<std::size_t>(ncomp);

  // Per component: closed? signed volume; flips relative to input.
  std::vector<char> comp_closed(static_cast<std::size_t>(ncomp), 1);
  for (const auto& [e, fs] : edges)
    if (fs.size() != 2)
      for (std::int32_t f : fs) comp_closed[static_cast<std::size_t>(component[static_cast<std::size_t>(f)])] = 0;
  std::vector<double> comp_vol(static_cast<std::size_t>(ncomp), 0.0);
  std::vector<std::size_t> comp_size(static_cast<std::size_t>(ncomp), 0), comp_flips(static_cast<std::size_t>(ncomp), 0);
  const Eigen::Vector3d o = p.V.row(kept[0][0]).transpose();
  for (std::size_t f = 0; f < nf; ++f) {
    const std::size_t c = static_cast<std::size_t>(component[f]);
    ++comp_size[c];
    comp_flips[c] += flip[f] ? 1 : 0;
    Eigen::Vector3d a = p.V.row(kept[f][0]).transpose() - o, b = p.V.row(kept[f][1]).transpose() - o,
                    cc = p.V.row(kept[f][2]).transpose() - o;
    const double v = a.dot(b.cross(cc));
    comp_vol[c] += flip[f] ? -v : v;
  }
  std::vector<char> invert(static_cast<std::size_t>(ncomp), 0);
  for (std::size_t c = 0; c < static_cast<std::size_t>(ncomp); ++c) {
    if (comp_closed[c]) invert[c] = comp_vol[c] < 0;
    else invert[c] = comp_flips[c] * 2 > comp_size[c];  // keep the majority's orientation
  }
  p.F.resize(static_cast<Eigen::Index>(nf), 3);
  for (std::size_t f = 0; f < nf; ++f) {
    const bool fl = (flip[f] != 0) != (invert[static_cast<std::size_t>(component[f])] != 0);
    if (fl) ++r.faces_flipped;
    const auto& t = kept[f];
    p.F.row(static_cast<Eigen::Index>(f)) << t[0], fl ? t[2] : t[1], fl ? t[1] : t[2];
  }

  const std::string w = where(p);
  if (r.degenerate_removed) warnings.push_back(w + ": dropped " + std::to_string(r.degenerate_removed) + " degenerate triangles");
  if (r.duplicate_faces_removed) warnings.push_back(w + ": dropped " + std::to_string(r.duplicate_faces_removed) + " duplicate triangles");
  if (r.boundary_edges) warnings.push_back(w + ": open mesh, " + std::to_string(r.boundary_edges) + " boundary edges");
  if (r.nonmanifold_edges) warnings.push_back(w + ": " + std::to_string(r.nonmanifold_edges) + " non-manifold edges");
  if (r.faces_flipped) warnings.push_back(w + ": re-oriented " + std::to_string(r.faces_flipped) + " of " + std::to_string(nf) + " triangles");
  return r;
}

void check_unique_names(const std::vector<Part>& parts) {
  std::map<std::string, const Part*> seen;
  for (const Part& p : parts) {
    auto [it, inserted] = seen.emplace(p.name, &p);
    if (!inserted)
      throw InputError("duplicate part name '" + p.name + "': " + it->second->source + " and " + p.source);
  }
}

}  // namespace kx
