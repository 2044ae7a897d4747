// Small numerical helpers shared by the fits (no Ceres here).
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace kx::fit::detail {

/// Median of values under weights (the smallest value holding half the total weight); 0 when empty.
double weighted_median(const std::vector<double>& values, const std::vector<double>& weights);

/// 1.4826 x the weighted median of |e|: the standard deviation for Gaussian residuals about 0.
double robust_sigma(const std::vector<double>& e, const std::vector<double>& w);

/// Angular coverage, degrees, of directions given as angles (radians, any range): 360 minus the largest gap
/// between neighbours plus the median gap, clamped to [0, 360]. Angles closer than 1e-9 rad count once, so
/// the repeated normal of a facet's samples is one direction. 0 for fewer than 2 distinct angles.
double arc_coverage_deg(std::vector<double> angles);

/// Two unit vectors completing unit a to a right-handed orthonormal frame (u, v, a).
void orthonormal_basis(const Eigen::Vector3d& a, Eigen::Vector3d& u, Eigen::Vector3d& v);

/// Sign-normalised unit vector: its component of largest magnitude made positive.
Eigen::Vector3d canonical_sign(const Eigen::Vector3d& d);

/// A circle in a plane.
struct Circle2 {
  bool ok = false;
  std::string reason;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0;
};

/// Algebraic (Kasa) fit: least squares of sqrt(w) (x^2 + y^2 + D x + E y + F) over the points, solved in
/// coordinates centred and scaled on the weighted centroid for conditioning.
Circle2 kasa_circle(const std::vector<Eigen::Vector2d>& q, const std::vector<double>& w);

/// Circle through three points; ok = false when they are (nearly) collinear.
Circle2 circle_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c);

/// Geometric least squares (Gauss-Newton, weighted, no robust loss) from a start, at most `iterations`.
Circle2 geometric_circle(const std::vector<Eigen::Vector2d>& q, const std::vector<double>& w, Circle2 start,
                         int iterations = 20);

}  // namespace kx::fit::detail
