// Least-squares cylinder: the axis on ceres::LineManifold<3>, radius free, Cauchy loss per sample.
#include "kx/core/angles.h"
#include "kx/fit/axis.h"

#include "anneal.h"
#include "costs.h"
#include "robust.h"

#include <ceres/covariance.h>
#include <ceres/line_manifold.h>
#include <ceres/problem.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>

namespace kx::fit {

namespace {

/// Unknowns of the fit: 4 for the line, 1 for the radius.
constexpr int kParameters = 5;
/// The least eigenvalue of J^T J, relative to the largest, whose inverse the normal equations give to
/// about five digits (their rounding is some 1e-16 of the largest).
constexpr double kNormalConditionFloor = 1e-10;

}  // namespace

CylinderFit fit_cylinder(const OrientedPoints& s, const Eigen::Vector3d& axis_guess, const CylinderOptions& opt) {
  if (s.w.size() != s.p.size() || (!s.n.empty() && s.n.size() != s.p.size()) ||
      (!s.on_surface.empty() && s.on_surface.size() != s.p.size()))
    throw UsageError("fit_cylinder: OrientedPoints arrays differ in length (p " + std::to_string(s.p.size()) +
                     ", n " + std::to_string(s.n.size()) + ", w " + std::to_string(s.w.size()) + ", on_surface " +
                     std::to_string(s.on_surface.size()) + ")");
  if (!axis_guess.allFinite() || !(axis_guess.norm() > 0))
    throw UsageError("fit_cylinder: the axis guess must be a finite, non-zero vector");

  CylinderFit out;

  // The positions to fit: the on-surface ones when there are enough, else all.
  std::vector<std::size_t> use;
  if (!s.on_surface.empty()) {
    for (std::size_t i = 0; i < s.size(); ++i)
      if (s.on_surface[i] && s.w[i] > 0) use.push_back(i);
    if (static_cast<int>(use.size()) < opt.min_on_surface) use.clear();
  }
  if (use.empty())
    for (std::size_t i = 0; i < s.size(); ++i)
      if (s.w[i] > 0) use.push_back(i);
  const std::size_t n = use.size();
  out.samples = static_cast<int>(n);
  if (n < kParameters + 1) {
    out.reason = "too few points: " + std::to_string(n) + " weighted samples, at least " +
                 std::to_string(kParameters + 1) + " needed";
    return out;
  }

  // Exact repeats (a mesh vertex is a corner of several triangles) become one point with their summed
  // weight: the same cost over fewer residuals. count[k] = samples merged into point k.
  std::sort(use.begin(), use.end(), [&](std::size_t a, std::size_t b) {
    return std::lexicographical_compare(s.p[a].data(), s.p[a].data() + 3, s.p[b].data(), s.p[b].data() + 3);
  });
  std::vector<Eigen::Vector3d> p, nrm;
  std::vector<double> w;
  std::vector<int> count;
  const bool with_normals = s.fit_normals && s.n.size() == s.p.size();
  for (std::size_t i : use) {
    if (!p.empty() && s.p[i] == p.back()) {
      w.back() += s.w[i];
      ++count.back();
    } else {
      p.push_back(s.p[i]);
      if (with_normals) nrm.push_back(s.n[i].normalized());
      w.push_back(s.w[i]);
      count.push_back(1);
    }
  }
  const std::size_t m = p.size();
  out.points = static_cast<int>(m);
  if (m < kParameters + 1) {
    out.reason = "too few points: " + std::to_string(m) + " distinct positions, at least " +
                 std::to_string(kParameters + 1) + " needed";
    return out;
  }
  // Weights normalised to mean 1, so the Cauchy scale reads as a residual in model units for a typical point.
  double W = 0;
  for (double x : w) W += x;
  for (double& x : w) x *= static_cast<double>(m) / W;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d lo = p[0], hi = p[0];
  for (std::size_t k = 0; k < m; ++k) {
    centroid += w[k] * p[k];
    lo = lo.cwiseMin(p[k]);
    hi = hi.cwiseMax(p[k]);
  }
  centroid /= static_cast<double>(m);
  const double extent = (hi - lo).norm();
  if (!(extent > 0)) {
    out.reason = "degenerate: the samples coincide";
    return out;
  }

  // Start: a circle fitted to the positions projected on the plane normal to the guess.
  const Eigen::Vector3d d0 = axis_guess.normalized();
  Eigen::Vector3d u, v;
  detail::orthonormal_basis(d0, u, v);
  std::vector<Eigen::Vector2d> q(m);
  for (std::size_t k = 0; k < m; ++k) q[k] = {(p[k] - centroid).dot(u), (p[k] - centroid).dot(v)};
  const detail::Circle2 start = detail::geometric_circle(q, w, detail::kasa_circle(q, w));
  if (!start.ok) {
    out.reason = "no start circle normal to the guess (" + start.reason + ")";
    return out;
  }

  double line[6];
  Eigen::Map<Eigen::Vector3d> o(line), d(line + 3);
  o = centroid + start.centre.x() * u + start.centre.y() * v;
  d = d0;
  double radius = start.radius;

  double scale = 0;  // the Cauchy scale the cost reads, set by each round
  ceres::Problem problem;  // after p, w, scale: the cost function refers to them
  problem.AddResidualBlock(new detail::CylinderCost(p, w, scale), nullptr, line, &radius);
  problem.SetManifold(line, new ceres::LineManifold<3>());

  std::vector<double> e(m);
  auto residuals = [&](std::vector<double>& r) {
    r.resize(m);
    const Eigen::Vector3d dn = d.normalized();
    for (std::size_t k = 0; k < m; ++k) r[k] = (p[k] - o).cross(dn).norm() - radius;
  };
  detail::AnnealOptions ao;
  ao.fixed_scale = opt.loss_scale;
  ao.floor = 1e-6 * start.radius;
  ao.max_iterations = opt.max_iterations;
  const detail::AnnealResult ar = detail::anneal(problem, scale, residuals, w, ao);
  out.iterations = ar.iterations;
  out.loss_scale = ar.scale;
  if (!ar.ok) {
    out.reason = ar.reason;
    return out;
  }
  if (!std::isfinite(radius) || !(radius > 0) || !o.allFinite() || !d.allFinite()) {
    out.reason = "degenerate: the fit left the finite range";
    return out;
  }
  if (radius > opt.max_radius_factor * extent) {
    out.reason = "degenerate: radius " + std::to_string(radius) + " exceeds " +
                 std::to_string(opt.max_radius_factor) + " times the samples' extent (nearly flat samples)";
    return out;
  }

  Eigen::Vector3d dir = d.normalized();
  if (dir.dot(d0) < 0) dir = -dir;
  out.direction = dir;
  out.point = o + (centroid - o).dot(dir) * dir;
  out.radius = radius;
  residuals(e);
  double sw = 0, se = 0;
  for (std::size_t k = 0; k < m; ++k)
    if (std::abs(e[k]) <= ar.scale) {
      out.inliers += count[k];
      sw += w[k];
      se += w[k] * e[k] * e[k];
    }
  out.rms = sw > 0 ? std::sqrt(se / sw) : 0.0;

  // Direction uncertainty: the ambient covariance of the line block (the tangent covariance mapped through
  // the manifold), its direction part 3x3 of rank 2 in radians squared, times the residual variance.
  // The tangent covariance is the inverse of J^T J, 5x5, summed a point at a time: a tall Jacobian is
  // never formed. Where J^T J is too near singular for its inverse to keep its digits, Ceres' covariance
  // (sparse QR, else dense SVD) decides, as it would for any fit.
  auto direction_sigma_deg = [&](ceres::Problem& pb, const double* ln, double scale_used,
                                 const Eigen::Matrix<double, 7, 7>& A) {
    const double s2 = detail::robust_residual_variance(e, w, scale_used, kParameters);
    auto sigma = [&](const Eigen::Matrix3d& Cd) {
      const double lmax = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(Cd).eigenvalues().maxCoeff();
      return std::sqrt(std::max(lmax, 0.0) * s2) * kDegPerRad;
    };
    double plus[6 * 4];
    ceres::LineManifold<3>().PlusJacobian(ln, plus);
    Eigen::Matrix<double, 7, 5> B = Eigen::Matrix<double, 7, 5>::Zero();
    B.topLeftCorner<6, 4>() = Eigen::Map<const Eigen::Matrix<double, 6, 4, Eigen::RowMajor>>(plus);
    B(6, 4) = 1;
    const Eigen::Matrix<double, 5, 5> H = B.transpose() * A.selfadjointView<Eigen::Lower>() * B;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> eh(H);
    const auto& l = eh.eigenvalues();  // ascending
    if (eh.info() == Eigen::Success && l[0] > kNormalConditionFloor * l[4]) {
      const Eigen::Matrix<double, 5, 5> Ct = eh.eigenvectors() * l.cwiseInverse().asDiagonal() * eh.eigenvectors().transpose();
      const Eigen::Matrix<double, 6, 6> C = B.topLeftCorner<6, 4>() * Ct.topLeftCorner<4, 4>() * B.topLeftCorner<6, 4>().transpose();
      return sigma(C.bottomRightCorner<3, 3>());
    }
    const std::vector<std::pair<const double*, const double*>> blocks = {{ln, ln}};
    for (const ceres::CovarianceAlgorithmType algorithm : {ceres::SPARSE_QR, ceres::DENSE_SVD}) {
      ceres::Covariance::Options co;
      co.algorithm_type = algorithm;
      co.num_threads = 1;
      ceres::Covariance cov(co);
      Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C;
      if (!cov.Compute(blocks, &pb) || !cov.GetCovarianceBlock(ln, ln, C.data())) continue;
      return sigma(C.bottomRightCorner<3, 3>());
    }
    return std::numeric_limits<double>::infinity();
  };
  {
    Eigen::Matrix<double, 7, 7> A = Eigen::Matrix<double, 7, 7>::Zero();
    detail::CylinderCost(p, w, scale).accumulate_normal(line, radius, A);
    out.direction_sigma_deg = direction_sigma_deg(problem, line, ar.scale, A);
  }

  // Measured normals (a point cloud's): fitted too, each kind of residual weighed by its own spread about
  // the position-only fit (the axial component of a normal is zero on the true cylinder). The result is
  // kept only where its direction lies within 3 sigma of the position-only one, so normals that are biased
  // (blended across an edge, oriented wrongly) cannot pull the axis away.
  if (with_normals && std::isfinite(out.direction_sigma_deg)) {
    std::vector<double> c(m);
    for (std::size_t k = 0; k < m; ++k) c[k] = nrm[k].dot(dir);
    const double sp = detail::robust_sigma(e, w), sn = detail::robust_sigma(c, w);
    if (sp > 0 && sn > 0 && std::isfinite(sp / sn)) {
      double line2[6];
      std::copy(line, line + 6, line2);
      double radius2 = radius, scale2 = ar.scale;
      ceres::Problem both;
      both.AddResidualBlock(new detail::CylinderCost(p, w, scale2), nullptr, line2, &radius2);
      both.AddResidualBlock(new detail::NormalAxisCost(nrm, w, sp / sn, scale2), nullptr, line2);
      both.SetManifold(line2, new ceres::LineManifold<3>());
      const Eigen::Map<Eigen::Vector3d> o2(line2), d2(line2 + 3);
      auto residuals2 = [&](std::vector<double>& r) {
        r.resize(m);
        const Eigen::Vector3d dn = d2.normalized();
        for (std::size_t k = 0; k < m; ++k) r[k] = (p[k] - o2).cross(dn).norm() - radius2;
      };
      detail::AnnealOptions ao2 = ao;
      ao2.fixed_scale = ar.scale;  // the position fit's last scale: the outliers it set aside stay aside
      const detail::AnnealResult br = detail::anneal(both, scale2, residuals2, w, ao2);
      Eigen::Vector3d dir2 = d2.normalized();
      if (dir2.dot(d0) < 0) dir2 = -dir2;
      const double moved = std::acos(std::min(1.0, std::abs(dir2.dot(dir)))) * kDegPerRad;
      if (br.ok && std::isfinite(radius2) && radius2 > 0 && o2.allFinite() && d2.allFinite() && moved <= 3 * out.direction_sigma_deg) {
        out.iterations += br.iterations;
        out.direction = dir2;
        out.point = o2 + (centroid - o2).dot(dir2) * dir2;
        out.radius = radius2;
        out.normals_used = true;
        residuals2(e);
        out.inliers = 0;
        double sw2 = 0, se2 = 0;
        for (std::size_t k = 0; k < m; ++k)
          if (std::abs(e[k]) <= br.scale) {
            out.inliers += count[k];
            sw2 += w[k];
            se2 += w[k] * e[k] * e[k];
          }
        out.rms = sw2 > 0 ? std::sqrt(se2 / sw2) : 0.0;
        Eigen::Matrix<double, 7, 7> A = Eigen::Matrix<double, 7, 7>::Zero();
        detail::CylinderCost(p, w, scale2).accumulate_normal(line2, radius2, A);
        detail::NormalAxisCost(nrm, w, sp / sn, scale2).accumulate_normal(line2, A);
        out.direction_sigma_deg = direction_sigma_deg(both, line2, br.scale, A);
      }
    }
  }
  out.ok = true;
  return out;
}

}  // namespace kx::fit
