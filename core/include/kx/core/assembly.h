// Plain-data geometry traded between kinex modules.
//
// No OpenMesh type crosses this boundary: a part is vertex and face arrays.
#pragma once

#include "kx/core/errors.h"

#include <Eigen/Core>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace kx {

/// V  #V by 3 vertex positions, one row per vertex (row-major: rows are contiguous xyz).
using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// F  #F by 3 vertex indices into V, counter-clockwise seen from outside for a closed, outward mesh.
using Faces = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// A circular edge of a B-rep face (a STEP file's exact geometry), in the assembly's frame.
struct BrepCircle {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
  double radius = 0;
};

/// The exact surface of one B-rep face a part's triangles were tessellated from, in the assembly's frame.
/// Axis-symmetric kinds carry their axis (point on it, unit direction) and radius (cone: at `point`;
/// torus: the major radius); a sphere its centre (`point`) and radius; a plane a point and its normal.
struct BrepFace {
  enum class Kind { Plane, Cylinder, Cone, Sphere, Torus, Other };
  Kind kind = Kind::Other;
  Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
  double radius = 0;
  std::vector<BrepCircle> circles;  ///< the face's circular edges (a plane's rims and holes)
};

/// One rigid part of an assembly: a triangle mesh in the assembly's common frame and unit.
struct Part {
  std::string name;    ///< unique within the assembly (file stem or object name)
  std::string source;  ///< the file it came from (plus "#object" for a multi-object file)
  Vertices V;
  Faces F;
  /// Parts read from a B-rep (STEP): the face of `brep_faces` each triangle came from, one per row of F.
  /// Both empty for mesh files; check_part keeps them in step with F.
  std::vector<std::int32_t> face_of_triangle;
  std::vector<BrepFace> brep_faces;
};

/// What the input checks found on a part that is usable but not clean. Counts, not booleans.
struct MeshReport {
  std::size_t degenerate_removed = 0;   ///< zero-area or repeated-vertex triangles dropped
  std::size_t duplicate_faces_removed = 0;
  std::size_t boundary_edges = 0;       ///< edges used by one face only (open mesh)
  std::size_t nonmanifold_edges = 0;    ///< edges used by three or more faces
  std::size_t faces_flipped = 0;        ///< faces re-oriented to agree with their neighbours / face outward
  std::size_t components = 0;           ///< edge-connected face components
  bool closed() const { return boundary_edges == 0 && nonmanifold_edges == 0; }
};

/// A set of named rigid parts in one frame and unit.
struct Assembly {
  std::string source;  ///< the folder or file it was read from
  std::string units = "mm";
  std::vector<Part> parts;
  std::vector<MeshReport> reports;     ///< one per part, same order as parts
  std::vector<std::string> warnings;   ///< human-readable, one line each, naming part and problem
};

/// Axis-aligned bounds of all vertices of all parts.
struct Bounds {
  Eigen::Vector3d lo{0, 0, 0}, hi{0, 0, 0};
  double diagonal() const { return (hi - lo).norm(); }
};
Bounds bounds(const Assembly& a);

/// Signed volume enclosed by a mesh (positive for a closed, outward mesh).
double signed_volume(const Vertices& V, const Faces& F);
/// Total surface area.
double surface_area(const Vertices& V, const Faces& F);

}  // namespace kx
