// Mass properties of triangle meshes: volume integrals by the divergence theorem, convex hulls (qhull).
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <optional>
#include <string>

namespace kx::exporter {

/// Volume integrals of a solid: int 1, int x, int x x^T over it (per unit density).
struct VolumeIntegrals {
  double volume = 0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  VolumeIntegrals& operator+=(const VolumeIntegrals& o) {
    volume += o.volume;
    first += o.first;
    second += o.second;
    return *this;
  }
};

/// The integrals of the region a closed, outward-oriented triangle mesh bounds (signed: an inside-out
/// mesh gives a negative volume), summed over tetrahedra from the origin.
VolumeIntegrals mesh_integrals(const Vertices& V, const Faces& F);

/// Boundary edges of the mesh, vertices identified by position: edges with no opposite, oppositely
/// directed partner exactly once (open, non-manifold or inconsistently oriented). 0 for a closed,
/// consistently oriented surface.
std::size_t unpaired_edges(const Vertices& V, const Faces& F);

/// The convex hull of the vertices as outward triangles; nullopt when it has no volume (flat, a line,
/// fewer than four points) or qhull fails.
std::optional<std::pair<Vertices, Faces>> convex_hull(const Vertices& V);

/// The integrals of a solid box [lo, hi].
VolumeIntegrals box_integrals(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

}  // namespace kx::exporter
