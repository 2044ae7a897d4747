#include "mass.h"

#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <unordered_map>
#include <vector>

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace kx::exporter {
namespace {

using Vec3 = Eigen::Vector3d;

/// Index of the first vertex at the same position as each vertex (exact coordinates).
std::vector<std::int64_t> weld_ids(const Vertices& V) {
  struct Key {
    double x, y, z;
    bool operator==(const Key& o) const { return std::memcmp(this, &o, sizeof(Key)) == 0; }
  };
  struct Hash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h[3];
      std::memcpy(h, &k, sizeof h);
      return static_cast<std::size_t>(h[0] * 0x9E3779B97F4A7C15ull ^ (h[1] + 0x632BE59BD9B4E019ull) * 31 ^ h[2] * 0x85EBCA77C2B2AE63ull);
    }
  };
  std::unordered_map<Key, std::int64_t, Hash> first;
  first.reserve(static_cast<std::size_t>(V.rows()));
  std::vector<std::int64_t> id(static_cast<std::size_t>(V.rows()));
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    Key k{V(i, 0) + 0.0, V(i, 1) + 0.0, V(i, 2) + 0.0};  // + 0.0: -0 and 0 alike
    id[static_cast<std::size_t>(i)] = first.emplace(k, i).first->second;
  }
  return id;
}

}  // namespace

VolumeIntegrals mesh_integrals(const Vertices& V, const Faces& F) {
  VolumeIntegrals r;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Vec3 a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(), c = V.row(F(f, 2)).transpose();
    const double det = a.dot(b.cross(c));  // six times the signed volume of the tetrahedron (0, a, b, c)
    r.volume += det / 6;
    const Vec3 s = a + b + c;
    r.first += det / 24 * s;
    // Tetrahedron with a vertex at the origin: int x x^T = det/120 (sum of p p^T over its vertices + s s^T).
    r.second += det / 120 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  return r;
}

std::size_t unpaired_edges(const Vertices& V, const Faces& F) {
  const std::vector<std::int64_t> id = weld_ids(V);
  std::unordered_map<std::uint64_t, int> directed;
  directed.reserve(static_cast<std::size_t>(F.rows()) * 3);
  auto key = [](std::int64_t u, std::int64_t v) { return static_cast<std::uint64_t>(u) << 32 | static_cast<std::uint64_t>(v); };
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const std::int64_t u = id[static_cast<std::size_t>(F(f, k))], v = id[static_cast<std::size_t>(F(f, (k + 1) % 3))];
      if (u != v) ++directed[key(u, v)];
    }
  std::size_t bad = 0;
  for (const auto& [k, n] : directed) {
    const std::uint64_t u = k >> 32, v = k & 0xFFFFFFFFull;
    const auto back = directed.find(v << 32 | u);
    if (n != 1 || back == directed.end() || back->second != 1) ++bad;
  }
  return bad;
}

std::optional<std::pair<Vertices, Faces>> convex_hull(const Vertices& V) {
  if (V.rows() < 4) return std::nullopt;
  std::vector<coordT> pts(static_cast<std::size_t>(V.rows()) * 3);
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (int k = 0; k < 3; ++k) pts[static_cast<std::size_t>(i) * 3 + static_cast<std::size_t>(k)] = V(i, k);
  std::FILE* devnull = std::fopen("/dev/null", "w");
  if (!devnull) return std::nullopt;
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, devnull);
  char options[] = "qhull Qt";
  const int code = qh_new_qhull(qh, 3, static_cast<int>(V.rows()), pts.data(), False, options, nullptr, devnull);
  std::optional<std::pair<Vertices, Faces>> out;
  if (code == 0) {
    std::vector<Vec3> verts;
    std::vector<std::array<std::int32_t, 3>> tris;
    std::unordered_map<int, std::int32_t> index;
    facetT* facet;
    FORALLfacets {
      if (facet->upperdelaunay) continue;
      std::array<std::int32_t, 3> t{};
      int n = 0;
      vertexT *vertex, **vertexp;
      FOREACHvertex_(facet->vertices) {
        if (n == 3) break;
        const int pid = qh_pointid(qh, vertex->point);
        auto it = index.find(pid);
        if (it == index.end()) {
          it = index.emplace(pid, static_cast<std::int32_t>(verts.size())).first;
          verts.emplace_back(vertex->point[0], vertex->point[1], vertex->point[2]);
        }
        t[static_cast<std::size_t>(n++)] = it->second;
      }
      if (n != 3) continue;
      const Vec3 nrm(facet->normal[0], facet->normal[1], facet->normal[2]);
      const Vec3 &a = verts[static_cast<std::size_t>(t[0])], &b = verts[static_cast<std::size_t>(t[1])],
                 &c = verts[static_cast<std::size_t>(t[2])];
      if ((b - a).cross(c - a).dot(nrm) < 0) std::swap(t[1], t[2]);
      tris.push_back(t);
    }
    Vertices HV(static_cast<Eigen::Index>(verts.size()), 3);
    for (std::size_t i = 0; i < verts.size(); ++i) HV.row(static_cast<Eigen::Index>(i)) = verts[i].transpose();
    Faces HF(static_cast<Eigen::Index>(tris.size()), 3);
    for (std::size_t i = 0; i < tris.size(); ++i)
      for (int k = 0; k < 3; ++k) HF(static_cast<Eigen::Index>(i), k) = tris[i][static_cast<std::size_t>(k)];
    if (HF.rows() >= 4) out.emplace(std::move(HV), std::move(HF));
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  std::fclose(devnull);
  return out;
}

VolumeIntegrals box_integrals(const Vec3& lo, const Vec3& hi) {
  VolumeIntegrals r;
  const Vec3 d = hi - lo, c = (lo + hi) / 2;
  r.volume = d.prod();
  r.first = r.volume * c;
  // Central second moments of a box: V d_i^2 / 12 on the diagonal; shifted to the origin by V c c^T.
  r.second = r.volume * (d.cwiseProduct(d) / 12).asDiagonal();
  r.second += r.volume * c * c.transpose();
  return r;
}

}  // namespace kx::exporter
