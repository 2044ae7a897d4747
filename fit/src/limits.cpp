// Limits: every joint swept both ways until the geometry stops it (MODEL.md, "limits").
#include "extractor.h"

namespace kx::fit::detail {

std::shared_ptr<const OrientedPoints> Extractor::all_samples(int part) {
  constexpr std::size_t kKept = 3;
  for (std::size_t i = 0; i < all_samples_.size(); ++i)
    if (all_samples_[i].first == part) {
      auto hit = all_samples_[i];
      all_samples_.erase(all_samples_.begin() + static_cast<std::ptrdiff_t>(i));
      all_samples_.push_back(hit);
      return hit.second;
    }
  const PartInfo& pi = info_[static_cast<std::size_t>(part)];
  const long n = pi.triangles >= 0 ? pi.triangles : pi.points;
  std::vector<std::int32_t> elems(static_cast<std::size_t>(std::max(0L, n)));
  std::iota(elems.begin(), elems.end(), 0);
  auto made = std::make_shared<const OrientedPoints>(g_.samples(part, elems));
  if (all_samples_.size() >= kKept) all_samples_.erase(all_samples_.begin());
  all_samples_.emplace_back(part, made);
  return made;
}

std::pair<double, double> Extractor::sliding_extent(const std::vector<int>& parts, const std::vector<Eigen::Vector3d>& contact,
                                         const Eigen::Vector3d& d, const Eigen::Vector3d* facing) {
  const double cos_facing = std::cos(25 * kRadPerDeg);
  const double cell = tol_;
  auto across = [&](const Eigen::Vector3d& x) { return Eigen::Vector3d(x - x.dot(d) * d); };
  std::set<std::array<long, 3>> grid;
  auto key = [&](const Eigen::Vector3d& x) {
    return std::array<long, 3>{std::lround(x.x() / cell), std::lround(x.y() / cell), std::lround(x.z() / cell)};
  };
  for (const auto& x : contact) grid.insert(key(across(x)));
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& x : contact) lo = std::min(lo, x.dot(d)), hi = std::max(hi, x.dot(d));
  for (int p : parts) {
    const auto held = all_samples(p);
    const OrientedPoints& s = *held;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (std::abs(s.n[i].dot(d)) > 0.1) continue;
      if (facing && s.n[i].dot(*facing) < cos_facing) continue;
      const std::array<long, 3> k = key(across(s.p[i]));
      bool near = false;
      for (long dx = -1; dx <= 1 && !near; ++dx)
        for (long dy = -1; dy <= 1 && !near; ++dy)
          for (long dz = -1; dz <= 1 && !near; ++dz) near = grid.count({k[0] + dx, k[1] + dy, k[2] + dz}) > 0;
      if (!near) continue;
      lo = std::min(lo, s.p[i].dot(d));
      hi = std::max(hi, s.p[i].dot(d));
    }
  }
  return {lo, hi};
}

const Eigen::AlignedBox3d& Extractor::part_box(int part) {
  auto it = part_box_.find(part);
  if (it != part_box_.end()) return it->second;
  Eigen::AlignedBox3d b;
  const auto held = all_samples(part);
  for (const auto& x : held->p) b.extend(x);
  return part_box_.emplace(part, b).first->second;
}

double Extractor::thickness(int part) {
  auto it = thickness_.find(part);
  if (it != thickness_.end()) return it->second;
  const auto held = all_samples(part);
  const auto& xs = held->p;
  double t = 0;
  if (xs.size() >= 4) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& x : xs) c += x;
    c /= static_cast<double>(xs.size());
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const auto& x : xs) C += (x - c) * (x - c).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    t = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d axis = es.eigenvectors().col(k);
      double lo = INFINITY, hi = -INFINITY;
      for (const auto& x : xs) lo = std::min(lo, x.dot(axis)), hi = std::max(hi, x.dot(axis));
      t = std::min(t, hi - lo);
    }
  }
  return thickness_.emplace(part, t).first->second;
}

void Extractor::sweep_limits(Model& m) {
  if (sweeps_.empty()) return;
  std::map<int, std::vector<int>> children;  // the joint tree, by link
  for (const SweepInput& in : sweeps_) children[in.parent].push_back(in.child);
  std::vector<std::string> names;
  for (const auto& p : info_) names.push_back(p.name);

  struct Plan {
    const SweepInput* in;
    std::vector<int> moving, obstacles;
    double rmax = 0;
    double child_lo = 0, child_hi = 0, parent_lo = 0, parent_hi = 0;  // sliding surfaces along the axis
    double reach = 0;  // the farthest a moving point goes
  };
  std::vector<Plan> plans;
  for (const SweepInput& in : sweeps_) {
    Plan pl{&in, {}, {}, 0, 0, 0, 0, 0, 0};
    std::vector<int> stack{in.child};
    std::set<int> moving_links;
    while (!stack.empty()) {
      const int l = stack.back();
      stack.pop_back();
      if (!moving_links.insert(l).second) continue;
      for (int c : children[l]) stack.push_back(c);
    }
    for (int i = 0; i < static_cast<int>(info_.size()); ++i) (moving_links.count(uf_.find(i)) ? pl.moving : pl.obstacles).push_back(i);
    const ModelJoint& j = m.joints[in.joint];
    for (int p : pl.moving) {
      const auto held = all_samples(p);
      for (const auto& x : held->p) pl.rmax = std::max(pl.rmax, line_distance(j.point, j.direction, x));
    }
    // The farthest any moving point goes: round a full turn, or along the slide to its contact's end.
    double travel = 0;
    if (j.type != JointType::Prismatic) travel = 2 * pl.rmax;
    if (j.type != JointType::Revolute) {
      const Eigen::Vector3d d = j.direction.normalized();
      std::tie(pl.child_lo, pl.child_hi) = sliding_extent(parts_of(in.child), *in.child_contact, d);
      std::tie(pl.parent_lo, pl.parent_hi) = sliding_extent(parts_of(in.parent), *in.parent_contact, d);
      travel = std::max(travel, std::max(pl.parent_hi - pl.child_lo, pl.child_hi - pl.parent_lo));
    }
    pl.reach = travel + 4 * opt_.step_tolerances * tol_;
    // Only what the moving parts can reach is in the way: their box swept round the axis (a turn) or
    // along it to the contact's ends (a slide), grown by the tolerance.
    Eigen::AlignedBox3d moving_box;
    for (int p : pl.moving) moving_box.extend(part_box(p));
    Eigen::AlignedBox3d swept = moving_box;
    const Eigen::Vector3d d = j.direction.normalized();
    if (j.type != JointType::Prismatic) {
      double u_lo = INFINITY, u_hi = -INFINITY;
      for (int p : pl.moving) {
        const auto held = all_samples(p);
        for (const auto& x : held->p) u_lo = std::min(u_lo, (x - j.point).dot(d)), u_hi = std::max(u_hi, (x - j.point).dot(d));
      }
      for (double u : {u_lo, u_hi}) {
        const Eigen::Vector3d c = j.point + u * d;
        swept.extend(c + Eigen::Vector3d::Constant(pl.rmax));
        swept.extend(c - Eigen::Vector3d::Constant(pl.rmax));
      }
    }
    if (j.type != JointType::Revolute) {
      const double up = std::max(0.0, pl.parent_hi - pl.child_lo), down = std::max(0.0, pl.child_hi - pl.parent_lo);
      swept.extend(moving_box.min() + up * d).extend(moving_box.max() + up * d);
      swept.extend(moving_box.min() - down * d).extend(moving_box.max() - down * d);
    }
    swept.min().array() -= 2 * tol_;
    swept.max().array() += 2 * tol_;
    std::vector<int> in_the_way;
    for (int q : pl.obstacles)
      if (part_box(q).intersects(swept)) in_the_way.push_back(q);
    pl.obstacles = std::move(in_the_way);
    plans.push_back(std::move(pl));
  }

  for (const Plan& pl : plans) {
    ModelJoint& j = m.joints[pl.in->joint];
    if (pl.obstacles.empty()) continue;
    g_.set_reach(pl.reach);
    // Steps no longer than half the thinnest part that moves or stands in the way (a wall of it cannot be
    // stepped over), and never shorter than the trial motions' step.
    double thin = INFINITY;
    for (int p : pl.moving) thin = std::min(thin, thickness(p));
    for (int p : pl.obstacles) thin = std::min(thin, thickness(p));
    const double h = std::max(opt_.step_tolerances * tol_, 0.5 * (std::isfinite(thin) ? thin : 0.0));
    auto run = [&](bool turn, std::optional<Limits>& limits, std::optional<LimitReasons>& reasons) {
      detail::Motion mo;
      mo.turn = turn;
      mo.point = j.point;
      mo.direction = j.direction.normalized();
      detail::SweepOptions so;
      so.tolerance = tol_ + allowance(pl.moving) + allowance(pl.obstacles);
      so.rate = turn ? std::max(pl.rmax, tol_) : 1.0;
      so.precision = 0.01 * tol_ / so.rate;
      Limits l;
      LimitReasons why;
      for (int sign : {+1, -1}) {
        if (turn) {
          so.range = 2 * std::numbers::pi;
          so.range_is_contact_end = false;
        } else {
          // Moving the child by +x ends the contact where its rear edge passes the parent's front edge.
          so.range = sign > 0 ? pl.parent_hi - pl.child_lo : pl.child_hi - pl.parent_lo;
          so.range = std::max(so.range, 0.0);
          so.range_is_contact_end = true;
        }
        so.step = std::max(h / so.rate, so.range / opt_.limit_max_steps);
        const auto ts = std::chrono::steady_clock::now();
        const detail::SweepSide side = detail::sweep(g_, pl.moving, pl.obstacles, mo, sign, so, names);
        sweep_log_.push_back({j.name, turn, sign, side.queries, side.limit.has_value(),
                              std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count()});
        if (!side.limit) {
          if (turn) break;  // free all the way round: free both ways
          continue;
        }
        // Within one tolerance's displacement of the pose as given: at the stop already.
        const double v = side.limit.value() * so.rate < tol_ ? 0.0 : sign * side.limit.value();
        (sign > 0 ? l.upper : l.lower) = v;
        (sign > 0 ? why.upper : why.lower) = side.reason;
      }
      if (l.lower || l.upper) {
        limits = l;
        reasons = why;
      } else {
        limits = Limits{};  // swept: free both ways
        reasons.reset();
      }
    };
    if (j.type == JointType::Revolute) run(true, j.limits, j.limit_reasons);
    if (j.type == JointType::Prismatic) run(false, j.limits, j.limit_reasons);
    if (j.type == JointType::Cylindrical) {
      run(false, j.limits, j.limit_reasons);
      run(true, j.turn_limits, j.turn_limit_reasons);
    }
  }
}

}  // namespace kx::fit::detail
