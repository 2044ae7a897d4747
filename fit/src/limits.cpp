// Limits: every joint swept both ways until the geometry stops it (MODEL.md, "limits").
#include "extractor.h"

#include <iomanip>
#include <unordered_set>

namespace kx::fit::detail {

std::pair<double, double> Extractor::sliding_extent(const std::vector<int>& parts, const std::vector<Eigen::Vector3d>& contact,
                                         const Eigen::Vector3d& d, const Eigen::Vector3d* facing) {
  const double cos_facing = std::cos(25 * kRadPerDeg);
  const double cell = tol_;
  auto across = [&](const Eigen::Vector3d& x) { return Eigen::Vector3d(x - x.dot(d) * d); };
  auto key = [&](const Eigen::Vector3d& x) {
    return std::array<long, 3>{std::lround(x.x() / cell), std::lround(x.y() / cell), std::lround(x.z() / cell)};
  };
  struct CellHash {
    std::size_t operator()(const std::array<long, 3>& k) const {
      return static_cast<std::size_t>(k[0]) * 73856093u ^ static_cast<std::size_t>(k[1]) * 19349663u ^ static_cast<std::size_t>(k[2]) * 83492791u;
    }
  };
  // The cells within one of a contact point's (across the motion): a sample is near the contact where its
  // own cell is one of them.
  std::unordered_set<std::array<long, 3>, CellHash> own_cells, near_cells;
  for (const auto& x : contact) own_cells.insert(key(across(x)));
  for (const auto& k : own_cells)
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) near_cells.insert({k[0] + dx, k[1] + dy, k[2] + dz});
  Range r{INFINITY, -INFINITY};
  for (const auto& x : contact) r.first = std::min(r.first, x.dot(d)), r.second = std::max(r.second, x.dot(d));
  for (int p : parts)
    r = reduce_samples(
        p, r,
        [&](Range& q, const OrientedPoints& s, std::size_t i) {
          if (std::abs(s.n[i].dot(d)) > 0.1) return;
          if (facing && s.n[i].dot(*facing) < cos_facing) return;
          if (!near_cells.count(key(across(s.p[i])))) return;
          q.first = std::min(q.first, s.p[i].dot(d));
          q.second = std::max(q.second, s.p[i].dot(d));
        },
        widen);
  return r;
}

const Eigen::AlignedBox3d& Extractor::part_box(int part) {
  auto it = part_box_.find(part);
  if (it != part_box_.end()) return it->second;
  const Eigen::AlignedBox3d b = reduce_samples(
      part, Eigen::AlignedBox3d(), [](Eigen::AlignedBox3d& q, const OrientedPoints& s, std::size_t k) { q.extend(s.p[k]); },
      [](Eigen::AlignedBox3d& into, const Eigen::AlignedBox3d& from) { into.extend(from); });
  return part_box_.emplace(part, b).first->second;
}

Extractor::PrincipalBox Extractor::principal_box(int part) {
  PrincipalBox b;
  std::size_t count = 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  each_sample(part, [&](const OrientedPoints& s, std::size_t k) {
    c += s.p[k];
    ++count;
  });
  if (count < 4) return b;
  c /= static_cast<double>(count);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  each_sample(part, [&](const OrientedPoints& s, std::size_t k) { C += (s.p[k] - c) * (s.p[k] - c).transpose(); });
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  b.axes = es.eigenvectors();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  each_sample(part, [&](const OrientedPoints& s, std::size_t k) {
    for (int a = 0; a < 3; ++a) {
      const double u = s.p[k].dot(b.axes.col(a));
      lo[a] = std::min(lo[a], u);
      hi[a] = std::max(hi[a], u);
    }
  });
  for (int a = 0; a < 3; ++a) b.extent[a] = hi[a] - lo[a];
  b.valid = true;
  return b;
}

double Extractor::thickness(int part) {
  auto it = thickness_.find(part);
  if (it != thickness_.end()) return it->second;
  return thickness_.emplace(part, thickness_of(part)).first->second;
}

double Extractor::thickness_of(int part) {
  const PrincipalBox b = principal_box(part);
  return b.valid ? b.extent.minCoeff() : 0.0;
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
    // The farthest moving point from the axis, and the moving points' span along it.
    const Eigen::Vector3d d = j.direction.normalized();
    double u_lo = INFINITY, u_hi = -INFINITY;
    using Reach = std::array<double, 3>;  // rmax, u_lo, u_hi
    for (int p : pl.moving) {
      const Reach r = reduce_samples(
          p, Reach{pl.rmax, u_lo, u_hi},
          [&](Reach& q, const OrientedPoints& s, std::size_t k) {
            q[0] = std::max(q[0], line_distance(j.point, j.direction, s.p[k]));
            q[1] = std::min(q[1], (s.p[k] - j.point).dot(d));
            q[2] = std::max(q[2], (s.p[k] - j.point).dot(d));
          },
          [](Reach& into, const Reach& from) { into = {std::max(into[0], from[0]), std::min(into[1], from[1]), std::max(into[2], from[2])}; });
      pl.rmax = r[0], u_lo = r[1], u_hi = r[2];
    }
    // The farthest any moving point goes: round a full turn, or along the slide to its contact's end.
    double travel = 0;
    if (j.type != JointType::Prismatic) travel = 2 * pl.rmax;
    if (j.type != JointType::Revolute) {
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
    if (j.type != JointType::Prismatic) {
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

  // The last sweep that moves between two parts (either way round): what the penetration queries keep for
  // a pair that no sweep from here on moves between (the trial motions', the sweeps' before) is let go,
  // since held together they would be the largest allocation.
  std::map<std::pair<int, int>, std::size_t> last_sweep;
  for (std::size_t k = 0; k < plans.size(); ++k)
    for (int p : plans[k].moving)
      for (int q : plans[k].obstacles) last_sweep[std::minmax(p, q)] = k;
  for (std::size_t k = 0; k < plans.size(); ++k) {
    const Plan& pl = plans[k];
    g_.keep_tracking([&](int p, int q) {
      const auto it = last_sweep.find(std::minmax(p, q));
      return it != last_sweep.end() && it->second >= k;
    });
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
      so.precision = 0.5 * tol_ / so.rate;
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
        // The same motion of the same parts among the same obstacles was swept before (a model built
        // again after a merge elsewhere): its answer stands.
        std::ostringstream key;
        key << std::setprecision(17) << turn << ' ' << sign << ' ' << mo.point.transpose() << ' ' << mo.direction.transpose() << ' ' << so.range
            << ' ' << so.step << ' ' << so.tolerance << " m";
        for (int p : pl.moving) key << ' ' << p;
        key << " o";
        for (int p : pl.obstacles) key << ' ' << p;
        const auto ts = std::chrono::steady_clock::now();
        auto memo = sweep_memo_.find(key.str());
        if (memo == sweep_memo_.end()) memo = sweep_memo_.emplace(key.str(), detail::sweep(g_, pl.moving, pl.obstacles, mo, sign, so, names)).first;
        const detail::SweepSide& side = memo->second;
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

void Extractor::enclose_isolated(Model& m) {
  std::set<int> touched;
  for (const auto& [k, c] : contacts_) touched.insert(k.first), touched.insert(k.second);
  std::vector<std::string> names;
  for (const auto& p : info_) names.push_back(p.name);
  const int n = static_cast<int>(info_.size());
  for (int i = 0; i < n; ++i) {
    if (touched.count(i) || parts_of(i).size() != 1) continue;  // touching nothing, and a link of its own
    const PrincipalBox pb = principal_box(i);
    if (!pb.valid) continue;
    const double extent = pb.extent.maxCoeff();
    const double range = opt_.rules.enclosed_reach * extent;
    if (!(range > 0)) continue;
    // What it can reach: parts whose boxes come within the range of its own.
    Eigen::AlignedBox3d reach = part_box(i);
    reach.min().array() -= range + 2 * tol_;
    reach.max().array() += range + 2 * tol_;
    std::vector<int> obstacles;
    for (int q = 0; q < n; ++q)
      if (q != i && part_box(q).intersects(reach)) obstacles.push_back(q);
    if (obstacles.empty()) continue;
    g_.set_reach(range + 4 * opt_.step_tolerances * tol_);
    detail::SweepOptions so;
    so.tolerance = tol_ + allowance(std::vector<int>{i}) + allowance(obstacles);
    so.rate = 1;
    so.range = range;
    so.step = std::max(opt_.step_tolerances * tol_, 0.5 * thickness(i));
    so.precision = so.step;  // blocked or not within the range is all that is asked
    // Every direction must be blocked; the link that blocks the most of them holds it (ties: the nearer
    // block, then the larger link).
    std::map<int, std::pair<int, double>> by_link;  // link -> (directions it blocks, nearest block)
    bool enclosed = true;
    double farthest = 0;
    for (int k = 0; k < 3 && enclosed; ++k)
      for (int sign : {+1, -1}) {
        detail::Motion mo;
        mo.turn = false;
        mo.direction = pb.axes.col(k);
        const detail::SweepSide side = detail::sweep(g_, {i}, obstacles, mo, sign, so, names);
        const std::string prefix = "blocked by ";
        const auto it = side.limit && side.reason.rfind(prefix, 0) == 0 ? by_name_.find(side.reason.substr(prefix.size())) : by_name_.end();
        if (it == by_name_.end()) {
          enclosed = false;
          break;
        }
        auto& e = by_link.try_emplace(uf_.find(it->second), 0, INFINITY).first->second;
        ++e.first;
        e.second = std::min(e.second, *side.limit);
        farthest = std::max(farthest, *side.limit);
      }
    int holder = -1;
    for (const auto& [l, e] : by_link) {
      if (holder < 0) {
        holder = l;
        continue;
      }
      const auto& h = by_link[holder];
      if (e.first > h.first || (e.first == h.first && (e.second < h.second || (e.second == h.second && link_volume(l) > link_volume(holder)))))
        holder = l;
    }
    if (!enclosed || holder < 0) continue;
    // The holder is around it: its box holds the part's whole (a housing is not enclosed by the block
    // inside it, nor a hinge leaf captured on its pin by the other leaf, which it reaches beyond).
    Eigen::AlignedBox3d around;
    for (int p : parts_of(holder)) around.extend(part_box(p));
    around.min().array() -= 2 * tol_;
    around.max().array() += 2 * tol_;
    if (!around.contains(part_box(i))) continue;
    std::ostringstream why;
    why << "enclosed by " << link_name(holder) << ": touches nothing at the tolerance, but every slide along its principal axes, both ways, "
        << "is blocked within " << std::setprecision(3) << farthest << " " << g_.units() << ", " << by_link[holder].first
        << " of the 6 by that link's parts";
    m.merged.push_back({info_[static_cast<std::size_t>(i)].name, link_name(holder), why.str()});
    uf_.unite(holder, i);
  }
}

bool Extractor::merge_play(Model& m) {
  std::set<std::string> parents;
  for (const ModelJoint& j : m.joints) parents.insert(j.parent);
  std::set<int> involved;
  bool merged = false;
  const std::string prefix = "blocked by ";
  auto blocker_link = [&](const std::optional<std::string>& why) -> int {
    if (!why || why->rfind(prefix, 0) != 0) return -1;
    const auto it = by_name_.find(why->substr(prefix.size()));
    return it == by_name_.end() ? -1 : uf_.find(it->second);
  };
  for (const SweepInput& in : sweeps_) {
    const ModelJoint& j = m.joints[in.joint];
    if (j.type != JointType::Revolute || !j.limits || !j.limits->lower || !j.limits->upper || !j.limit_reasons) continue;
    const double travel = *j.limits->upper - *j.limits->lower;
    if (travel >= opt_.rules.play_deg * kRadPerDeg) continue;
    const int lo = blocker_link(j.limit_reasons->lower), hi = blocker_link(j.limit_reasons->upper);
    if (lo < 0 || lo != hi || lo == in.child) continue;
    // Blocked both ways by its own parent: play in a pocket. By a third link, for a leaf only: it is held
    // by that link and turns with it.
    if (lo != in.parent && parents.count(j.child)) continue;
    if (involved.count(in.child) || involved.count(lo)) continue;
    involved.insert(in.child);
    involved.insert(lo);
    std::ostringstream why;
    why << std::setprecision(3) << "turns only " << travel * kDegPerRad << " degrees on " << j.parent << " (" << *j.limits->lower * kDegPerRad
        << " to " << *j.limits->upper * kDegPerRad << "), blocked both ways by " << link_name(lo)
        << (lo == in.parent ? ": play in its seat, not a joint" : ": held by it, it turns with it");
    if (lo == in.parent) note_rigid(in.child, lo, "blocked", why.str());
    else m.merged.push_back({link_name(in.child), link_name(lo), why.str()});
    uf_.unite(lo, in.child);
    merged = true;
  }
  return merged;
}

}  // namespace kx::fit::detail
