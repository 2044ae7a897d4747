#include "kx/fit/diagnostics.h"

#include "costs.h"

#include <ceres/gradient_checker.h>
#include <ceres/line_manifold.h>

namespace kx::fit {

namespace {

GradientReport probe(const ceres::CostFunction& f, const std::vector<const ceres::Manifold*>* manifolds,
                     const double* const* params, double relative_precision) {
  // Ridders' method from a relative step of 1e-4: Ceres' default first step (1e-2 of each parameter) is
  // coarse for an origin 10 units from a point 2 units off the axis, where the distance bends within it.
  ceres::NumericDiffOptions nd;
  nd.ridders_relative_initial_step_size = 1e-4;
  const ceres::GradientChecker checker(&f, manifolds, nd);
  ceres::GradientChecker::ProbeResults results;
  GradientReport r;
  r.ok = checker.Probe(params, relative_precision, &results);
  r.max_relative_error = results.maximum_relative_error;
  if (!r.ok) r.message = results.error_log;
  return r;
}

}  // namespace

GradientReport check_cylinder_gradient(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& origin,
                                       const Eigen::Vector3d& direction, double radius, double loss_scale,
                                       double relative_precision) {
  double line[6];
  Eigen::Map<Eigen::Vector3d>{line} = origin;
  Eigen::Map<Eigen::Vector3d>{line + 3} = direction.normalized();
  const double* params[2] = {line, &radius};
  const std::vector<double> w(points.size(), 1.0);
  const detail::CylinderCost f(points, w, loss_scale);
  const ceres::LineManifold<3> manifold;
  const std::vector<const ceres::Manifold*> manifolds = {&manifold, nullptr};
  return probe(f, &manifolds, params, relative_precision);
}

GradientReport check_circle_gradient(const std::vector<Eigen::Vector2d>& points, const Eigen::Vector2d& centre,
                                     double radius, double loss_scale, double relative_precision) {
  const double c[2] = {centre.x(), centre.y()};
  const double* params[2] = {c, &radius};
  const std::vector<double> w(points.size(), 1.0);
  const detail::CircleCost f(points, w, loss_scale);
  return probe(f, nullptr, params, relative_precision);
}

}  // namespace kx::fit
