// Fasteners hold (MODEL.md): bolts, screws and rods with their nuts and washers, found by shape, are rigid
// with what they clamp.
#include "extractor.h"

#include "kx/core/parallel.h"

namespace kx::fit::detail {

const std::vector<Extractor::Revolved>& Extractor::revolved(int part) {
  auto it = revolved_.find(part);
  if (it != revolved_.end()) return it->second;
  return revolved_.emplace(part, revolved_of(part)).first->second;
}

std::vector<Extractor::Revolved> Extractor::revolved_of(int part) {
  std::vector<Revolved> rv;
  double W = 0;
  std::size_t count = 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  each_sample(part, [&](const OrientedPoints& s, std::size_t k) {
    W += s.w[k];
    c += s.w[k] * s.p[k];
    M += s.w[k] * s.n[k] * s.n[k].transpose();
    ++count;
  });
  if (W > 0 && count >= 12) {
    c /= W;
    M /= W;
    Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
    each_sample(part, [&](const OrientedPoints& s, std::size_t k) { P += s.w[k] * (s.p[k] - c) * (s.p[k] - c).transpose(); });
    // The axis: a principal direction of the normals (the one whose eigenvalue stands apart where the
    // axial faces' share differs from a third: equal by symmetry for the other two) or of the surface
    // itself (where that share is near a third, as on a short screw, and the normals leave it open).
    // Each is tried; those about which the surface is one of revolution are kept, most nearly first (a
    // dome or a ball passes about several).
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> en(M), ep(P);
    std::vector<Eigen::Vector3d> axes;
    for (const auto* es : {&en, &ep})
      for (int k = 0; k < 3; ++k) axes.push_back(es->eigenvectors().col(k));
    for (const Revolved& r : revolved_about(part, c, axes)) {
      bool seen = false;
      for (const Revolved& q : rv) seen |= std::abs(q.direction.dot(r.direction)) > std::cos(kRadPerDeg);
      if (r.ok && !seen) rv.push_back(r);
    }
    std::stable_sort(rv.begin(), rv.end(), [](const Revolved& a, const Revolved& b) { return a.share > b.share; });
  }
  return rv;
}

Extractor::Revolved Extractor::revolved_about(int part, const Eigen::Vector3d& point, const Eigen::Vector3d& dir) {
  return revolved_about(part, point, std::vector<Eigen::Vector3d>{dir}).front();
}

std::vector<Extractor::Revolved> Extractor::revolved_about(int part, const Eigen::Vector3d& point, const std::vector<Eigen::Vector3d>& dirs) {
  const std::size_t m = dirs.size();
  std::vector<Revolved> out(m);
  std::vector<Eigen::Vector3d> d(m);
  for (std::size_t a = 0; a < m; ++a) d[a] = dirs[a].normalized();
  const double cos_rev = std::cos(opt_.rules.revolved_deg * kRadPerDeg), sin_rev = std::sin(opt_.rules.revolved_deg * kRadPerDeg);
  double W = 0;
  std::vector<double> ok(m, 0.0), lo(m, INFINITY), hi(m, -INFINITY), rmax(m, 0.0);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  // One pass over the part's samples for every direction asked about.
  each_sample(part, [&](const OrientedPoints& s, std::size_t k) {
    const Eigen::Vector3d v = s.p[k] - point;
    for (std::size_t a = 0; a < m; ++a) {
      const double along = v.dot(d[a]);
      const Eigen::Vector3d radial = v - along * d[a];
      lo[a] = std::min(lo[a], along), hi[a] = std::max(hi[a], along);
      rmax[a] = std::max(rmax[a], radial.norm());
      // A surface of revolution's normal lies in the plane through the axis (a shaft's side, a head's
      // face, a countersunk head's cone, a rounded head): no share of it goes round the axis. Hex flats
      // stray from that by up to 30 degrees.
      const bool axial = std::abs(s.n[k].dot(d[a])) >= cos_rev;
      const bool meridian = radial.norm() > 1e-12 && std::abs(s.n[k].dot(d[a].cross(radial.normalized()))) <= sin_rev;
      if (axial || meridian) ok[a] += s.w[k];
    }
    W += s.w[k];
    c += s.w[k] * s.p[k];
  });
  if (!(W > 0)) return out;
  c /= W;
  for (std::size_t a = 0; a < m; ++a) {
    Revolved& rv = out[a];
    rv.point = point;
    rv.direction = canonical(d[a]);
    rv.radius = rmax[a];
    rv.length = hi[a] - lo[a];
    rv.share = ok[a] / W;
    rv.ok = ok[a] >= opt_.rules.revolved_share * W && line_distance(point, d[a], c) <= std::max(10 * tol_, 0.05 * rmax[a]);
  }
  return out;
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
  const double tangential = std::sin(opt_.rules.tangential_deg * kRadPerDeg);
  // Measured normals scatter about the surface's by a variance v along each tangent direction (a cloud's
  // estimated normals on a small screw by 10 degrees and more): of a true shaft's samples only the share
  // that noise leaves within the cone (or the band) can be radial (or meridian). The shares asked for are
  // of those.
  const double noise_var = g_.normal_noise(p);
  const double within_cone = noise_var > 0 ? 1 - std::exp(-std::pow(std::acos(opt_.rules.radial_cos), 2) / (2 * noise_var)) : 1.0;
  const double within_band = noise_var > 0 ? std::erf(tangential / std::sqrt(2 * noise_var)) : 1.0;
  Coaxial out;
  const std::vector<Patch>& ps = contact_patches(c)[c.a == p ? 0 : 1];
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
    double radial = 0, sign = 0, w = 0, meridian = 0, ax = 0, u = 0;
    for (std::size_t k = 0; k < pt.samples.size(); ++k) {
      const Eigen::Vector3d v = pt.samples.p[k] - point;
      const Eigen::Vector3d r = v - v.dot(d) * d;
      if (r.norm() <= 1e-12) continue;
      const double cr = pt.samples.n[k].dot(r.normalized());
      w += pt.samples.w[k];
      if (std::abs(cr) >= opt_.rules.radial_cos) radial += pt.samples.w[k];
      if (std::abs(pt.samples.n[k].dot(d.cross(r.normalized()))) <= tangential) meridian += pt.samples.w[k];
      sign += pt.samples.w[k] * cr;
      ax += pt.samples.w[k] * pt.samples.n[k].dot(d);
      u += pt.samples.w[k] * v.dot(d);
    }
    if (w > 0 && radial >= 0.8 * within_cone * w) {
      (sign > 0 ? out.shaft : out.bore) += pt.area;
      continue;
    }
    // A cone or a rounded face about the line (a countersunk head in its countersink, a nut's chamfer):
    // it presses along the line like a plane face across it, on the side it looks to.
    if (w > 0 && meridian >= 0.8 * within_band * w && std::abs(ax / w) >= std::sin(20 * kRadPerDeg)) {
      const bool faces_pos = ax > 0;
      u /= w;
      const bool through = faces_pos ? shaft_hi > u + 2 * tol_ : shaft_lo < u - 2 * tol_;
      if (through) (faces_pos ? out.axial_neg : out.axial_pos) += pt.area;
      continue;
    }
    // A surface of revolution that faces across the line on the whole (a thread's flanks tilted both
    // ways, a shank running into a fillet): a shaft or a bore still.
    if (w > 0 && meridian >= 0.8 * within_band * w) {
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
  // Every candidate's bodies of revolution first, a part a task, and each part's thickness with them (the
  // trial motions' and the sweeps' steps), which no task writes either.
  std::vector<int> candidates;
  for (int s = 0; s < n; ++s)
    if (!base_.count(s) && !revolved_.count(s)) candidates.push_back(s);
  std::vector<std::vector<Revolved>> rv(candidates.size());
  std::vector<double> thick(static_cast<std::size_t>(n), 0.0);
  parallel_for(candidates.size() + static_cast<std::size_t>(n), [&](std::size_t i) {
    if (i < candidates.size()) {
      rv[i] = revolved_of(candidates[i]);
    } else if (const int p = static_cast<int>(i - candidates.size()); !thickness_.count(p)) {
      thick[static_cast<std::size_t>(p)] = thickness_of(p);
    }
  });
  for (std::size_t i = 0; i < candidates.size(); ++i) revolved_.emplace(candidates[i], std::move(rv[i]));
  for (int p = 0; p < n; ++p) thickness_.emplace(p, thick[static_cast<std::size_t>(p)]);
  for (int s = 0; s < n; ++s) {
    // The samples of the patches the last candidate looked at are made again where needed.
    release_patch_samples();
    if (used.count(s) || base_.count(s)) continue;
    // The shaft: a body of revolution with a convex cylinder contact about its axis.
    const Revolved* found = nullptr;
    double lo = INFINITY, hi = -INFINITY;  // the shaft's extent along its axis, from the axis point
    for (const Revolved& r : revolved(s)) {
      std::tie(lo, hi) = part_range(s, r.direction);
      lo -= r.point.dot(r.direction), hi -= r.point.dot(r.direction);
      bool shaft = false;
      for (const Contact* c : of_part[s]) shaft |= coaxial_side(s, *c, r.point, r.direction, lo, hi).shaft > 0;
      if (shaft) {
        found = &r;
        break;
      }
    }
    if (!found) continue;
    const Revolved& rs = *found;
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
        if (std::find(stack.begin(), stack.end(), o) != stack.end()) {
          // The head on a ring of the stack (a washer, a cap) presses through it.
          if (p == s) {
            const Coaxial cx = coaxial_side(p, *c, rs.point, rs.direction, lo, hi);
            if (cx.all && cx.axial_pos + cx.axial_neg > 0) headed = true;
          }
          continue;
        }
        const Coaxial cx = coaxial_side(p, *c, rs.point, rs.direction, lo, hi);
        if (!cx.all) continue;
        Coaxial& e = clamped[o];
        e.axial_pos += cx.axial_pos;
        e.axial_neg += cx.axial_neg;
        e.shaft += cx.shaft;
        if (p == s && cx.axial_pos + cx.axial_neg > 0) headed = true;
      }
    }
    // Only a part that the stack presses along the line (a face the shaft passes through) or holds in a
    // bore (a thread) is clamped: one that a ring of the stack merely sits on from its far side, or turns
    // in (a servo horn on its output boss), is not.
    for (auto it = clamped.begin(); it != clamped.end();)
      it = it->second.axial_pos + it->second.axial_neg + it->second.shaft > 0 ? std::next(it) : clamped.erase(it);
    // And it is held: with the clamped parts it touches, pressed from both sides along the line, or from
    // one side and threaded (the shaft in a bore of one of them). A part that a ring only lies under is
    // free to lift off (an arm on a horn whose screw sits in the arm's opening).
    {
      UnionFind group(info_.size());
      for (const auto& [o, e] : clamped)
        for (const Contact* c : of_part[o]) {
          const int other = c->a == o ? c->b : c->a;
          if (clamped.count(other)) group.unite(o, other);
        }
      std::map<int, std::array<bool, 3>> side;  // pressed looking +d, looking -d, threaded
      for (const auto& [o, e] : clamped) {
        auto& f = side[group.find(o)];
        f[0] = f[0] || e.axial_pos > 0;
        f[1] = f[1] || e.axial_neg > 0;
        f[2] = f[2] || e.shaft > 0;
      }
      for (auto it = clamped.begin(); it != clamped.end();) {
        const auto& f = side[group.find(it->first)];
        it = (f[0] && f[1]) || ((f[0] || f[1]) && f[2]) ? std::next(it) : clamped.erase(it);
      }
    }
    bool pos = false, neg = false, thread = false;
    for (const auto& [o, e] : clamped) {
      pos |= e.axial_pos > 0;
      neg |= e.axial_neg > 0;
      thread |= e.shaft > 0;
    }
    const bool slender = rs.length >= 2 * rs.radius;  // longer than its head is wide: a horn or a knob is flat
    // A screw into one part: its head on that part's face (one side only: a shaft with shoulders on both
    // sides of a block turns in it) and its shank in that part's bore, touching nothing else, slender or
    // named as a fastener. Its thread is the hold the geometry does not show.
    bool lone = false;
    if (clamped.size() == 1 && stack.size() == 1 && headed && pos != neg && (slender || named)) {
      const auto& [o, e] = *clamped.begin();
      bool only = true;
      for (const Contact* c : of_part[s]) only &= (c->a == s ? c->b : c->a) == o;
      // Its tip ends inside the part (a blind hole): a shaft that comes out on the far side has something
      // to carry there and may be meant to turn.
      auto [olo, ohi] = part_range(o, rs.direction);
      olo -= rs.point.dot(rs.direction), ohi -= rs.point.dot(rs.direction);
      const bool blind = pos ? lo > olo + tol_ : hi < ohi - tol_;
      lone = only && blind && e.shaft > 0 && volume_[static_cast<std::size_t>(o)] > volume_[static_cast<std::size_t>(s)];
    }
    // A screw into a ring of its own stack (a horn's screw, its head on the horn inside the next link's
    // opening), holding nothing else: the two are one.
    int into = -1;
    if (clamped.empty() && stack.size() >= 2 && (slender || named)) {
      // Touching nothing but its stack, or grazing another part with faces that neither press nor hold.
      bool only = true;
      int ring = -1;
      for (const Contact* c : of_part[s]) {
        const int o = c->a == s ? c->b : c->a;
        const Coaxial cx = coaxial_side(s, *c, rs.point, rs.direction, lo, hi);
        if (std::find(stack.begin(), stack.end(), o) == stack.end()) only &= cx.all && cx.axial_pos + cx.axial_neg + cx.shaft == 0;
        else if (ring < 0 && cx.all && cx.shaft > 0 && (cx.axial_pos > 0) != (cx.axial_neg > 0) &&
                 volume_[static_cast<std::size_t>(o)] > volume_[static_cast<std::size_t>(s)])
          ring = o;
      }
      if (only) into = ring;
    }
    if (into >= 0) {
      std::ostringstream why;
      why << "fastener: " << info_[static_cast<std::size_t>(s)].name << " is a screw into " << info_[static_cast<std::size_t>(into)].name
          << " (its head on it, its shank in its bore, against a thread) about (" << fmt3(rs.direction)
          << "); read as fixed (--keep-fasteners reads it as the geometry says)";
      used.insert(s);
      fastener_parts_.insert(s);
      note_rigid(uf_.find(s), uf_.find(into), "fastener", why.str());
      uf_.unite(s, into);
      continue;
    }
    const bool held = (pos && neg) || ((pos || neg) && (thread || lone));
    const bool fastener = held && !clamped.empty() && (clamped.size() >= 2 || (headed && stack.size() >= 2) || named || lone);
    if (!fastener) continue;
    std::ostringstream why;
    why << "fastener: " << info_[static_cast<std::size_t>(s)].name;
    for (std::size_t k = 1; k < stack.size(); ++k) why << (k == 1 ? " with " : ", ") << info_[static_cast<std::size_t>(stack[k])].name;
    why << " clamps ";
    std::size_t k = 0;
    for (const auto& [o, e] : clamped) why << (k++ ? ", " : "") << info_[static_cast<std::size_t>(o)].name;
    why << (pos && neg ? " from both sides" : lone ? " (a screw into it, against a thread)" : " against a thread") << " about (" << fmt3(rs.direction) << "); read as fixed (--keep-fasteners reads it as the geometry says)";
    std::vector<int> all = stack;
    for (const auto& [o, e] : clamped) all.push_back(o);
    for (int p : all) used.insert(p);
    for (int p : stack) fastener_parts_.insert(p);
    for (std::size_t i = 1; i < all.size(); ++i) {
      note_rigid(uf_.find(all[0]), uf_.find(all[i]), "fastener", why.str());
      for (std::size_t j = 1; j < i; ++j) note_rigid(uf_.find(all[j]), uf_.find(all[i]), "fastener", why.str());
      uf_.unite(all[0], all[i]);
    }
  }
  release_patch_samples();
}

}  // namespace kx::fit::detail
