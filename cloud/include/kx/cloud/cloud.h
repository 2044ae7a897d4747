// Point-cloud assemblies: reading per-part clouds (PCD, PLY), normals, and clouds sampled from meshes.
//
// No PCL type crosses this boundary: a cloud part is a position array and a normal array.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace kx::cloud {

/// One rigid part given as points in the assembly's common frame and unit.
struct CloudPart {
  std::string name;     ///< unique in the assembly, the file stem (or the mesh part's name when sampled)
  std::string source;   ///< the file it came from (or the mesh part's source when sampled)
  Vertices P;           ///< #points by 3 positions
  Vertices N;           ///< #points by 3 unit outward normals (always filled after reading: from the file or estimated)
  /// True when N was read from the file (normal_x, normal_y, normal_z), taken as given; false when
  /// estimated, and for sampled parts, whose N is the mesh's own triangle normal.
  bool normals_from_file = false;
};

/// A set of named rigid point-cloud parts in one frame and unit.
struct CloudAssembly {
  std::string source;                  ///< the folder or file it was read from (or the mesh assembly's source)
  std::string units = "mm";
  std::vector<CloudPart> parts;
  std::vector<std::string> warnings;   ///< one line each, naming part and problem
};

/// Fewest points a cloud part may have: fewer cannot give a normal or a surface.
inline constexpr long kMinCloudPoints = 10;

/// True for a .pcd file (any case), a .ply file whose header declares vertices and no faces, or a folder
/// holding at least one of these. Never blocks: only regular files are opened, and only their header.
bool is_cloud_input(const std::string& path);

/// Reads a folder of per-part clouds (PCD ascii, binary or binary_compressed, and PLY without faces;
/// one part per file, named after its stem, all in one frame), or a single such file (a one-part
/// assembly). Every file is checked before PCL reads it: the header's keywords and counts, the body
/// against them (ascii values, binary sizes), x y z present as float or double. Normals come from the
/// file when it has normal_x/normal_y/normal_z (PLY: nx/ny/nz) and all are usable (finite, non-zero;
/// normalised here), else they are estimated (estimate_normals, with a warning when the file's were
/// unusable). Throws InputError naming the file and the problem: missing, not a regular file, empty,
/// truncated, header broken, count mismatch, NaN/Inf, |coord| > 1e9, fewer than kMinCloudPoints
/// points, duplicate names, a folder with no clouds, mesh files mixed with clouds in one folder.
CloudAssembly read_cloud_assembly(const std::string& path);

/// Estimates part.N from part.P: the k nearest neighbours of each point (itself included; an exact
/// FLANN k-d tree search), the normal of their least-squares plane (pcl::computePointNormal, the fit of
/// PCL's NormalEstimation), then oriented outward: a consistent orientation is propagated over the
/// symmetric k-NN graph along its minimum spanning tree with weights 1 - |ni.nj| plus how far the step
/// leaves the tangent planes (Hoppe et al. 1992; a step between two sheets, along both normals, flips the
/// sign), and each connected component's sign is fixed so that its points farthest from the component's
/// centroid (the farthest 1 %, at least one) point away from that centroid on balance. Then a voxel grid
/// of the part's points says for each point which side of it is open to the outside, where one side is;
/// the signs are the least-cost choice over the tree between those votes and the tree's edges (dynamic
/// programming), so that a body the tree entered through a hidden face turns over. Points whose
/// neighbourhood gives no normal take their tree parent's. Sets normals_from_file = false.
/// Throws UsageError for k < 3 and InputError for a part with fewer than kMinCloudPoints points.
void estimate_normals(CloudPart& part, int k = 16);

/// Most scanner views `sample` takes.
inline constexpr int kMaxViews = 1000;

struct SampleOptions {
  long points = 50000;     ///< per part, >= 1 and <= 1e9
  double noise = 0;        ///< sigma of the Gaussian displacement per coordinate, model units, >= 0
  std::uint64_t seed = 1;  ///< the same seed gives the same cloud on every platform
  bool normals = false;    ///< for the writer: whether the normals are meant to be written (N is always filled)
  /// 0: every surface sampled area-uniformly. N > 0: a virtual scanner at N positions around the assembly
  /// (directions uniform on the sphere from the bounding box's centre, at 1.5 of its diagonal from it)
  /// sees the surface: a point is drawn from a view with the density a scanner's uniform rays give
  /// (area times the cosine of the incidence over the squared distance, so nearer and square-on faces get
  /// denser), and kept only when no triangle of any part lies between the scanner and it.
  int views = 0;
  /// Fraction (0 to 1) of each part's points replaced by outliers: a point of the surface moved by a
  /// random vector in a ball of 1 % of the part's bounding-box diagonal, with a random unit normal.
  double outliers = 0;
};



/// Area-uniform random sampling of every part's triangles (`points` per part), positions displaced by
/// isotropic Gaussian noise of sigma `noise` per coordinate (model units), reproducible by seed
/// (std::mt19937_64 with its own uniform and Box-Muller transforms, the same on every standard library;
/// part i draws from its own stream, seeded from `seed` and i). N = the sampled triangle's unit normal
/// (outward by the mesh's winding). Throws UsageError for invalid options and InputError for a part
/// without any triangle area.
/// With views > 0 a part gets the points it shows to the scanners: drawing stops at `points` kept or
/// at 20 draws a point asked for; a part with fewer than kMinCloudPoints seen is left out of the result;
/// both say so in the result's warnings. Outliers come from a stream of their own, so the surface points
/// of a seed are the same with and without them.
CloudAssembly sample(const Assembly& a, const SampleOptions& opt);

/// Writes one binary PCD (float32 fields x y z, plus normal_x normal_y normal_z when with_normals),
/// atomically (temporary name + rename; nothing left behind on failure). Throws InputError on I/O
/// failure, UsageError when with_normals and N does not match P.
void write_pcd(const std::string& path, const CloudPart& part, bool with_normals);

/// Writes every part as DIR/<sanitised name>.pcd (creating DIR): names pass kx::safe_file_name and a
/// name used twice (case-insensitively) gets _2, _3, so nothing is written outside DIR. All files are
/// written to temporary names first and renamed at the end; on failure none is left behind.
/// Returns the paths written, in part order.
std::vector<std::string> write_cloud_assembly(const CloudAssembly& c, const std::string& dir, bool with_normals);

/// Median distance of each point to its nearest neighbour in its own part, over all parts (0 when no
/// part has two points).
double point_spacing(const CloudAssembly& c);

}  // namespace kx::cloud
