// Occlusion queries for the virtual scanner of `kinex sample --views`: a bounding-volume hierarchy over
// every triangle of an assembly (all parts together) and a segment test against it.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace kx::cloud {

class TriangleBvh {
 public:
  /// Every triangle of every part (face indices must be valid); degenerate triangles are kept, a
  /// segment never hits them.
  explicit TriangleBvh(const Assembly& a);

  /// True when the open segment from `from` to `to`, shortened by `margin` at the `to` end, crosses a
  /// triangle other than triangle `skip_face` of part `skip_part`.
  bool blocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double margin, std::size_t skip_part,
               Eigen::Index skip_face) const;

  std::size_t triangles() const { return tri_.size(); }

 private:
  struct Tri {
    Eigen::Vector3d a, e1, e2;
    std::uint32_t part;
    std::int32_t face;
  };
  struct Node {
    Eigen::Vector3d lo, hi;
    std::uint32_t first = 0, count = 0;  ///< a leaf's triangles (count > 0), else first is the right child
  };
  std::uint32_t build(std::uint32_t first, std::uint32_t count, std::vector<Eigen::Vector3d>& centroids);

  std::vector<Tri> tri_;
  std::vector<Node> nodes_;
};

}  // namespace kx::cloud
