// Robust circle in a plane: least-median start, Cauchy-loss geometric fit.
#include "kx/fit/axis.h"

#include "anneal.h"
#include "costs.h"
#include "robust.h"

#include <ceres/problem.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace kx::fit {

namespace {

/// Triples tried by the least-median-of-squares start, and the most points each candidate is scored on.
constexpr int kTriples = 300;
constexpr std::size_t kScorePoints = 2000;

double median_abs_residual(const std::vector<Eigen::Vector2d>& q, const std::vector<std::size_t>& subset,
                           const detail::Circle2& c, std::vector<double>& buf) {
  buf.resize(subset.size());
  for (std::size_t k = 0; k < subset.size(); ++k) buf[k] = std::abs((q[subset[k]] - c.centre).norm() - c.radius);
  auto mid = buf.begin() + static_cast<std::ptrdiff_t>(buf.size() / 2);
  std::nth_element(buf.begin(), mid, buf.end());
  return *mid;
}

}  // namespace

CircleFit fit_circle(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& normal) {
  if (!normal.allFinite() || !(normal.norm() > 0))
    throw UsageError("fit_circle: the normal must be a finite, non-zero vector");
  CircleFit out;
  out.normal = normal.normalized();
  const std::size_t n = pts.size();
  if (n < 4) {
    out.reason = "too few points: " + std::to_string(n) + ", at least 4 needed";
    return out;
  }
  Eigen::Vector3d u, v;
  detail::orthonormal_basis(out.normal, u, v);
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& p : pts) m += p;
  m /= static_cast<double>(n);
  std::vector<Eigen::Vector2d> q(n);
  for (std::size_t k = 0; k < n; ++k) q[k] = {(pts[k] - m).dot(u), (pts[k] - m).dot(v)};
  const std::vector<double> w(n, 1.0);

  // Start: the best, by median |residual|, of the algebraic fit and circles through random triples.
  std::vector<std::size_t> subset;
  const std::size_t stride = std::max<std::size_t>(1, n / kScorePoints);
  for (std::size_t k = 0; k < n; k += stride) subset.push_back(k);
  std::vector<double> buf;
  detail::Circle2 best = detail::kasa_circle(q, w);
  double best_med = best.ok ? median_abs_residual(q, subset, best, buf) : std::numeric_limits<double>::infinity();
  std::mt19937_64 rng(0x6b78666974ull);
  for (int t = 0; t < kTriples; ++t) {
    const std::size_t a = rng() % n, b = rng() % n, c = rng() % n;
    if (a == b || b == c || a == c) continue;
    const detail::Circle2 cand = detail::circle_through(q[a], q[b], q[c]);
    if (!cand.ok) continue;
    const double med = median_abs_residual(q, subset, cand, buf);
    if (med < best_med) {
      best_med = med;
      best = cand;
    }
  }
  if (!best.ok) {
    out.reason = "degenerate: " + best.reason;
    return out;
  }

  double centre[2] = {best.centre.x(), best.centre.y()};
  double radius = best.radius;
  double scale = 0;
  ceres::Problem problem;
  problem.AddResidualBlock(new detail::CircleCost(q, w, scale), nullptr, centre, &radius);
  auto residuals = [&](std::vector<double>& r) {
    r.resize(n);
    const Eigen::Vector2d c(centre[0], centre[1]);
    for (std::size_t k = 0; k < n; ++k) r[k] = (q[k] - c).norm() - radius;
  };
  detail::AnnealOptions ao;
  ao.floor = 1e-6 * best.radius;
  const detail::AnnealResult ar = detail::anneal(problem, scale, residuals, w, ao);
  out.iterations = ar.iterations;
  out.loss_scale = ar.scale;
  if (!ar.ok) {
    out.reason = ar.reason;
    return out;
  }
  if (!std::isfinite(radius) || !(radius > 0)) {
    out.reason = "degenerate: the fit left the finite range";
    return out;
  }

  const Eigen::Vector2d c(centre[0], centre[1]);
  std::vector<double> e;
  residuals(e);
  std::vector<double> angles;
  double se = 0, offset = 0;
  for (std::size_t k = 0; k < n; ++k)
    if (std::abs(e[k]) <= ar.scale) {
      ++out.inliers;
      se += e[k] * e[k];
      offset += (pts[k] - m).dot(out.normal);
      angles.push_back(std::atan2(q[k].y() - c.y(), q[k].x() - c.x()));
    }
  if (out.inliers < 3) {
    out.reason = "degenerate: fewer than 3 points within the loss scale of the circle";
    return out;
  }
  out.rms = std::sqrt(se / out.inliers);
  out.radius = radius;
  out.centre = m + c.x() * u + c.y() * v + (offset / out.inliers) * out.normal;
  out.arc_deg = detail::arc_coverage_deg(std::move(angles));
  out.ok = true;
  return out;
}

}  // namespace kx::fit

namespace kx::fit {

std::vector<CircleFit> find_circles(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& normal, double threshold,
                                    std::size_t min_points, int max_circles) {
  if (!normal.allFinite() || !(normal.norm() > 0))
    throw UsageError("find_circles: the normal must be a finite, non-zero vector");
  if (!(threshold > 0) || !std::isfinite(threshold)) throw UsageError("find_circles: the threshold must be positive");
  const Eigen::Vector3d nz = normal.normalized();
  Eigen::Vector3d u, v;
  detail::orthonormal_basis(nz, u, v);
  std::vector<Eigen::Vector2d> q(pts.size());
  Eigen::Vector2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
  for (std::size_t k = 0; k < pts.size(); ++k) {
    q[k] = {pts[k].dot(u), pts[k].dot(v)};
    lo = lo.cwiseMin(q[k]);
    hi = hi.cwiseMax(q[k]);
  }
  const double extent = (hi - lo).norm();
  std::vector<std::size_t> left(pts.size());
  for (std::size_t k = 0; k < left.size(); ++k) left[k] = k;
  std::vector<CircleFit> out;
  std::mt19937_64 rng(0x636972636c6573ull);
  constexpr int kTries = 2000;
  for (int round = 0; round < max_circles && left.size() >= std::max<std::size_t>(min_points, 3); ++round) {
    // The circle through three of the remaining points that the most of them lie within threshold of.
    const std::size_t n = left.size();
    detail::Circle2 best;
    std::size_t best_support = 0;
    for (int t = 0; t < kTries; ++t) {
      const std::size_t a = left[rng() % n], b = left[rng() % n], c = left[rng() % n];
      if (a == b || b == c || a == c) continue;
      const detail::Circle2 cand = detail::circle_through(q[a], q[b], q[c]);
      if (!cand.ok || cand.radius > extent) continue;
      std::size_t support = 0;
      for (std::size_t k : left) support += std::abs((q[k] - cand.centre).norm() - cand.radius) <= threshold;
      if (support > best_support) best_support = support, best = cand;
    }
    if (best_support < min_points) break;
    std::vector<Eigen::Vector3d> on;
    std::vector<std::size_t> rest;
    for (std::size_t k : left)
      (std::abs((q[k] - best.centre).norm() - best.radius) <= threshold ? on.push_back(pts[k]) : rest.push_back(k));
    CircleFit f = fit_circle(on, nz);
    if (f.ok) {
      // Support of the refined circle, over the points it was found among.
      f.inliers = 0;
      for (std::size_t k : left) {
        const Eigen::Vector3d d = pts[k] - f.centre;
        f.inliers += std::abs((d - d.dot(nz) * nz).norm() - f.radius) <= threshold;
      }
      out.push_back(f);
    }
    left = std::move(rest);
  }
  return out;
}

}  // namespace kx::fit
