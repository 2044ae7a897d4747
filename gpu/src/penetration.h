// Signed distance of points to a part's surface through its OBB tree, and the per-pair sample caches
// behind ContactEngine::penetration_increase.
#pragma once

#include "obbtree.h"

#include <Eigen/Core>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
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
  /// The tree's leaf that holds it; -1 where it is the hint's face and the hint named no leaf that holds it.
  std::int32_t leaf = -1;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< the nearest face's unit outward normal
};

/// Nearest surface point of part (V, F, tree) to p within radius; inside is judged by the nearest face's
/// outward normal (the face that sees p most squarely where several are nearest: an edge or a vertex).
/// With `enough` >= 0 the search ends at the first face found within `enough` of p: then dist is that
/// face's distance (an upper bound of the nearest one), `inside` means nothing, and `early` is set.
/// `hint`: a face likely near p (a neighbouring point's), looked at first; it changes nothing but the time.
/// Where a search may look first: a face, and the leaf of the tree that holds it (a neighbouring point's
/// Nearest::face and Nearest::leaf); either may be -1.
struct Hint {
  std::int64_t face = -1;
  std::int32_t leaf = -1;
};
/// `near_first`: with `enough`, search within `enough` of p first and the whole radius only where no face
/// lies that near; the same answer, sooner where a face within `enough` is likely (a point sliding on the
/// surface), later where there is none (a point pushed deep inside).
Nearest closest(const Vertices& V, const Faces& F, const ObbTree& tree, const Eigen::Vector3d& p, double radius,
                double enough = -1, Hint hint = {}, bool near_first = false);

/// A part's surface samples (its vertices, its faces' centroids and its edges' midpoints) by index,
/// computed from the mesh when asked for rather than stored: only the edge list is kept. The part must
/// outlive it.
class SurfaceSamples {
 public:
  explicit SurfaceSamples(const Part& p);
  std::size_t size() const { return static_cast<std::size_t>(part_->V.rows() + part_->F.rows()) + edges_.size(); }
  Eigen::Vector3d at(std::size_t i) const;
  /// Whether inside and outside, as closest() judges them by the nearest face, are one solid's: every
  /// edge shared by exactly two faces that run it opposite ways (closed, consistently oriented), and the
  /// edge-connected bodies' bounding boxes apart (none inside or through another). Of a part that is not,
  /// points may be judged inside and outside with no surface between them (bodies through one another, a
  /// face turned the wrong way), so that a ball free of its surface says nothing of the points in it.
  bool one_solid() const { return one_solid_; }

 private:
  const Part* part_;
  std::vector<std::array<std::uint32_t, 2>> edges_;  // each edge once, (lower, higher) vertex
  bool one_solid_ = false;
};

/// Balls found free of a part's surface round points outside it, kept by place for the penetration
/// queries that come after: every point in such a ball is outside, by at least its distance from the
/// ball's edge, so a sample that lands in one needs no search. Parts do not move in their own frames, so
/// what it holds stays true for as long as the meshes live. A slot is overwritten by whatever lands on it
/// next (a direct-mapped cache of fixed size). Safe to use from several threads at once.
class NearCache {
 public:
  /// `slots` is rounded up to a power of two; nothing is kept for any of the `parts` until keep() is
  /// called for it.
  NearCache(std::size_t slots, std::size_t parts);
  /// Keeps balls free of `part` in cells of this edge from now on. Not while clearance() or put() run.
  void keep(int part, double cell);
  /// How far inside the ball kept on x's slot for `part` x lies, less the rounding of both: every point
  /// within that of x is outside the part. 0 or less where x is in no such ball (the slot's ball may come
  /// from a neighbouring cell: only its own centre and radius count, not the cell it was found in).
  double clearance(int part, const Eigen::Vector3d& x) const;
  /// Keeps a ball of radius `free` round x, outside `part` and clear of its surface.
  void put(int part, const Eigen::Vector3d& x, float free);
  std::size_t memory_bytes() const { return slots_ * kWords * sizeof(std::uint64_t); }

 private:
  // A slot is four words: the centre's coordinates (the bits of three doubles), and the radius (the
  // bits of a float, low half) with the part plus one (high half; 0: an empty slot). Groups of slots
  // share a sequence number, odd while one of them is written: a reader copies the words and keeps them
  // if the number was even and the same before and after (no lock taken to read), a writer makes it odd
  // to write. Each number has a cache line of its own.
  static constexpr std::size_t kWords = 4, kGroups = 256;
  struct alignas(64) Sequence {
    std::atomic<std::uint32_t> n{0};
  };
  bool kept(int part) const { return part >= 0 && static_cast<std::size_t>(part) < inv_cell_.size() && inv_cell_[static_cast<std::size_t>(part)] > 0; }
  std::size_t slot(int part, const Eigen::Vector3d& x) const;
  std::size_t slots_ = 0;
  std::unique_ptr<std::atomic<std::uint64_t>[]> words_;
  std::unique_ptr<Sequence[]> sequences_;
  std::vector<double> inv_cell_;
};

}  // namespace kx::gpu
