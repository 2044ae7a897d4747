// Signed distance of points to a part's surface through its OBB tree, and the per-pair sample caches
// behind ContactEngine::penetration_increase.
#pragma once

#include "obbtree.h"

#include <Eigen/Core>

#include <vector>

namespace kx::gpu {

struct Nearest {
  double dist = 0;        ///< distance to the surface (capped search: see closest())
  bool inside = false;    ///< the point is behind the nearest face (inside the solid)
  bool found = false;     ///< a face lies within the search radius
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< the nearest face's unit outward normal
};

/// Nearest surface point of part (V, F, tree) to p within radius; inside is judged by the nearest face's
/// outward normal (the face that sees p most squarely where several are nearest: an edge or a vertex).
Nearest closest(const Vertices& V, const Faces& F, const ObbTree& tree, const Eigen::Vector3d& p, double radius);

/// Surface samples of a part: vertices, edge midpoints and face centroids.
std::vector<Eigen::Vector3d> surface_samples(const Vertices& V, const Faces& F);

}  // namespace kx::gpu
