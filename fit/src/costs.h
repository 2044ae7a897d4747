// Analytic, robustified residuals of the cylinder and circle fits: one cost function for all samples.
//
// Each sample's geometric residual e (model units) passes through the Cauchy loss
// rho(s) = a^2 log(1 + s / a^2), s = e^2 (the loss of ceres::CauchyLoss), as the residual
// r = sign(e) sqrt(w rho(e^2)), so that 1/2 sum r^2 = 1/2 sum w rho(e^2) is exactly the robust cost.
// One residual block for all samples rather than one block per sample with a ceres::LossFunction: the
// same minimiser, without the few hundred ns of Ceres bookkeeping per block and evaluation.
#pragma once

#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <vector>

namespace kx::fit::detail {

/// r = sign(e) sqrt(w rho(e^2)) under a Cauchy of scale a, and dr/de = sqrt(w) rho'(s) / sqrt(rho(s) / s)
/// (positive, -> sqrt(w) as e -> 0). a <= 0 or infinite: plain least squares, r = sqrt(w) e.
inline void robustify(double e, double w, double a, double& r, double& dr_de) {
  const double sw = std::sqrt(w);
  if (!(a > 0) || !std::isfinite(a)) {
    r = sw * e;
    dr_de = sw;
    return;
  }
  const double x = e * e / (a * a);
  const double ratio = x > 0 ? std::log1p(x) / x : 1.0;  // rho(s) / s, accurate for small x
  const double rho1 = 1.0 / (1.0 + x);                    // rho'(s)
  r = sw * std::sqrt(ratio) * e;
  dr_de = sw * rho1 / std::sqrt(ratio);
}

/// Cylinder residuals over points p (weights w): e_i = |(p_i - o) x d| / |d| - r, the distance from the line
/// (o, d) less the radius. Parameters: line = (o, d) as 6 doubles (ceres::LineManifold<3>), radius as 1.
/// The direction is normalised inside, so e does not change along d's length and the ambient Jacobian is
/// exact whatever a numeric differentiation probes. *scale is read at every evaluation (the Cauchy scale,
/// changed between rounds).
class CylinderCost final : public ceres::CostFunction {
 public:
  CylinderCost(const std::vector<Eigen::Vector3d>& p, const std::vector<double>& w, const double& scale)
      : p_(p), w_(w), scale_(scale) {
    set_num_residuals(static_cast<int>(p.size()));
    mutable_parameter_block_sizes()->push_back(6);
    mutable_parameter_block_sizes()->push_back(1);
  }

  /// The plain residual of one point and its gradient in (o, d) (6) and radius.
  static double distance_residual(const Eigen::Vector3d& p, const double* line, double radius,
                                  double* grad_line) {
    const Eigen::Map<const Eigen::Vector3d> o(line), d(line + 3);
    const double len = d.norm();
    const Eigen::Vector3d dn = d / len;
    const Eigen::Vector3d u = p - o;
    const double t = u.dot(dn);
    const Eigen::Vector3d q = u - t * dn;  // the part of u normal to the axis
    const double rho = q.norm();
    if (grad_line) {
      Eigen::Map<Eigen::Matrix<double, 6, 1>> g(grad_line);
      if (rho > 1e-300) {
        // d rho / d o = -q / rho;  d rho / d d = -(t / (rho |d|)) q  (q is normal to d).
        g.head<3>() = -q / rho;
        g.tail<3>() = -(t / (rho * len)) * q;
      } else {
        g.setZero();  // a point on the axis: the distance has no gradient there
      }
    }
    return rho - radius;
  }

  /// Adds J^T J of these residuals at (line, radius) to A, in the ambient parameters (line 0..5, radius
  /// 6), one point at a time: the Jacobian itself is never held.
  void accumulate_normal(const double* line, double radius, Eigen::Matrix<double, 7, 7>& A) const {
    double g[6];
    Eigen::Matrix<double, 7, 1> row;
    for (std::size_t i = 0; i < p_.size(); ++i) {
      const double e = distance_residual(p_[i], line, radius, g);
      double r, dr;
      robustify(e, w_[i], scale_, r, dr);
      for (int k = 0; k < 6; ++k) row[k] = dr * g[k];
      row[6] = -dr;
      A.selfadjointView<Eigen::Lower>().rankUpdate(row);
    }
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const double a = scale_;
    double g[6];
    const bool want_line = jacobians && jacobians[0];
    const bool want_radius = jacobians && jacobians[1];
    for (std::size_t i = 0; i < p_.size(); ++i) {
      const double e = distance_residual(p_[i], x[0], x[1][0], want_line ? g : nullptr);
      double dr;
      robustify(e, w_[i], a, residuals[i], dr);
      if (want_line)
        for (int k = 0; k < 6; ++k) jacobians[0][6 * i + k] = dr * g[k];
      if (want_radius) jacobians[1][i] = -dr;
    }
    return true;
  }

 private:
  const std::vector<Eigen::Vector3d>& p_;
  const std::vector<double>& w_;
  const double& scale_;
};

/// Normal residuals of a cylinder: e_i = L (n_i . d) / |d|, the axial component of each measured unit normal
/// (zero on a true cylinder), in length units through L (position noise over normal noise, so that both
/// kinds of residual weigh by their noise). Parameters: line = (o, d) as 6 doubles; only d enters.
class NormalAxisCost final : public ceres::CostFunction {
 public:
  NormalAxisCost(const std::vector<Eigen::Vector3d>& n, const std::vector<double>& w, double length, const double& scale)
      : n_(n), w_(w), length_(length), scale_(scale) {
    set_num_residuals(static_cast<int>(n.size()));
    mutable_parameter_block_sizes()->push_back(6);
  }

  /// Adds J^T J of these residuals at `line` to A, as CylinderCost::accumulate_normal does (the radius,
  /// entry 6, does not enter).
  void accumulate_normal(const double* line, Eigen::Matrix<double, 7, 7>& A) const {
    const Eigen::Map<const Eigen::Vector3d> d(line + 3);
    const double len = d.norm();
    const Eigen::Vector3d dn = d / len;
    Eigen::Matrix<double, 7, 1> row = Eigen::Matrix<double, 7, 1>::Zero();
    for (std::size_t i = 0; i < n_.size(); ++i) {
      const double c = n_[i].dot(dn);
      double r, dr;
      robustify(length_ * c, w_[i], scale_, r, dr);
      row.segment<3>(3) = dr * (length_ / len) * (n_[i] - c * dn);
      A.selfadjointView<Eigen::Lower>().rankUpdate(row);
    }
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const Eigen::Map<const Eigen::Vector3d> d(x[0] + 3);
    const double len = d.norm();
    const Eigen::Vector3d dn = d / len;
    for (std::size_t i = 0; i < n_.size(); ++i) {
      const double c = n_[i].dot(dn);
      double dr;
      robustify(length_ * c, w_[i], scale_, residuals[i], dr);
      if (jacobians && jacobians[0]) {
        // d(n . d/|d|)/dd = (n - (n . dn) dn) / |d|; the origin does not enter.
        const Eigen::Vector3d g = (length_ / len) * (n_[i] - c * dn);
        for (int k = 0; k < 3; ++k) jacobians[0][6 * i + k] = 0;
        for (int k = 0; k < 3; ++k) jacobians[0][6 * i + 3 + k] = dr * g[k];
      }
    }
    return true;
  }

 private:
  const std::vector<Eigen::Vector3d>& n_;
  const std::vector<double>& w_;
  const double length_;
  const double& scale_;
};

/// Circle residuals over plane points q (weights w): e_i = |q_i - c| - r. Parameters: c (2 doubles), r (1).
class CircleCost final : public ceres::CostFunction {
 public:
  CircleCost(const std::vector<Eigen::Vector2d>& q, const std::vector<double>& w, const double& scale)
      : q_(q), w_(w), scale_(scale) {
    set_num_residuals(static_cast<int>(q.size()));
    mutable_parameter_block_sizes()->push_back(2);
    mutable_parameter_block_sizes()->push_back(1);
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const Eigen::Map<const Eigen::Vector2d> c(x[0]);
    const double a = scale_;
    for (std::size_t i = 0; i < q_.size(); ++i) {
      const Eigen::Vector2d u = q_[i] - c;
      const double rho = u.norm();
      double dr;
      robustify(rho - x[1][0], w_[i], a, residuals[i], dr);
      if (jacobians && jacobians[0]) {
        const Eigen::Vector2d g = rho > 1e-300 ? Eigen::Vector2d(-u / rho) : Eigen::Vector2d::Zero();
        jacobians[0][2 * i] = dr * g.x();
        jacobians[0][2 * i + 1] = dr * g.y();
      }
      if (jacobians && jacobians[1]) jacobians[1][i] = -dr;
    }
    return true;
  }

 private:
  const std::vector<Eigen::Vector2d>& q_;
  const std::vector<double>& w_;
  const double& scale_;
};

}  // namespace kx::fit::detail
