#include "kx/mesh/check.h"

#include "weld.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <numeric>
#include <sstream>
#include <unordered_map>

namespace kx {
namespace {

std::string where(const Part& p) {
  return p.source.empty() ? "part '" + p.name + "'" : p.source + " (part '" + p.name + "')";
}

// Welds vertices at identical positions and drops unreferenced ones.
void weld(Part& p) {
  const auto nv = static_cast<std::size_t>(p.V.rows());
  std::vector<char> used(nv, 0);
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used[static_cast<std::size_t>(p.F(f, k))] = 1;
  detail::PointWelder w(nv);
  std::vector<std::int32_t> remap(nv, -1);
  for (std::size_t v = 0; v < nv; ++v)
    if (used[v]) remap[v] = w.insert(p.V(static_cast<Eigen::Index>(v), 0), p.V(static_cast<Eigen::Index>(v), 1), p.V(static_cast<Eigen::Index>(v), 2));
  const auto& pts = w.points();
  if (pts.size() / 3 == nv) {
    bool identity = true;
    for (std::size_t v = 0; v < nv && identity; ++v) identity = remap[v] == static_cast<std::int32_t>(v);
    if (identity) return;  // already welded and compact (as the STL reader leaves it)
  }
  p.V.resize(static_cast<Eigen::Index>(pts.size() / 3), 3);
  std::copy(pts.begin(), pts.end(), p.V.data());
  for (Eigen::Index f = 0; f < p.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) p.F(f, k) = remap[static_cast<std::size_t>(p.F(f, k))];
}

// Vertex -> incident faces, compressed rows.
struct Incidence {
  std::vector<std::int32_t> offset, faces;
  Incidence(const std::vector<std::array<std::int32_t, 3>>& tris, std::size_t nv) : offset(nv + 1, 0), faces(tris.size() * 3) {
    for (const auto& t : tris)
      for (std::int32_t v : t) ++offset[static_cast<std::size_t>(v) + 1];
    for (std::size_t v = 0; v < nv; ++v) offset[v + 1] += offset[v];
    std::vector<std::int32_t> fill(offset.begin(), offset.end() - 1);
    for (std::size_t f = 0; f < tris.size(); ++f)
      for (std::int32_t v : tris[f]) faces[static_cast<std::size_t>(fill[static_cast<std::size_t>(v)]++)] = static_cast<std::int32_t>(f);
  }
  template <class Fn>
  void each(std::int32_t v, Fn&& fn) const {
    for (std::int32_t i = offset[static_cast<std::size_t>(v)]; i < offset[static_cast<std::size_t>(v) + 1]; ++i) fn(faces[static_cast<std::size_t>(i)]);
  }
};

bool has_vertex(const std::array<std::int32_t, 3>& t, std::int32_t v) { return t[0] == v || t[1] == v || t[2] == v; }
bool has_directed(const std::array<std::int32_t, 3>& t, std::int32_t a, std::int32_t b) {
  for (int k = 0; k < 3; ++k)
    if (t[k] == a && t[(k + 1) % 3] == b) return true;
  return false;
}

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

  const bool faced = !p.face_of_triangle.empty();
  if (faced && p.face_of_triangle.size() != static_cast<std::size_t>(p.F.rows()))
    throw InputError(where(p) + ": " + std::to_string(p.face_of_triangle.size()) + " B-rep face ids for " + std::to_string(p.F.rows()) + " triangles");
  if (faced)
    for (std::int32_t id : p.face_of_triangle)
      if (id < 0 || static_cast<std::size_t>(id) >= p.brep_faces.size())
        throw InputError(where(p) + ": a triangle refers to B-rep face " + std::to_string(id) + ", but there are only " +
                         std::to_string(p.brep_faces.size()));

  weld(p);
  const auto nv = static_cast<std::size_t>(p.V.rows());

  // Degenerate triangles: repeated vertices or (numerically) zero area relative to the part's size.
  const double scale = (p.V.colwise().maxCoeff() - p.V.colwise().minCoeff()).norm();
  const double min_double_area = 1e-24 * scale * scale;
  std::vector<std::array<std::int32_t, 3>> kept;
  std::vector<std::int32_t> kept_face;  // B-rep face of each kept triangle (parts with face ids)
  kept.reserve(static_cast<std::size_t>(p.F.rows()));
  for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
    const std::array<std::int32_t, 3> t{p.F(f, 0), p.F(f, 1), p.F(f, 2)};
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
    if (faced) kept_face.push_back(p.face_of_triangle[static_cast<std::size_t>(f)]);
  }
  if (kept.empty())
    throw InputError(where(p) + ": only degenerate (zero-area) triangles, " + std::to_string(p.F.rows()) + " of them");

  // Duplicate faces (same three vertices, either orientation): the later copy goes.
  {
    Incidence inc(kept, nv);
    std::vector<char> drop(kept.size(), 0);
    for (std::size_t f = 0; f < kept.size(); ++f) {
      const auto& t = kept[f];
      inc.each(t[0], [&](std::int32_t g) {
        if (static_cast<std::size_t>(g) < f && !drop[static_cast<std::size_t>(g)] && has_vertex(kept[static_cast<std::size_t>(g)], t[1]) &&
            has_vertex(kept[static_cast<std::size_t>(g)], t[2]))
          drop[f] = 1;
      });
    }
    std::size_t w = 0;
    for (std::size_t f = 0; f < kept.size(); ++f)
      if (!drop[f]) {
        if (faced) kept_face[w] = kept_face[f];
        kept[w++] = kept[f];
      }
    if (faced) kept_face.resize(w);
    r.duplicate_faces_removed = kept.size() - w;
    kept.resize(w);
  }

  // Edges through the incidence lists: the faces on edge (a, b) are those of a's that also hold b.
  const std::size_t nf = kept.size();
  const Incidence inc(kept, nv);
  auto faces_on_edge = [&](std::int32_t a, std::int32_t b, std::int32_t* out, int cap) {
    int n = 0;
    inc.each(a, [&](std::int32_t g) {
      if (has_vertex(kept[static_cast<std::size_t>(g)], b)) {
        if (n < cap) out[n] = g;
        ++n;
      }
    });
    return n;
  };
  std::vector<char> comp_closed;
  std::vector<signed char> flip(nf, -1);  // -1 unvisited, 0 keep, 1 flip (relative to the seed face)
  std::vector<std::int32_t> component(nf, -1);
  std::vector<std::int32_t> stack;
  std::int32_t ncomp = 0;
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      std::int32_t on[3];
      const int n = faces_on_edge(kept[f][k], kept[f][(k + 1) % 3], on, 3);
      if (n == 1) ++r.boundary_edges;
      else if (n > 2 && on[0] == static_cast<std::int32_t>(f)) ++r.nonmanifold_edges;  // counted once, by its first face
    }

  // Orientation: propagate from a seed face across edges (two faces must traverse a shared edge in
  // opposite directions), then per component choose outward where closed, else the majority as given.
  for (std::size_t seed = 0; seed < nf; ++seed) {
    if (flip[seed] != -1) continue;
    flip[seed] = 0;
    component[seed] = ncomp;
    comp_closed.push_back(1);
    stack.assign(1, static_cast<std::int32_t>(seed));
    while (!stack.empty()) {
      const auto f = static_cast<std::size_t>(stack.back());
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        std::int32_t a = kept[f][k], b = kept[f][(k + 1) % 3];
        if (flip[f]) std::swap(a, b);  // direction of this edge in f's final orientation
        std::int32_t on[3];
        const int n = faces_on_edge(a, b, on, 3);
        // Across a boundary edge there is nothing; across a non-manifold one (two sheets meeting on an
        // edge, as exporters write touching bodies) which face pairs with which is unknown, so neither
        // is oriented from the other: each sheet keeps its own (outward where closed, else the file's).
        if (n != 2) {
          comp_closed.back() = 0;
          continue;
        }
        inc.each(a, [&](std::int32_t g) {
          const auto gu = static_cast<std::size_t>(g);
          if (gu == f || flip[gu] != -1 || !has_vertex(kept[gu], b)) return;
          flip[gu] = has_directed(kept[gu], b, a) ? 0 : 1;  // g must traverse b->a in its final orientation
          component[gu] = ncomp;
          stack.push_back(g);
        });
      }
    }
    ++ncomp;
  }
  r.components = static_cast<std::size_t>(ncomp);

  std::vector<double> comp_vol(static_cast<std::size_t>(ncomp), 0.0);
  std::vector<std::size_t> comp_size(static_cast<std::size_t>(ncomp), 0), comp_flips(static_cast<std::size_t>(ncomp), 0);
  const Eigen::Vector3d o = p.V.row(kept[0][0]).transpose();
  for (std::size_t f = 0; f < nf; ++f) {
    const auto c = static_cast<std::size_t>(component[f]);
    ++comp_size[c];
    comp_flips[c] += flip[f] ? 1 : 0;
    const Eigen::Vector3d a = p.V.row(kept[f][0]).transpose() - o, b = p.V.row(kept[f][1]).transpose() - o,
                          cc = p.V.row(kept[f][2]).transpose() - o;
    const double v = a.dot(b.cross(cc));
    comp_vol[c] += flip[f] ? -v : v;
  }
  // A closed shell inside another closed shell bounds a cavity (facing inward) or is a body embedded in
  // it (facing outward, as CAD exports of screws in a housing): the file's own orientation, by majority,
  // decides those. Shells inside no other are turned outward. Nesting depth is the number of other
  // closed shells whose winding number at one of its vertices is (about) one.
  std::vector<int> depth(static_cast<std::size_t>(ncomp), 0);
  {
    std::vector<std::vector<std::size_t>> faces_of(static_cast<std::size_t>(ncomp));
    std::size_t closed_faces = 0, closed_comps = 0;
    for (std::size_t f = 0; f < nf; ++f)
      if (comp_closed[static_cast<std::size_t>(component[f])]) {
        faces_of[static_cast<std::size_t>(component[f])].push_back(f);
        ++closed_faces;
      }
    for (std::size_t c = 0; c < static_cast<std::size_t>(ncomp); ++c) closed_comps += comp_closed[c] ? 1 : 0;
    // Quadratic in the shells: only where that stays cheap (CAD parts have a handful of shells).
    if (closed_comps > 1 && static_cast<double>(closed_comps) * static_cast<double>(closed_faces) < 5e7) {
      for (std::size_t c = 0; c < static_cast<std::size_t>(ncomp); ++c) {
        if (!comp_closed[c]) continue;
        const Eigen::Vector3d q = p.V.row(kept[faces_of[c].front()][0]).transpose();
        for (std::size_t d = 0; d < static_cast<std::size_t>(ncomp); ++d) {
          if (d == c || !comp_closed[d]) continue;
          double solid = 0;  // sum of signed solid angles (Van Oosterom and Strackee), orientation as found
          for (std::size_t f : faces_of[d]) {
            Eigen::Vector3d a = p.V.row(kept[f][0]).transpose() - q, b = p.V.row(kept[f][1]).transpose() - q,
                            cc = p.V.row(kept[f][2]).transpose() - q;
            if (flip[f]) std::swap(b, cc);
            const double la = a.norm(), lb = b.norm(), lc = cc.norm();
            const double num = a.dot(b.cross(cc));
            const double den = la * lb * lc + a.dot(b) * lc + a.dot(cc) * lb + b.dot(cc) * la;
            solid += 2.0 * std::atan2(num, den);
          }
          if (std::abs(solid) / (4.0 * std::numbers::pi) > 0.5) ++depth[c];
        }
      }
    }
  }
  std::vector<char> invert(static_cast<std::size_t>(ncomp), 0);
  for (std::size_t c = 0; c < static_cast<std::size_t>(ncomp); ++c) {
    if (comp_closed[c] && depth[c] == 0) invert[c] = comp_vol[c] < 0;
    else invert[c] = comp_flips[c] * 2 > comp_size[c];  // keep the majority's orientation
  }
  p.F.resize(static_cast<Eigen::Index>(nf), 3);
  for (std::size_t f = 0; f < nf; ++f) {
    const bool fl = (flip[f] != 0) != (invert[static_cast<std::size_t>(component[f])] != 0);
    if (fl) ++r.faces_flipped;
    const auto& t = kept[f];
    p.F.row(static_cast<Eigen::Index>(f)) << t[0], fl ? t[2] : t[1], fl ? t[1] : t[2];
  }
  if (faced) p.face_of_triangle = std::move(kept_face);
  // Vertices no longer referenced (only in dropped triangles) are kept: indices stay stable and the
  // arrays stay plain; they cost nothing downstream, which walks faces.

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
