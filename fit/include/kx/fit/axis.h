// The axis of a contact: classifying a patch of a mesh by its normals and fitting the primitive.
//
// Everything is in the model's frame and unit (the assembly's, usually mm); angles in the results are
// degrees. Bad input (arrays of different lengths, an index out of range, a zero guess) throws
// kx::UsageError; a fit that cannot be made (too few points, degenerate, no convergence) comes back with
// ok = false and a reason.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace kx::fit {

/// Oriented samples of a contact: positions, unit outward normals (of the part they were taken from),
/// weights (area, model units squared). p, n and w have one entry per sample.
struct OrientedPoints {
  std::vector<Eigen::Vector3d> p, n;
  std::vector<double> w;
  /// Optional, empty or one entry per sample: 1 where the position lies exactly on the CAD surface (a mesh
  /// vertex), 0 where it is an interior point of a facet (a centroid, which sags inside a convex surface by
  /// the chord's sagitta). Empty means every position is on the surface. fit_cylinder fits the on-surface
  /// positions when there are enough of them.
  std::vector<std::uint8_t> on_surface;
  /// True where the normals are measurements of the surface to fit together with the positions (a point
  /// cloud's, from its file or estimated); false where they are a tessellation's facet normals.
  bool fit_normals = false;
  std::size_t size() const { return p.size(); }
};

/// Builds samples from triangles `tris` (row indices into F) of mesh (V, F): per triangle, its centroid
/// (unit normal, weight = area, on_surface 0) followed by its three corners (normal of the triangle,
/// weight area/3 each, on_surface 1). The corners lie exactly on the CAD surface, the centroids sag by the
/// chord's sagitta. Normals follow the winding (counter-clockwise seen from outside = outward). Triangles
/// whose normal is undefined (|cross| <= 1e-12 of the longest edge squared) are skipped. Throws
/// kx::UsageError for an index out of range.
OrientedPoints samples_from_triangles(const Vertices& V, const Faces& F, const std::vector<std::int32_t>& tris);
/// The same into `out`, whose arrays are cleared first and keep their capacity (a buffer reused block
/// after block).
void samples_from_triangles(const Vertices& V, const Faces& F, const std::vector<std::int32_t>& tris, OrientedPoints& out);

/// Appends src to dst, every array, keeping on_surface consistent: when either side has flags the result
/// has them, a side without flags counting as all on the surface. Concatenating p, n and w by hand drops
/// the flags, and fit_cylinder then fits the sagging centroids too.
void append(OrientedPoints& dst, const OrientedPoints& src);

enum class SurfaceKind { Plane, Cylinder, Sphere, Mixed };
/// "plane", "cylinder", "sphere", "mixed".
std::string to_string(SurfaceKind);

/// Thresholds of the Gauss-map classification, on the eigenvalues l0 <= l1 <= l2 of M (which sum to 1).
struct GaussMapOptions {
  /// Plane: l2 >= 1 - plane_spread (1 - l2 is the mean squared sine of the normals' angle to the mean
  /// axis; 0.02 is about 8 degrees rms), and the normals agree in sign (|mean normal|^2 >= 1 - 2
  /// plane_spread), so two opposite faces are not one plane. A circular arc of up to about 28 degrees
  /// reads as a plane.
  double plane_spread = 0.02;
  /// Cylinder: l0 <= circle_flatness (normals within about 6 degrees rms of a great circle) and not a plane,
  /// with l1 >= plane_spread (they spread along the circle, not only on a line: that is two opposite planes).
  /// A cone of half-angle below about 5 degrees reads as a cylinder.
  double circle_flatness = 0.01;
  /// Sphere: l0 >= sphere_spread (a spherical cap of half-angle 25 degrees has l0 = 0.045, 30 degrees 0.064,
  /// a hemisphere 1/3) and the positions confirm it: see sphere_tolerance.
  double sphere_spread = 0.05;
  /// The point nearest every normal line (the centre for a sphere) is found by least squares; a sphere needs
  /// the rms of (|p - centre| - radius) to be at most sphere_tolerance * radius. A cylinder with an end face,
  /// a cone, a box corner or a torus spreads its normals as widely but fails this.
  double sphere_tolerance = 0.02;
  /// The normals' own noise: the variance (radians squared, along each tangent direction) of a normal
  /// about the surface's. It widens the plane and cylinder tests by what that noise alone spreads: 2 x
  /// normal_noise off the mean axis for a plane, normal_noise off the great circle for a cylinder.
  /// 0 for a mesh's facet normals.
  double normal_noise = 0;
};

/// The Gauss map of the normals (area-weighted): M = sum w n n^T / sum w.
struct GaussMap {
  SurfaceKind kind = SurfaceKind::Mixed;
  /// Cylinder: the axis direction e0 (the normal of the best great-circle plane of the normals);
  /// Plane: the unit mean normal; Sphere and Mixed: zero. A cylinder axis has its largest component positive.
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  Eigen::Vector3d eigenvalues = Eigen::Vector3d::Zero();  ///< l0 <= l1 <= l2, summing to 1
  Eigen::Matrix3d eigenvectors = Eigen::Matrix3d::Zero();  ///< columns e0, e1, e2
  double mean_normal_length = 0;  ///< |sum w n / sum w|: 1 for one plane, 0 for two opposite ones
  /// Cylinder: angular coverage of the normals around the axis, degrees, 0..360: 360 minus the largest gap
  /// between neighbouring normal directions plus one median gap, so the N facets of a full polygon read 360
  /// and the facets of a polygon's 120-degree arc read 120. 0 otherwise.
  double arc_deg = 0;
  /// Sphere candidates (l0 >= sphere_spread): the point nearest all normal lines, the mean distance of the
  /// positions from it, and the rms of their distances about it relative to radius. Zero otherwise.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0;
  double radial_spread = 0;
};
/// Classifies the samples. No samples or zero total weight reads Mixed with zero eigenvalues.
GaussMap gauss_map(const OrientedPoints& s, const GaussMapOptions& opt = {});

struct CylinderFit {
  bool ok = false;
  std::string reason;  ///< why not, when !ok (too few points, no convergence, degenerate)
  /// direction unit, pointing the way of axis_guess; point = the point of the axis nearest the fitted
  /// samples' weighted centroid.
  Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::Zero();
  double radius = 0;
  double rms = 0;  ///< area-weighted rms of (distance to axis - radius) over the inlier samples, model units
  /// 1-sigma of the direction, degrees: the root of the largest eigenvalue of the direction's covariance
  /// from ceres::Covariance (the 2x2 tangent block mapped onto the unit sphere), scaled by the residual
  /// variance with the M-estimator's sandwich correction. Infinite when the covariance could not be computed.
  double direction_sigma_deg = 0;
  int iterations = 0;   ///< Levenberg-Marquardt iterations, all rounds together
  int samples = 0;      ///< samples fitted (the on-surface ones when there are enough)
  int points = 0;       ///< distinct positions among them: exact repeats are merged, their weights summed
  int inliers = 0;      ///< fitted samples with |residual| <= loss_scale
  double loss_scale = 0;  ///< Cauchy scale of the last round, model units
  /// The measured normals were fitted too (OrientedPoints::fit_normals), and kept: the direction moved by
  /// no more than 3 sigma of the position-only fit's.
  bool normals_used = false;
};

struct CylinderOptions {
  /// Cauchy scale, model units; 0 = automatic from the data: 3 x the robust residual spread
  /// (1.4826 x the weighted median |residual|), at least 1e-6 of the radius, shrunk over a few rounds as the
  /// fit improves. A fixed scale is approached the same way, from above.
  double loss_scale = 0;
  /// Minimum on-surface samples for fitting those alone (else every position is fitted).
  int min_on_surface = 12;
  /// A radius above this multiple of the samples' extent (bounding-box diagonal) is reported as degenerate:
  /// the samples are nearly flat.
  double max_radius_factor = 100;
  int max_iterations = 50;  ///< per Ceres solve
};

/// Least-squares cylinder over the samples' positions (and, where s.fit_normals, then over positions and
/// normals together, each residual weighed by its own robust spread about the position-only fit; kept when
/// the direction stays within 3 sigma of the position-only one), started from axis_guess (any
/// length but zero): the start point and radius come from a circle fitted to the positions projected on
/// the plane normal to axis_guess (algebraic / Kasa, then geometric); then Ceres (Levenberg-Marquardt,
/// DENSE_NORMAL_CHOLESKY, analytic Jacobian) with the axis on a ceres::LineManifold<3> (origin + unit
/// direction), radius free, minimising sum w rho(e^2) with rho the Cauchy loss (as ceres::CauchyLoss),
/// applied per sample inside one batched cost function; ceres::Covariance for the sigma. Converges from a
/// guess within about 15 degrees of the axis (a short cylinder's projection smears beyond that).
CylinderFit fit_cylinder(const OrientedPoints& s, const Eigen::Vector3d& axis_guess,
                         const CylinderOptions& opt = {});

/// Circle in 3-D: a robust fit of points lying (roughly) in a plane with normal `normal`.
struct CircleFit {
  bool ok = false;
  std::string reason;
  /// centre: in the plane of the inliers (their mean offset along normal); normal: the given one, unit.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero();
  double radius = 0;
  double rms = 0;      ///< rms of (in-plane distance to centre - radius) over the inliers, model units
  double arc_deg = 0;  ///< angular coverage of the inliers, as GaussMap::arc_deg (360 - largest gap + median gap)
  int inliers = 0;     ///< points with |residual| <= loss_scale
  double loss_scale = 0;  ///< Cauchy scale of the last round, model units
  int iterations = 0;
};
/// Robust to outliers (holes, slots, a ring's bolt holes when fitting its outer rim): the start is the
/// better (by median |residual|) of an algebraic (Kasa) fit and a least-median-of-squares search over
/// 300 point triples (fixed seed), so up to about half the points may be outliers; then a geometric fit
/// under a Cauchy loss whose scale shrinks as for fit_cylinder. Needs 4 points or more.
CircleFit fit_circle(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& normal);

/// Circles among points lying (roughly) in a plane with normal `normal`, found by consensus, so that one
/// loop may hold several (a rim with a slot's edges and a hook beside it) and a circle may hold well under
/// half the points: repeatedly the circle through three of the remaining points that the most of them lie
/// within `threshold` of (2000 triples, fixed seed), refined by fit_circle on those points, which are then
/// set aside; up to max_circles circles of at least min_points points each. CircleFit::inliers is the
/// refined circle's support (points within threshold). Throws UsageError for a zero normal or a threshold
/// that is not positive.
std::vector<CircleFit> find_circles(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& normal, double threshold,
                                    std::size_t min_points = 12, int max_circles = 3);

struct SlideOptions {
  double cluster_deg = 10;          ///< a normal joins a plane cluster within this angle of its mean
  double min_plane_fraction = 0.01; ///< clusters holding less of the total weight are ignored
  double min_angle_deg = 5;         ///< two cluster normals (as lines) must be at least this far apart
  double max_spread_deg = 2;        ///< and no cluster normal further than this from orthogonal to the result
};
/// Sliding direction from several plane normals (rails, channels).
struct SlideDirection {
  bool ok = false;
  std::string reason;
  /// Unit, orthogonal to all cluster normals: the smallest eigenvector of sum W n n^T over the plane
  /// clusters (n their unit mean normal, W their weight). Largest component positive.
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  /// Degrees: the largest angle of a cluster normal from the plane orthogonal to direction (0 when every
  /// plane contains the direction exactly).
  double spread_deg = 0;
  int planes = 0;  ///< clusters used
};
/// ok = false when the normals do not span two independent directions (one plane, or parallel ones) or
/// span three (no common direction within max_spread_deg).
SlideDirection slide_direction(const OrientedPoints& s, const SlideOptions& opt = {});

}  // namespace kx::fit
