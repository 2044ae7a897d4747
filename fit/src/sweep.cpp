#include "sweep.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

namespace kx::fit::detail {

Eigen::Matrix3d Motion::rotation(double x) const {
  return turn ? Eigen::AngleAxisd(x, direction).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

Eigen::Vector3d Motion::translation(double x) const {
  if (!turn) return x * direction;
  const Eigen::Matrix3d R = rotation(x);
  return point - R * point;
}

namespace {

struct Sweeper {
  Geometry& g;
  const std::vector<int>& moving;
  const std::vector<int>& obstacles;
  const Motion& motion;
  int sign;
  const SweepOptions& opt;
  SweepSide out;

  /// Largest penetration increase of the moving parts at parameter x (in the sweep's direction), against
  /// the given obstacles; stops once above stop_above.
  double increase(double x, double stop_above, const std::vector<int>& against) {
    const Eigen::Matrix3d R = motion.rotation(sign * x);
    const Eigen::Vector3d t = motion.translation(sign * x);
    double worst = 0;
    for (int p : moving) {
      worst = std::max(worst, g.penetration_increase(p, R, t, against, stop_above));
      if (worst > stop_above) break;
    }
    return worst;
  }
  double increase(double x, double stop_above) {
    ++out.queries;
    return increase(x, stop_above, obstacles);
  }
  /// Whether the pose at x is blocked (the collision rule): deeper than the tolerance anywhere.
  bool blocked(double x) {
    ++out.queries;
    const Eigen::Matrix3d R = motion.rotation(sign * x);
    const Eigen::Vector3d t = motion.translation(sign * x);
    for (int p : moving)
      if (g.penetrates(p, R, t, obstacles, opt.tolerance)) return true;
    return false;
  }
};

}  // namespace

SweepSide sweep(Geometry& g, const std::vector<int>& moving, const std::vector<int>& obstacles, const Motion& motion, int sign,
                const SweepOptions& opt, const std::vector<std::string>& part_names) {
  Sweeper s{g, moving, obstacles, motion, sign, opt, {}};
  const double tol = opt.tolerance;
  // Coarse steps until a pose is blocked (the collision rule: deeper than the tolerance).
  double lo = 0, hi = -1;
  for (double x = 0; x < opt.range;) {
    const double nx = std::min(x + opt.step, opt.range);
    if (s.blocked(nx)) {
      lo = x;
      hi = nx;
      break;
    }
    x = nx;
  }
  if (hi < 0) {
    if (opt.range_is_contact_end) {
      s.out.limit = opt.range;
      s.out.reason = "contact ends";
    }
    return s.out;
  }
  // Bisection of the bracket down to the precision: hi blocked, lo not.
  while (hi - lo > opt.precision) {
    const double mid = 0.5 * (lo + hi);
    if (s.blocked(mid)) hi = mid;
    else lo = mid;
  }
  // The touching pose: penetration grows from the baseline as the surfaces pass each other, so the
  // pose where it crosses the tolerance, moved back along its slope, is where it began.
  const double i1 = s.increase(hi, std::numeric_limits<double>::infinity());
  const double dx = std::max(opt.precision, tol / std::max(opt.rate, 1e-300));
  // The pose just past the bracket, obstacle by obstacle: the deepest is the part it runs into, and the
  // largest of them the increase there.
  std::string blocker;
  double deepest = 0;
  ++s.out.queries;
  for (int q : obstacles) {
    const double inc = s.increase(hi + dx, std::numeric_limits<double>::infinity(), std::vector<int>{q});
    if (inc > deepest) deepest = inc, blocker = part_names[static_cast<std::size_t>(q)];
  }
  if (blocker.empty()) {
    // Nothing deeper just past it (a sampled depth need not grow steadily): the part that blocks the
    // bracket's end names the limit.
    for (int q : obstacles) {
      const double inc = s.increase(hi, std::numeric_limits<double>::infinity(), std::vector<int>{q});
      if (inc > deepest) deepest = inc, blocker = part_names[static_cast<std::size_t>(q)];
    }
    deepest = 0;
  }
  const double i2 = deepest;
  double touch = lo;
  if (i2 > i1 && i1 > 0) touch = std::clamp(hi - i1 * dx / (i2 - i1), 0.0, hi);
  s.out.limit = touch;
  s.out.reason = "blocked by " + (blocker.empty() ? std::string("another part") : blocker);
  return s.out;
}

}  // namespace kx::fit::detail
