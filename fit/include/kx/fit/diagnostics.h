// Self-checks of the fitting code's derivatives, for tests: Ceres stays inside fit/src.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace kx::fit {

/// Outcome of ceres::GradientChecker on a cost function: analytic Jacobians (in the tangent space of the
/// parameter manifolds) against Ridders' numeric differentiation.
struct GradientReport {
  bool ok = false;                  ///< every Jacobian entry within relative_precision
  double max_relative_error = 0;
  std::string message;              ///< Ceres' report when !ok
};

/// The cylinder cost fit_cylinder minimises, over `points` (weight 1 each): the distance of each point to
/// the line (origin, direction) minus radius, through the Cauchy loss of scale loss_scale (0: plain least
/// squares); the line on a ceres::LineManifold<3>. direction need not be unit (it is normalised first).
GradientReport check_cylinder_gradient(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& origin,
                                       const Eigen::Vector3d& direction, double radius, double loss_scale = 0,
                                       double relative_precision = 1e-7);

/// The circle cost fit_circle minimises: distance of each plane point to centre minus radius, through the
/// Cauchy loss of scale loss_scale (0: plain); parameters Euclidean.
GradientReport check_circle_gradient(const std::vector<Eigen::Vector2d>& points, const Eigen::Vector2d& centre,
                                     double radius, double loss_scale = 0, double relative_precision = 1e-7);

}  // namespace kx::fit
