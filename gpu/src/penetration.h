// Signed distance of points to a part's surface through its OBB tree, and the per-pair sample caches
// behind ContactEngine::penetration_increase.
#pragma once

#include "obbtree.h"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <vector>

namespace kx::gpu {

struct Nearest {
  double dist = 0;        ///< distance to the surface (capped search: see closest())
  bool inside = false;    ///< the point is behind the nearest face (inside the solid)
  bool found = false;     ///< a face lies within the search radius
  bool early = false;     ///< the search ended at a face within `enough` (see closest())
  /// Not found: a lower bound of the distance to the surface, at least the radius (the nearest box that
  /// the search left unopened).
  double beyond = 0;
  std::int64_t face = -1;  ///< the face found (nearest, or the one within `enough`)
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< the nearest face's unit outward normal
};

/// Nearest surface point of part (V, F, tree) to p within radius; inside is judged by the nearest face's
/// outward normal (the face that sees p most squarely where several are nearest: an edge or a vertex).
/// With `enough` >= 0 the search ends at the first face found within `enough` of p: then dist is that
/// face's distance (an upper bound of the nearest one), `inside` means nothing, and `early` is set.
/// `hint`: a face likely near p (a neighbouring point's), looked at first; it changes nothing but the time.
Nearest closest(const Vertices& V, const Faces& F, const ObbTree& tree, const Eigen::Vector3d& p, double radius,
                double enough = -1, std::int64_t hint = -1);

/// A part's surface samples (its vertices, its faces' centroids and its edges' midpoints) by index,
/// computed from the mesh when asked for rather than stored: only the edge list is kept. The part must
/// outlive it.
class SurfaceSamples {
 public:
  explicit SurfaceSamples(const Part& p);
  std::size_t size() const { return static_cast<std::size_t>(part_->V.rows() + part_->F.rows()) + edges_.size(); }
  Eigen::Vector3d at(std::size_t i) const;

 private:
  const Part* part_;
  std::vector<std::array<std::uint32_t, 2>> edges_;  // each edge once, (lower, higher) vertex
};

}  // namespace kx::gpu
