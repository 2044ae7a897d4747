// Samples of a contact, the Gauss map of their normals, sliding directions.
#include "kx/core/angles.h"
#include "kx/fit/axis.h"

#include "robust.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace kx::fit {

namespace {


void check_sizes(const OrientedPoints& s, const char* what) {
  if (s.n.size() != s.p.size() || s.w.size() != s.p.size() ||
      (!s.on_surface.empty() && s.on_surface.size() != s.p.size()))
    throw UsageError(std::string(what) + ": OrientedPoints arrays differ in length (p " +
                     std::to_string(s.p.size()) + ", n " + std::to_string(s.n.size()) + ", w " +
                     std::to_string(s.w.size()) + ", on_surface " + std::to_string(s.on_surface.size()) + ")");
}

}  // namespace

OrientedPoints samples_from_triangles(const Vertices& V, const Faces& F, const std::vector<std::int32_t>& tris) {
  OrientedPoints s;
  samples_from_triangles(V, F, tris, s);
  return s;
}

void samples_from_triangles(const Vertices& V, const Faces& F, const std::vector<std::int32_t>& tris, OrientedPoints& s) {
  s.fit_normals = false;
  // Sized for every triangle, written in place, cut to the triangles kept.
  s.p.resize(4 * tris.size());
  s.n.resize(4 * tris.size());
  s.w.resize(4 * tris.size());
  s.on_surface.resize(4 * tris.size());
  std::size_t m = 0;
  for (std::int32_t t : tris) {
    if (t < 0 || t >= F.rows())
      throw UsageError("samples_from_triangles: triangle " + std::to_string(t) + " out of range (mesh has " +
                       std::to_string(F.rows()) + ")");
    Eigen::Vector3d c[3];
    for (int k = 0; k < 3; ++k) {
      const std::int32_t v = F(t, k);
      if (v < 0 || v >= V.rows())
        throw UsageError("samples_from_triangles: triangle " + std::to_string(t) + " refers to vertex " +
                         std::to_string(v) + " (mesh has " + std::to_string(V.rows()) + ")");
      c[k] = V.row(v).transpose();
    }
    const Eigen::Vector3d e1 = c[1] - c[0], e2 = c[2] - c[0];
    const Eigen::Vector3d cr = e1.cross(e2);
    const double len = cr.norm();
    const double edge2 = std::max({e1.squaredNorm(), e2.squaredNorm(), (c[2] - c[1]).squaredNorm()});
    if (!(len > 1e-12 * edge2) || !std::isfinite(len)) continue;
    const Eigen::Vector3d n = cr / len;
    const double area = 0.5 * len;
    s.p[m] = (c[0] + c[1] + c[2]) / 3.0;
    s.n[m] = n;
    s.w[m] = area;
    s.on_surface[m] = 0;
    ++m;
    for (int k = 0; k < 3; ++k, ++m) {
      s.p[m] = c[k];
      s.n[m] = n;
      s.w[m] = area / 3.0;
      s.on_surface[m] = 1;
    }
  }
  s.p.resize(m);
  s.n.resize(m);
  s.w.resize(m);
  s.on_surface.resize(m);
}

void append(OrientedPoints& dst, const OrientedPoints& src) {
  check_sizes(dst, "append");
  check_sizes(src, "append");
  if (!dst.on_surface.empty() || !src.on_surface.empty()) {
    dst.on_surface.resize(dst.p.size(), 1);
    if (src.on_surface.empty())
      dst.on_surface.insert(dst.on_surface.end(), src.p.size(), 1);
    else
      dst.on_surface.insert(dst.on_surface.end(), src.on_surface.begin(), src.on_surface.end());
  }
  dst.fit_normals = dst.p.empty() ? src.fit_normals : dst.fit_normals && src.fit_normals;
  dst.p.insert(dst.p.end(), src.p.begin(), src.p.end());
  dst.n.insert(dst.n.end(), src.n.begin(), src.n.end());
  dst.w.insert(dst.w.end(), src.w.begin(), src.w.end());
}

std::string to_string(SurfaceKind k) {
  switch (k) {
    case SurfaceKind::Plane: return "plane";
    case SurfaceKind::Cylinder: return "cylinder";
    case SurfaceKind::Sphere: return "sphere";
    case SurfaceKind::Mixed: return "mixed";
  }
  return "mixed";
}

GaussMap gauss_map(const OrientedPoints& s, const GaussMapOptions& opt) {
  check_sizes(s, "gauss_map");
  GaussMap g;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  double W = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double nn = s.n[i].norm();
    if (!(s.w[i] > 0) || !(nn > 0)) continue;
    const Eigen::Vector3d n = s.n[i] / nn;
    M += s.w[i] * n * n.transpose();
    mean += s.w[i] * n;
    W += s.w[i];
  }
  if (!(W > 0)) return g;
  M /= W;
  mean /= W;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  g.eigenvalues = es.eigenvalues();  // ascending
  g.eigenvectors = es.eigenvectors();
  g.mean_normal_length = mean.norm();
  const double l0 = g.eigenvalues[0], l1 = g.eigenvalues[1], l2 = g.eigenvalues[2];

  const double plane_spread = opt.plane_spread + 2.0 * opt.normal_noise;
  if (l2 >= 1.0 - plane_spread && mean.squaredNorm() >= 1.0 - 2.0 * plane_spread) {
    g.kind = SurfaceKind::Plane;
    g.direction = mean.normalized();
    return g;
  }
  if (l0 <= opt.circle_flatness + opt.normal_noise && l1 >= plane_spread) {
    g.kind = SurfaceKind::Cylinder;
    g.direction = detail::canonical_sign(g.eigenvectors.col(0));
    Eigen::Vector3d u, v;
    detail::orthonormal_basis(g.direction, u, v);
    std::vector<double> angles;
    angles.reserve(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (!(s.w[i] > 0)) continue;
      const double x = s.n[i].dot(u), y = s.n[i].dot(v);
      if (std::hypot(x, y) < 0.5 * s.n[i].norm()) continue;  // far off the great circle: no angle
      angles.push_back(std::atan2(y, x));
    }
    g.arc_deg = detail::arc_coverage_deg(std::move(angles));
    return g;
  }
  if (l0 >= opt.sphere_spread) {
    // The point nearest every normal line: sum w (I - n n^T) (c - p) = 0. Well conditioned here, since
    // sum w (I - n n^T) = W (I - M) has eigenvalues W (1 - l) >= W (1 - l2) > 0.
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double nn = s.n[i].norm();
      if (!(s.w[i] > 0) || !(nn > 0)) continue;
      const Eigen::Vector3d n = s.n[i] / nn;
      const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - n * n.transpose();
      A += s.w[i] * P;
      b += s.w[i] * P * s.p[i];
    }
    const Eigen::Vector3d c = A.ldlt().solve(b);
    double R = 0;
    for (std::size_t i = 0; i < s.size(); ++i)
      if (s.w[i] > 0) R += s.w[i] * (s.p[i] - c).norm();
    R /= W;
    double var = 0;
    for (std::size_t i = 0; i < s.size(); ++i)
      if (s.w[i] > 0) {
        const double e = (s.p[i] - c).norm() - R;
        var += s.w[i] * e * e;
      }
    g.centre = c;
    g.radius = R;
    g.radial_spread = R > 0 ? std::sqrt(var / W) / R : 0.0;
    if (R > 0 && g.radial_spread <= opt.sphere_tolerance) g.kind = SurfaceKind::Sphere;
  }
  return g;
}

SlideDirection slide_direction(const OrientedPoints& s, const SlideOptions& opt) {
  check_sizes(s, "slide_direction");
  SlideDirection out;
  struct Cluster {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double w = 0;
    Eigen::Vector3d mean() const { return sum.normalized(); }
  };
  std::vector<std::size_t> order(s.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return s.w[a] > s.w[b]; });
  const double cos_join = std::cos(opt.cluster_deg * kRadPerDeg);
  std::vector<Cluster> clusters;
  double total = 0;
  for (std::size_t i : order) {
    const double nn = s.n[i].norm();
    if (!(s.w[i] > 0) || !(nn > 0)) continue;
    const Eigen::Vector3d n = s.n[i] / nn;
    total += s.w[i];
    Cluster* best = nullptr;
    double best_cos = cos_join;
    for (Cluster& c : clusters) {
      const double cs = c.mean().dot(n);
      if (cs >= best_cos) {
        best_cos = cs;
        best = &c;
      }
    }
    if (!best) best = &clusters.emplace_back();
    best->sum += s.w[i] * n;
    best->w += s.w[i];
  }
  std::vector<Eigen::Vector3d> normals;
  std::vector<double> weights;
  for (const Cluster& c : clusters)
    if (c.w >= opt.min_plane_fraction * total && c.sum.norm() > 0) {
      normals.push_back(c.mean());
      weights.push_back(c.w);
    }
  out.planes = static_cast<int>(normals.size());
  if (normals.empty()) {
    out.reason = "no samples";
    return out;
  }
  // Largest angle between two cluster normals taken as lines (0..90 degrees).
  double widest = 0;
  for (std::size_t a = 0; a < normals.size(); ++a)
    for (std::size_t b = a + 1; b < normals.size(); ++b)
      widest = std::max(widest, std::atan2(normals[a].cross(normals[b]).norm(), std::abs(normals[a].dot(normals[b]))));
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  double W = 0;
  for (std::size_t c = 0; c < normals.size(); ++c) {
    M += weights[c] * normals[c] * normals[c].transpose();
    W += weights[c];
  }
  M /= W;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  out.direction = detail::canonical_sign(es.eigenvectors().col(0));
  for (const Eigen::Vector3d& n : normals)
    out.spread_deg = std::max(out.spread_deg, std::asin(std::min(1.0, std::abs(n.dot(out.direction)))) * kDegPerRad);
  if (widest * kDegPerRad < opt.min_angle_deg) {
    out.reason = "the plane normals do not span two directions (" + std::to_string(out.planes) +
                 " plane(s), widest " + std::to_string(widest * kDegPerRad) + " degrees apart)";
    return out;
  }
  if (out.spread_deg > opt.max_spread_deg) {
    out.reason = "the plane normals span three directions (a normal " + std::to_string(out.spread_deg) +
                 " degrees off the best sliding plane)";
    return out;
  }
  out.ok = true;
  return out;
}

}  // namespace kx::fit
