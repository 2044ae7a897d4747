// Fasteners hold (MODEL.md): bolts, screws and rods with their nuts and washers, found by shape, are rigid
// with what they clamp.
#include "extractor.h"

namespace kx::fit::detail {

const Extractor::Revolved& Extractor::revolved(int part) {
  auto it = revolved_.find(part);
  if (it != revolved_.end()) return it->second;
  Revolved rv;
  const auto held = all_samples(part);
  const OrientedPoints& s = *held;
  double W = 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (std::size_t k = 0; k < s.size(); ++k) {
    W += s.w[k];
    c += s.w[k] * s.p[k];
    M += s.w[k] * s.n[k] * s.n[k].transpose();
  }
  if (W > 0 && s.size() >= 12) {
    c /= W;
    M /= W;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
    const Eigen::Vector3d l = es.eigenvalues();
    // The axis is the eigenvector whose eigenvalue stands apart from the other two (equal by symmetry).
    const Eigen::Vector3d d = (l[1] - l[0] < l[2] - l[1]) ? es.eigenvectors().col(2) : es.eigenvectors().col(0);
    // The shape test about that axis through the surface's centroid (which lies on it by construction).
    const bool distinct = std::abs(l[2] - l[1]) + std::abs(l[1] - l[0]) > 0.05;
    rv = revolved_about(part, c, d);
    rv.ok = rv.ok && distinct;
  }
  return revolved_.emplace(part, rv).first->second;
}

Extractor::Revolved Extractor::revolved_about(int part, const Eigen::Vector3d& point, const Eigen::Vector3d& dir) {
  Revolved rv;
  const auto held = all_samples(part);
  const OrientedPoints& s = *held;
  const Eigen::Vector3d d = dir.normalized();
  const double cos31 = std::cos(31 * kRadPerDeg);
  double W = 0, ok = 0, lo = INFINITY, hi = -INFINITY, rmax = 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < s.size(); ++k) {
    const Eigen::Vector3d v = s.p[k] - point;
    const double along = v.dot(d);
    const Eigen::Vector3d radial = v - along * d;
    lo = std::min(lo, along), hi = std::max(hi, along);
    rmax = std::max(rmax, radial.norm());
    const bool axial = std::abs(s.n[k].dot(d)) >= cos31;
    const bool outward = radial.norm() > 1e-12 && std::abs(s.n[k].dot(radial.normalized())) >= cos31;
    W += s.w[k];
    c += s.w[k] * s.p[k];
    if (axial || outward) ok += s.w[k];
  }
  if (!(W > 0)) return rv;
  c /= W;
  rv.point = point;
  rv.direction = canonical(d);
  rv.radius = rmax;
  rv.length = hi - lo;
  rv.ok = ok >= 0.9 * W && line_distance(point, d, c) <= std::max(10 * tol_, 0.05 * rmax);
  return rv;
}

bool Extractor::named_as_fastener(const std::string& name) {
  std::string tok;
  auto is_fastener_word = [](const std::string& t) {
    for (const char* w : {"bolt", "screw", "nut", "washer"})
      if (t == w || t == std::string(w) + "s") return true;
    return false;
  };
  for (std::size_t i = 0; i <= name.size(); ++i) {
    const char ch = i < name.size() ? name[i] : ' ';
    if (std::isalpha(static_cast<unsigned char>(ch))) {
      tok.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
    } else {
      if (is_fastener_word(tok)) return true;
      tok.clear();
    }
  }
  return false;
}

Extractor::Coaxial Extractor::coaxial_side(int p, const Contact& c, const Eigen::Vector3d& point, const Eigen::Vector3d& d, double shaft_lo, double shaft_hi) {
  Coaxial out;
  const auto& elems = c.a == p ? c.elems_a : c.elems_b;
  const std::vector<Patch> ps = patches(p, elems);
  double total = 0;
  for (const Patch& pt : ps) total += pt.area;
  for (const Patch& pt : ps) {
    if (pt.area < 0.02 * total) continue;
    if (pt.gauss.kind == SurfaceKind::Plane && std::abs(pt.gauss.direction.dot(d)) >= std::cos(10 * kRadPerDeg)) {
      // p's face looks along n; the other part's face looks the other way.
      double u = 0, w = 0;
      for (std::size_t k = 0; k < pt.samples.size(); ++k) u += pt.samples.w[k] * (pt.samples.p[k] - point).dot(d), w += pt.samples.w[k];
      if (w > 0) u /= w;
      const bool faces_pos = pt.gauss.direction.dot(d) > 0;
      const bool through = faces_pos ? shaft_hi > u + 2 * tol_ : shaft_lo < u - 2 * tol_;
      if (through) (faces_pos ? out.axial_neg : out.axial_pos) += pt.area;
      continue;
    }
    double radial = 0, sign = 0, w = 0;
    for (std::size_t k = 0; k < pt.samples.size(); ++k) {
      const Eigen::Vector3d v = pt.samples.p[k] - point;
      const Eigen::Vector3d r = v - v.dot(d) * d;
      if (r.norm() <= 1e-12) continue;
      const double cr = pt.samples.n[k].dot(r.normalized());
      w += pt.samples.w[k];
      if (std::abs(cr) >= kRadialCos) radial += pt.samples.w[k];
      sign += pt.samples.w[k] * cr;
    }
    if (w > 0 && radial >= 0.8 * w) {
      (sign > 0 ? out.shaft : out.bore) += pt.area;
      continue;
    }
    out.all = false;
  }
  return out;
}

void Extractor::fasten_stacks() {
  const int n = static_cast<int>(info_.size());
  std::map<int, std::vector<const Contact*>> of_part;
  for (const auto& [k, c] : contacts_) of_part[k.first].push_back(&c), of_part[k.second].push_back(&c);
  std::set<int> used;
  for (int s = 0; s < n; ++s) {
    if (used.count(s) || base_.count(s)) continue;
    const Revolved& rs = revolved(s);
    if (!rs.ok) continue;
    // The shaft: a body of revolution with a convex cylinder contact about its axis.
    double lo = INFINITY, hi = -INFINITY;
    const auto surface = all_samples(s);
    for (const auto& x : surface->p) lo = std::min(lo, (x - rs.point).dot(rs.direction)), hi = std::max(hi, (x - rs.point).dot(rs.direction));
    bool shaft = false;
    for (const Contact* c : of_part[s]) shaft |= coaxial_side(s, *c, rs.point, rs.direction, lo, hi).shaft > 0;
    if (!shaft) continue;
    // Rings on it: coaxial bodies of revolution no longer than their diameter, touching the stack.
    std::vector<int> stack{s};
    for (std::size_t qi = 0; qi < stack.size(); ++qi)
      for (const Contact* c : of_part[stack[qi]]) {
        const int o = c->a == stack[qi] ? c->b : c->a;
        if (std::find(stack.begin(), stack.end(), o) != stack.end() || used.count(o) || base_.count(o)) continue;
        const Revolved ro = revolved_about(o, rs.point, rs.direction);
        if (ro.ok && ro.length <= 2 * ro.radius && ro.radius >= 0.5 * rs.radius) stack.push_back(o);
      }
    // The clamped parts: every other part the stack touches through coaxial faces only.
    std::map<int, Coaxial> clamped;
    bool headed = false, named = false;
    for (int p : stack) {
      named |= named_as_fastener(info_[static_cast<std::size_t>(p)].name);
      for (const Contact* c : of_part[p]) {
        const int o = c->a == p ? c->b : c->a;
        if (std::find(stack.begin(), stack.end(), o) != stack.end()) continue;
        const Coaxial cx = coaxial_side(p, *c, rs.point, rs.direction, lo, hi);
        if (!cx.all) continue;
        Coaxial& e = clamped[o];
        e.axial_pos += cx.axial_pos;
        e.axial_neg += cx.axial_neg;
        e.shaft += cx.shaft;
        if (p == s && cx.axial_pos + cx.axial_neg > 0) headed = true;
      }
    }
    bool pos = false, neg = false, thread = false;
    for (const auto& [o, e] : clamped) {
      pos |= e.axial_pos > 0;
      neg |= e.axial_neg > 0;
      thread |= e.shaft > 0 && e.axial_pos + e.axial_neg == 0;
    }
    const bool held = (pos && neg) || ((pos || neg) && thread);
    const bool fastener = held && !clamped.empty() && (clamped.size() >= 2 || (headed && stack.size() >= 2) || named);
    if (!fastener) continue;
    std::ostringstream why;
    why << "fastener: " << info_[static_cast<std::size_t>(s)].name;
    for (std::size_t k = 1; k < stack.size(); ++k) why << (k == 1 ? " with " : ", ") << info_[static_cast<std::size_t>(stack[k])].name;
    why << " clamps ";
    std::size_t k = 0;
    for (const auto& [o, e] : clamped) why << (k++ ? ", " : "") << info_[static_cast<std::size_t>(o)].name;
    why << (pos && neg ? " from both sides" : " against a thread") << " about (" << fmt3(rs.direction) << "); read as fixed (--keep-fasteners reads it as the geometry says)";
    std::vector<int> all = stack;
    for (const auto& [o, e] : clamped) all.push_back(o);
    for (int p : all) used.insert(p);
    for (std::size_t i = 1; i < all.size(); ++i) {
      note_rigid(uf_.find(all[0]), uf_.find(all[i]), "fastener", why.str());
      for (std::size_t j = 1; j < i; ++j) note_rigid(uf_.find(all[j]), uf_.find(all[i]), "fastener", why.str());
      uf_.unite(all[0], all[i]);
    }
  }
}

}  // namespace kx::fit::detail
