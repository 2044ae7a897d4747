#include "kx/core/assembly.h"

#include <Eigen/Geometry>

namespace kx {

Bounds bounds(const Assembly& a) {
  Bounds b;
  bool first = true;
  for (const Part& p : a.parts) {
    if (p.V.rows() == 0) continue;
    const Eigen::Vector3d lo = p.V.colwise().minCoeff().transpose();
    const Eigen::Vector3d hi = p.V.colwise().maxCoeff().transpose();
    if (first) {
      b.lo = lo;
      b.hi = hi;
      first = false;
    } else {
      b.lo = b.lo.cwiseMin(lo);
      b.hi = b.hi.cwiseMax(hi);
    }
  }
  return b;
}

double signed_volume(const Vertices& V, const Faces& F) {
  // Sum of signed tetrahedra against a reference point near the mesh, for numerical stability.
  if (F.rows() == 0) return 0.0;
  const Eigen::Vector3d o = V.row(F(0, 0)).transpose();
  double six_vol = 0.0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose() - o;
    const Eigen::Vector3d b = V.row(F(f, 1)).transpose() - o;
    const Eigen::Vector3d c = V.row(F(f, 2)).transpose() - o;
    six_vol += a.dot(b.cross(c));
  }
  return six_vol / 6.0;
}

double surface_area(const Vertices& V, const Faces& F) {
  double area = 0.0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose();
    const Eigen::Vector3d b = V.row(F(f, 1)).transpose();
    const Eigen::Vector3d c = V.row(F(f, 2)).transpose();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

}  // namespace kx
