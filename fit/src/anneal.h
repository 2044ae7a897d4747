// A least-squares problem under a Cauchy loss whose scale shrinks round by round (graduated
// non-convexity): the first round, with a scale from the start's residuals, behaves like plain least
// squares and pulls the estimate in; later rounds, with a scale from the current residuals, set aside the
// outliers that the first one still averaged in.
#pragma once

#include <ceres/problem.h>

#include <functional>
#include <string>
#include <vector>

namespace kx::fit::detail {

struct AnnealOptions {
  double fixed_scale = 0;  ///< > 0: approach this scale from above and end on it; 0: automatic
  double floor = 0;        ///< automatic scales never go below this (model units)
  int max_iterations = 50; ///< per Ceres solve
  int max_rounds = 8;
};

struct AnnealResult {
  bool ok = false;
  std::string reason;
  double scale = 0;     ///< the scale of the last round
  int iterations = 0;   ///< all rounds together
};

/// `scale` is the Cauchy scale the problem's cost function reads; residuals(e) fills the current plain
/// residuals, w their weights (for the robust spread: 3 x 1.4826 x the weighted median |e|).
AnnealResult anneal(ceres::Problem& problem, double& scale,
                    const std::function<void(std::vector<double>&)>& residuals, const std::vector<double>& w,
                    const AnnealOptions& opt);

/// The factor s^2 such that s^2 (J^T J)^-1, J the Jacobian of the robustified residuals (what
/// ceres::Covariance inverts), is the M-estimator's covariance (the sandwich H^-1 B H^-1 with H, B taken
/// as multiples of J^T J): s^2 = [sum w^2 psi^2 / (n - p)] [sum w v / n] / [sum w psi' / n]^2, with
/// psi = rho'(e^2) e, v = (dr/de)^2 / w. Samples are taken as equally noisy whatever their weight (area).
/// For plain least squares and unit weights it is the usual sum e^2 / (n - p).
double robust_residual_variance(const std::vector<double>& e, const std::vector<double>& w, double scale,
                                int parameters);

}  // namespace kx::fit::detail
