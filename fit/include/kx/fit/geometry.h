// What joint extraction asks of an assembly's geometry, whatever it is made of.
//
// A mesh answers through its triangles (contact triangles, OBB trees, the OpenCL kernels); a point cloud
// through its points (k-d trees, local planes). The extraction in extract.h reads contacts, splits them
// into smooth patches, fits axes and tries motions through this interface only, so both inputs go
// through the same fitting and classification code.
//
// "Elements" are a part's triangles (mesh) or points (cloud), by index.
#pragma once

#include "kx/fit/axis.h"
#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace kx::fit {

struct PartInfo {
  std::string name, source;
  long triangles = -1;  ///< mesh parts
  long points = -1;     ///< cloud parts
};

/// Where two parts touch: the elements of each side, sorted.
struct Contact {
  int a = -1, b = -1;                       ///< part indices, a < b
  std::vector<std::int32_t> elems_a, elems_b;
  double area = 0;                          ///< contact area (the smaller side's), model units squared
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  /// Of that area, the part where the sides interfere: elements inside the other part deeper than the
  /// tolerance (a press fit), included in the element lists.
  double overlap_area = 0;
};

/// A part's B-rep faces where the input has them (STEP): the face of each element and the faces' exact
/// surfaces (kx::BrepFace). Both null for meshes without faces and for point clouds.
struct BrepView {
  const std::vector<std::int32_t>* face_of = nullptr;
  const std::vector<BrepFace>* faces = nullptr;
  explicit operator bool() const { return face_of && faces; }
};

class Geometry {
 public:
  virtual ~Geometry() = default;

  virtual std::string source() const = 0;
  virtual std::string units() const = 0;
  virtual int part_count() const = 0;
  virtual PartInfo part(int i) const = 0;
  /// Volume of the part (enclosed by a mesh; estimated for a cloud), for choosing roots.
  virtual double volume(int i) const = 0;
  /// CLI.md's default tolerance for this input.
  virtual double default_tolerance() const = 0;
  /// Which engine answers the contact tests, in words.
  virtual std::string backend_name() const = 0;

  /// All touching part pairs at the tolerance, sorted by (a, b).
  virtual std::vector<Contact> contacts(double tolerance) = 0;

  /// Unit outward normal of one element.
  virtual Eigen::Vector3d normal(int part, std::int32_t e) const = 0;
  /// The variance (radians squared, along each tangent direction) of the part's normals about the surface's
  /// own: 0 for facet normals; a cloud's from how much neighbouring normals on one face differ. The Gauss
  /// map's tests widen by it (GaussMapOptions::normal_noise).
  virtual double normal_noise(int part) const {
    (void)part;
    return 0;
  }
  /// How near a surface's edge its answers are uncertain (model units): 0 for a mesh, whose edges are exact;
  /// a cloud's local planes reach over a neighbourhood, about two point spacings, so a trial motion that
  /// carries one surface off another's edge reads penetration up to that far before the edge.
  virtual double edge_reach(int part) const {
    (void)part;
    return 0;
  }
  /// For each of `elems`, the positions in `elems` of its neighbours among them (triangles sharing a
  /// vertex; points among each other's nearest neighbours).
  virtual std::vector<std::vector<std::size_t>> adjacency(int part, const std::vector<std::int32_t>& elems) const = 0;
  /// Surface area the elements cover (model units squared).
  virtual double area(int part, const std::vector<std::int32_t>& elems) const = 0;
  /// Oriented, area-weighted samples of the elements (see OrientedPoints). It and samples_into are called
  /// from several threads at once (the extractor's passes over a whole part).
  virtual OrientedPoints samples(int part, const std::vector<std::int32_t>& elems) const = 0;
  /// The same samples into `out` (a buffer reused from call to call: a geometry may keep its capacity).
  virtual void samples_into(int part, const std::vector<std::int32_t>& elems, OrientedPoints& out) const {
    out = samples(part, elems);
  }
  /// The outline of a flat patch of elements with plane normal `normal`: its boundary loops (outer rim and
  /// holes), each as points on the boundary. Points need not be ordered.
  virtual std::vector<std::vector<Eigen::Vector3d>> outline(int part, const std::vector<std::int32_t>& elems,
                                                            const Eigen::Vector3d& normal) const = 0;

  /// How far points are tracked from another part in trial motions (model units).
  virtual void set_reach(double reach) = 0;
  /// What the penetration queries keep for part pair (p, q) may be let go where keep(p, q) is false: the
  /// queries that follow do not move between those parts. Answers do not change; a pair asked for again
  /// costs its set-up again.
  virtual void keep_tracking(const std::function<bool(int, int)>& keep) { (void)keep; }
  /// How much deeper than in the pose as given part `moving`, moved by x -> R x + t, penetrates the
  /// parts `obstacles` (and they it), model units; may stop early once above stop_above. A geometry that
  /// can say where sets `where` (input frame, the moving part moved) to the point that went that deep.
  virtual double penetration_increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                      const std::vector<int>& obstacles, double stop_above = INFINITY,
                                      Eigen::Vector3d* where = nullptr) = 0;
  /// penetration_increase(...) > depth: whether the motion goes deeper than that. A geometry may answer it
  /// with less work than the largest increase takes (the mesh's does).
  virtual bool penetrates(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                          double depth) {
    return penetration_increase(moving, R, t, obstacles, depth) > depth;
  }
  /// The share (0..1, by area) of part i's surface that lies inside part j deeper than min_depth: a part
  /// sunk into another rather than touching it.
  virtual double inside_share(int i, int j, double min_depth) const = 0;
  /// Distance from p to the part's surface, or `cap` where none of it is nearer. Called from several
  /// threads at once.
  virtual double distance(int part, const Eigen::Vector3d& p, double cap) const = 0;
  /// The same, negative where p lies inside the part (as far as the geometry tells its sides), within
  /// -cap..cap. Called from several threads at once.
  virtual double signed_distance(int part, const Eigen::Vector3d& p, double cap) const { return distance(part, p, cap); }
  /// The part's B-rep faces, where it has them.
  virtual BrepView brep(int part) const {
    (void)part;
    return {};
  }
};

}  // namespace kx::fit
