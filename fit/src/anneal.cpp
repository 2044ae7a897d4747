#include "anneal.h"

#include "costs.h"
#include "robust.h"

#include <ceres/solver.h>

#include <algorithm>
#include <cmath>

namespace kx::fit::detail {

namespace {
/// A round that shrinks the scale by less than this ends the schedule.
constexpr double kShrink = 0.7;
}  // namespace

AnnealResult anneal(ceres::Problem& problem, double& scale,
                    const std::function<void(std::vector<double>&)>& residuals, const std::vector<double>& w,
                    const AnnealOptions& opt) {
  AnnealResult out;
  std::vector<double> e;
  auto next_scale = [&] {
    residuals(e);
    const double a = std::max(3.0 * robust_sigma(e, w), opt.floor);
    return opt.fixed_scale > 0 ? std::max(a, opt.fixed_scale) : a;
  };

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // 5 or 3 unknowns: J^T J is tiny
  so.max_num_iterations = opt.max_iterations;
  // Relative tolerances: cost change 1e-10, step 1e-10 of the parameters (1e-8 mm for an axis 100 mm from
  // the origin), far below the accuracy asked of the fit.
  so.function_tolerance = 1e-10;
  so.gradient_tolerance = 1e-16;
  so.parameter_tolerance = 1e-10;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;

  double s = next_scale();
  for (int round = 0; round < opt.max_rounds; ++round) {
    if (!(s > 0) || !std::isfinite(s)) {
      out.reason = "degenerate: no residual scale";
      return out;
    }
    scale = s;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    out.iterations += std::max(0, static_cast<int>(summary.iterations.size()) - 1);
    out.scale = s;
    if (summary.termination_type == ceres::FAILURE || summary.termination_type == ceres::USER_FAILURE) {
      out.reason = "Ceres failed: " + summary.message;
      return out;
    }
    const double next = next_scale();
    const bool done = opt.fixed_scale > 0 ? s == opt.fixed_scale : next >= kShrink * s;
    if (done || round + 1 == opt.max_rounds) {
      if (summary.termination_type == ceres::NO_CONVERGENCE) {
        out.reason = "no convergence in " + std::to_string(opt.max_iterations) + " iterations";
        return out;
      }
      break;
    }
    s = (opt.fixed_scale > 0 && next >= kShrink * s) ? opt.fixed_scale : next;
  }
  out.ok = true;
  return out;
}

double robust_residual_variance(const std::vector<double>& e, const std::vector<double>& w, double scale,
                                int parameters) {
  const double n = static_cast<double>(e.size());
  const double dof = n - parameters;
  if (!(dof > 0)) return 0.0;
  const bool plain = !(scale > 0) || !std::isfinite(scale);
  double s_psi2 = 0, s_v = 0, s_dpsi = 0, s_ve2 = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    double r, dr;
    robustify(e[i], w[i], scale, r, dr);
    const double x = plain ? 0.0 : e[i] * e[i] / (scale * scale);
    const double psi = e[i] / (1.0 + x);                 // rho'(e^2) e
    const double dpsi = (1.0 - x) / ((1.0 + x) * (1.0 + x));  // d psi / d e
    const double v = dr * dr / w[i];                     // the row weight in J^T J, per unit sample weight
    s_psi2 += w[i] * w[i] * psi * psi;
    s_v += w[i] * v;
    s_dpsi += w[i] * dpsi;
    s_ve2 += w[i] * v * e[i] * e[i];
  }
  if (!(s_dpsi > 0)) return s_ve2 / dof;  // no inliers to speak of: the plain estimate
  return (s_psi2 / dof) * (s_v / n) / ((s_dpsi / n) * (s_dpsi / n));
}

}  // namespace kx::fit::detail
