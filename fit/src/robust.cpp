#include "robust.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace kx::fit::detail {

double weighted_median(const std::vector<double>& values, const std::vector<double>& weights) {
  if (values.empty()) return 0;
  std::vector<std::size_t> idx(values.size());
  std::iota(idx.begin(), idx.end(), std::size_t{0});
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return values[a] < values[b]; });
  double total = 0;
  for (double w : weights) total += w;
  if (!(total > 0)) return values[idx[idx.size() / 2]];
  double acc = 0;
  for (std::size_t i : idx) {
    acc += weights[i];
    if (acc >= 0.5 * total) return values[i];
  }
  return values[idx.back()];
}

double robust_sigma(const std::vector<double>& e, const std::vector<double>& w) {
  std::vector<double> a(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) a[i] = std::abs(e[i]);
  return 1.4826 * weighted_median(a, w);
}

double arc_coverage_deg(std::vector<double> angles) {
  constexpr double kTwoPi = 2.0 * M_PI;
  for (double& a : angles) {
    a = std::fmod(a, kTwoPi);
    if (a < 0) a += kTwoPi;
  }
  std::sort(angles.begin(), angles.end());
  std::vector<double> distinct;
  for (double a : angles)
    if (distinct.empty() || a - distinct.back() > 1e-9) distinct.push_back(a);
  if (distinct.size() > 1 && distinct.front() + kTwoPi - distinct.back() <= 1e-9) distinct.pop_back();
  if (distinct.size() < 2) return 0;
  std::vector<double> gaps(distinct.size());
  for (std::size_t i = 0; i + 1 < distinct.size(); ++i) gaps[i] = distinct[i + 1] - distinct[i];
  gaps.back() = distinct.front() + kTwoPi - distinct.back();
  const double largest = *std::max_element(gaps.begin(), gaps.end());
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  const double median = gaps[gaps.size() / 2];
  const double deg = (kTwoPi - largest + median) * 180.0 / M_PI;
  return std::clamp(deg, 0.0, 360.0);
}

void orthonormal_basis(const Eigen::Vector3d& a, Eigen::Vector3d& u, Eigen::Vector3d& v) {
  // Cross with the coordinate axis least aligned with a.
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  int k = 0;
  a.cwiseAbs().minCoeff(&k);
  e[k] = 1;
  u = a.cross(e).normalized();
  v = a.cross(u);
}

Eigen::Vector3d canonical_sign(const Eigen::Vector3d& d) {
  int k = 0;
  d.cwiseAbs().maxCoeff(&k);
  return d[k] < 0 ? Eigen::Vector3d(-d) : d;
}

Circle2 kasa_circle(const std::vector<Eigen::Vector2d>& q, const std::vector<double>& w) {
  Circle2 out;
  const std::size_t n = q.size();
  double W = 0;
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    W += w[i];
    m += w[i] * q[i];
  }
  if (n < 3 || !(W > 0)) {
    out.reason = "too few points for a circle";
    return out;
  }
  m /= W;
  double s2 = 0;
  for (std::size_t i = 0; i < n; ++i) s2 += w[i] * (q[i] - m).squaredNorm();
  const double s = std::sqrt(s2 / W);
  if (!(s > 0)) {
    out.reason = "degenerate: the points coincide";
    return out;
  }
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d x = (q[i] - m) / s;
    const Eigen::Vector3d row(x.x(), x.y(), 1.0);
    A += w[i] * row * row.transpose();
    b -= w[i] * x.squaredNorm() * row;
  }
  const Eigen::Vector3d D = A.colPivHouseholderQr().solve(b);
  const Eigen::Vector2d c(-0.5 * D[0], -0.5 * D[1]);
  const double r2 = c.squaredNorm() - D[2];
  if (!D.allFinite() || !(r2 > 0)) {
    out.reason = "degenerate: the points are collinear";
    return out;
  }
  out.ok = true;
  out.centre = m + s * c;
  out.radius = s * std::sqrt(r2);
  return out;
}

Circle2 circle_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  Circle2 out;
  const Eigen::Vector2d ab = b - a, ac = c - a;
  const double det = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  const double scale = ab.squaredNorm() + ac.squaredNorm();
  if (!(std::abs(det) > 1e-9 * scale)) {
    out.reason = "collinear";
    return out;
  }
  const double ab2 = ab.squaredNorm(), ac2 = ac.squaredNorm();
  const Eigen::Vector2d off((ac.y() * ab2 - ab.y() * ac2) / det, (ab.x() * ac2 - ac.x() * ab2) / det);
  out.ok = true;
  out.centre = a + off;
  out.radius = off.norm();
  return out;
}

Circle2 geometric_circle(const std::vector<Eigen::Vector2d>& q, const std::vector<double>& w, Circle2 start,
                         int iterations) {
  if (!start.ok) return start;
  auto cost = [&](const Eigen::Vector2d& c, double r) {
    double f = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      const double e = (q[i] - c).norm() - r;
      f += w[i] * e * e;
    }
    return f;
  };
  Eigen::Vector2d c = start.centre;
  double r = start.radius;
  double f = cost(c, r);
  double lambda = 1e-6;
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < q.size(); ++i) {
      const Eigen::Vector2d u = q[i] - c;
      const double rho = u.norm();
      if (!(rho > 0)) continue;
      const Eigen::Vector3d J(-u.x() / rho, -u.y() / rho, -1.0);
      const double e = rho - r;
      H += w[i] * J * J.transpose();
      g += w[i] * e * J;
    }
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::Matrix3d Hd = H;
      Hd.diagonal() *= 1.0 + lambda;
      const Eigen::Vector3d step = -Hd.ldlt().solve(g);
      if (!step.allFinite()) break;
      const Eigen::Vector2d c1 = c + step.head<2>();
      const double r1 = r + step[2];
      const double f1 = cost(c1, r1);
      if (f1 <= f) {
        improved = true;
        const bool tiny = step.norm() <= 1e-15 * (r + c.norm());
        c = c1;
        r = r1;
        f = f1;
        lambda = std::max(lambda * 0.1, 1e-12);
        if (tiny) it = iterations;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  Circle2 out;
  if (!(r > 0) || !c.allFinite()) {
    out.reason = "degenerate circle";
    return out;
  }
  out.ok = true;
  out.centre = c;
  out.radius = r;
  return out;
}

}  // namespace kx::fit::detail
