// Oriented-bounding-box tree over one part's triangles, built once and kept.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace kx::gpu {

/// An oriented box: centre c, axes as the columns of R (orthonormal, right-handed), half-extents e.
struct Obb {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
};

/// Rigid transform x -> R x + t.
struct Rigid {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  bool identity() const { return R == Eigen::Matrix3d::Identity() && t.isZero(); }
};

/// True unless a separating axis shows the boxes at least `margin` apart. `b_in_a` maps b's frame into
/// a's. Conservative: may say "overlap" for boxes slightly farther apart than margin, never the reverse.
bool obb_overlap(const Obb& a, const Obb& b, const Rigid& b_in_a, double margin);

/// An Obb stored in single precision (two axes; the third is their cross product), its extents grown to
/// cover the rounding: a tree node costs 56 bytes instead of 136, and tests on it stay conservative.
struct ObbF {
  float r0[3], r1[3], c[3], e[3];
  static ObbF pack(const Obb& b);
  Obb unpack() const;
};

struct ObbNode {
  ObbF box;
  std::uint32_t first = 0;  ///< a leaf: its first triangle in order(); an inner node: its left child
  std::uint32_t count = 0;  ///< a leaf: its number of triangles (> 0); an inner node: 0
  bool leaf() const { return count > 0; }
  std::int32_t left() const { return static_cast<std::int32_t>(first); }
  std::int32_t right() const { return static_cast<std::int32_t>(first) + 1; }  ///< children are adjacent
};

class ObbTree {
 public:
  /// V, F: the part's mesh (kept by reference: it must outlive the tree). leaf_size: triangles per leaf.
  ObbTree(const Vertices& V, const Faces& F, int leaf_size = 16);
  const std::vector<ObbNode>& nodes() const { return nodes_; }
  const std::vector<std::uint32_t>& order() const { return order_; }
  Obb root() const { return nodes_.front().box.unpack(); }
  std::size_t memory_bytes() const { return nodes_.capacity() * sizeof(ObbNode) + order_.capacity() * 4; }

 private:
  void build(std::uint32_t id, std::uint32_t first, std::uint32_t count, int leaf_size, std::vector<Eigen::Vector3f>& centroids);
  Obb fit(std::uint32_t first, std::uint32_t count, const std::vector<Eigen::Vector3f>& centroids) const;
  const Vertices& V_;
  const Faces& F_;
  std::vector<ObbNode> nodes_;
  std::vector<std::uint32_t> order_;
};

/// Dual traversal: calls emit(leaf_a, leaf_b) for every pair of leaves whose boxes come within margin,
/// with b placed in a's frame by b_in_a.
template <class Emit>
void traverse(const ObbTree& A, const ObbTree& B, const Rigid& b_in_a, double margin, Emit&& emit);

}  // namespace kx::gpu

#include "obbtree_impl.h"
