// Synthetic surface patches for the fit tests: tessellated as CAD exporters do (vertices exactly on the
// surface, flat facets), built in a local frame and placed in a random rigid pose.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace kxf {

/// Fixed-seed generator with its own uniform mapping (the standard distributions differ between libraries).
struct Rng {
  explicit Rng(std::uint64_t seed) : g(seed) {}
  std::mt19937_64 g;
  double u01() { return static_cast<double>(g() >> 11) * 0x1.0p-53; }  ///< [0, 1)
  double uniform(double a, double b) { return a + (b - a) * u01(); }
  int integer(int lo, int hi) { return lo + static_cast<int>(u01() * (hi - lo + 1)); }  ///< lo..hi
  double normal() {  // Box-Muller
    const double a = 1.0 - u01(), b = u01();
    return std::sqrt(-2.0 * std::log(a)) * std::cos(2.0 * M_PI * b);
  }
  Eigen::Vector3d unit() {
    Eigen::Vector3d v(normal(), normal(), normal());
    return v.normalized();
  }
  /// A rotation uniform over SO(3) and a translation within +-100 in each coordinate.
  Eigen::Isometry3d pose() {
    Eigen::Quaterniond q(normal(), normal(), normal(), normal());
    q.normalize();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.toRotationMatrix();
    T.translation() = Eigen::Vector3d(uniform(-100, 100), uniform(-100, 100), uniform(-100, 100));
    return T;
  }
};

/// A triangle soup built up patch by patch.
struct Mesh {
  std::vector<Eigen::Vector3d> v;
  std::vector<Eigen::Vector3i> f;
  int add(const Eigen::Vector3d& p) {
    v.push_back(p);
    return static_cast<int>(v.size()) - 1;
  }
  void tri(int a, int b, int c) { f.emplace_back(a, b, c); }
  /// Quad a b c d counter-clockwise seen from the side it faces, as two triangles.
  void quad(int a, int b, int c, int d) {
    tri(a, b, c);
    tri(a, c, d);
  }
  void transform(const Eigen::Isometry3d& T) {
    for (auto& p : v) p = T * p;
  }
  kx::Vertices V() const {
    kx::Vertices out(static_cast<Eigen::Index>(v.size()), 3);
    for (std::size_t i = 0; i < v.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
    return out;
  }
  kx::Faces F() const {
    kx::Faces out(static_cast<Eigen::Index>(f.size()), 3);
    for (std::size_t i = 0; i < f.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = f[i].transpose();
    return out;
  }
  std::vector<std::int32_t> all() const {
    std::vector<std::int32_t> t(f.size());
    for (std::size_t i = 0; i < f.size(); ++i) t[i] = static_cast<std::int32_t>(i);
    return t;
  }
};

/// Side of a cylinder about +z from z = z0 to z0 + length: `segs` facets over the angle range
/// [phase, phase + arc] (arc = 2 pi: closed), `rings` facets along the length. Normals outward, or inward
/// (a hole) when !outward.
inline void cylinder_side(Mesh& m, double r, double length, int segs, double phase = 0, double arc = 2 * M_PI,
                          int rings = 1, bool outward = true, double z0 = 0) {
  const bool closed = arc >= 2 * M_PI - 1e-12;
  const int cols = closed ? segs : segs + 1;
  const int base = static_cast<int>(m.v.size());
  for (int j = 0; j <= rings; ++j)
    for (int i = 0; i < cols; ++i) {
      const double a = phase + arc * i / segs;
      m.add({r * std::cos(a), r * std::sin(a), z0 + length * j / rings});
    }
  auto id = [&](int i, int j) { return base + j * cols + (i % cols); };
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < segs; ++i) {
      if (outward)
        m.quad(id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
      else
        m.quad(id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
    }
}

/// Disc of radius r in the plane z = z, facing +z (up) or -z, as a fan of `segs` triangles.
inline void disc(Mesh& m, double r, double z, int segs, bool up) {
  const int c = m.add({0, 0, z});
  const int base = static_cast<int>(m.v.size());
  for (int i = 0; i < segs; ++i) m.add({r * std::cos(2 * M_PI * i / segs), r * std::sin(2 * M_PI * i / segs), z});
  for (int i = 0; i < segs; ++i) {
    const int a = base + i, b = base + (i + 1) % segs;
    if (up)
      m.tri(c, a, b);
    else
      m.tri(c, b, a);
  }
}

/// Spherical zone about the origin, polar angle theta from t0 to t1 (0 = +z pole), `segs` around and
/// `stacks` along theta, outward. A pole (t0 = 0) gets a fan.
inline void sphere_zone(Mesh& m, double r, double t0, double t1, int segs, int stacks) {
  auto at = [&](double t, double a) {
    return Eigen::Vector3d(r * std::sin(t) * std::cos(a), r * std::sin(t) * std::sin(a), r * std::cos(t));
  };
  const int base = static_cast<int>(m.v.size());
  for (int j = 0; j <= stacks; ++j)
    for (int i = 0; i < segs; ++i) m.add(at(t0 + (t1 - t0) * j / stacks, 2 * M_PI * i / segs));
  auto id = [&](int i, int j) { return base + j * segs + (i % segs); };
  for (int j = 0; j < stacks; ++j)
    for (int i = 0; i < segs; ++i) {
      // Outward: theta grows downward, the angle counter-clockwise seen from +z.
      if (j == 0 && t0 == 0)
        m.tri(id(0, 0), id(i, 1), id(i + 1, 1));  // fan around the pole (ring 0 is one point repeated)
      else
        m.quad(id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
    }
}

/// Rectangle spanned by edge vectors a, b from corner o, nx by ny quads, facing a x b.
inline void rectangle(Mesh& m, const Eigen::Vector3d& o, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      int nx = 4, int ny = 4) {
  const int base = static_cast<int>(m.v.size());
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.add(o + a * (double(i) / nx) + b * (double(j) / ny));
  auto id = [&](int i, int j) { return base + j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) m.quad(id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
}

}  // namespace kxf
