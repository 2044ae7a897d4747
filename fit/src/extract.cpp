#include "kx/core/angles.h"
#include "kx/fit/extract.h"

#include "kx/fit/axis.h"
#include "brep_cues.h"
#include "sweep.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <array>
#include <tuple>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>

namespace kx::fit {
namespace {

// A contact whose interfering share (faces passed each other by more than the tolerance) reaches this is
// a press fit: rigid.
constexpr double kPressedShare = 0.25;
// A cylinder sample's normal within this cosine (about 20 degrees) of radial about the fitted axis.
constexpr double kRadialCos = 0.94;
// Faces passed each other by more than this many tolerances are not a press fit but a part sunk into another
// (the mesh geometry's interference window).
constexpr double kPressDepthTolerances = 20;

// Contact triangles of one side of one part pair, split into smooth patches.
struct Patch {
  int part = -1;
  std::vector<std::int32_t> elems;
  OrientedPoints samples;
  GaussMap gauss;
  double area = 0;
};

// What one pair of links' contact says, before and after trial motion.
// What the reading of a pair of links decided: a joint of one of three types, or none.
enum class Outcome { Revolute, Prismatic, Cylindrical, Fixed, Stop, Unresolved };

bool is_joint(Outcome o) { return o == Outcome::Revolute || o == Outcome::Prismatic || o == Outcome::Cylindrical; }

JointType joint_type(Outcome o) {
  switch (o) {
    case Outcome::Prismatic: return JointType::Prismatic;
    case Outcome::Cylindrical: return JointType::Cylindrical;
    default: return JointType::Revolute;
  }
}

const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::Revolute: return "revolute";
    case Outcome::Prismatic: return "prismatic";
    case Outcome::Cylindrical: return "cylindrical";
    case Outcome::Fixed: return "fixed";
    case Outcome::Stop: return "stop";
    case Outcome::Unresolved: return "unresolved";
  }
  return "?";
}

struct PairReading {
  enum Kind { Axis, Ring, Slide, Locked, Stop, Unclear } kind = Unclear;
  std::string cue;  // cylinder | planes
  std::string surface;
  Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
  std::optional<double> radius;
  double rms = 0;
  double gap = 0;  // how closely the sides sit: median distance of contact vertices from the other surface
  std::optional<double> sigma_deg;
  std::optional<double> cue_agreement_deg;
  bool needs_check = false;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double area = 0;
  long tris_a = 0, tris_b = 0;        // contact triangles on each link's side
  int part_a = -1, part_b = -1;       // the part pair with the largest contact area
  // trial motion: does the motion of link a (in +/- direction) penetrate link b?
  bool slide_pos = false, slide_neg = false, turn_pos = false, turn_neg = false;
  Outcome type = Outcome::Unresolved;
  // The contact's sample positions on each side: where a slide's contact ends follows from them.
  std::vector<Eigen::Vector3d> contact_a, contact_b;
  std::string reason;
};

class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : p_(n) { std::iota(p_.begin(), p_.end(), 0); }
  int find(int x) {
    while (p_[static_cast<std::size_t>(x)] != x) x = p_[static_cast<std::size_t>(x)] = p_[static_cast<std::size_t>(p_[static_cast<std::size_t>(x)])];
    return x;
  }
  bool unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    p_[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
    return true;
  }

 private:
  std::vector<int> p_;
};

Eigen::Vector3d canonical(Eigen::Vector3d d) {
  // A direction and its reverse are one axis: make the largest component positive.
  int k = 0;
  d.cwiseAbs().maxCoeff(&k);
  return d[k] < 0 ? Eigen::Vector3d(-d) : d;
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))) * kDegPerRad;
}

// Distance of point q from the line (p, d).
double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const Eigen::Vector3d& q) {
  const Eigen::Vector3d v = q - p;
  return (v - v.dot(d) * d).norm();
}

class Extractor {
 public:
  Extractor(Geometry& g, const ExtractOptions& opt) : g_(g), opt_(opt), uf_(static_cast<std::size_t>(g.part_count())) {
    tol_ = opt.tolerance > 0 ? opt.tolerance : g.default_tolerance();
    // Trial motions move contact points one step; points four steps from the other part are tracked.
    g_.set_reach(4 * opt.step_tolerances * tol_);
    for (int i = 0; i < g.part_count(); ++i) {
      info_.push_back(g.part(i));
      by_name_[info_.back().name] = i;
      volume_.push_back(g.volume(i));
    }
  }

  ExtractResult run() {
    ExtractResult out;
    out.backend = g_.backend_name();
    for (auto& c : g_.contacts(tol_)) contacts_[{c.a, c.b}] = std::move(c);
    Model& m = out.model;
    m.units = g_.units();
    m.source = g_.source();
    m.tolerance = tol_;
    for (const PartInfo& p : info_) m.parts.push_back({p.name, p.source, p.triangles, p.points});

    // Base parts are one rigid group.
    for (const auto& b : opt_.base) {
      auto it = by_name_.find(b);
      if (it == by_name_.end()) throw InputError("--base: no part named '" + b + "' in " + g_.source());
      base_.insert(it->second);
    }
    for (int b : base_) uf_.unite(b, *base_.begin());

    // Merge fixed pairs and pins until nothing changes.
    for (int round = 0; round < 64; ++round) {
      bool changed = false;
      for (auto& [key, r] : readings())
        if (r.type == Outcome::Fixed) changed |= uf_.unite(key.first, key.second);
      if (changed) continue;
      if (merge_pins(m)) continue;
      if (fasten_floating(m)) continue;
      break;
    }
    build_model(m, out.warnings);
    // Limits are swept on meshes; a point cloud's penetration query has no conservative advancement yet,
    // which would make its sweeps many times slower than the rest of its extraction.
    if (opt_.limits && !info_.empty() && info_.front().triangles >= 0) {
      const auto t0 = std::chrono::steady_clock::now();
      sweep_limits(m);
      out.limit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      out.sweeps = std::move(sweep_log_);
    }
    return out;
  }

 private:
  // ---- links -------------------------------------------------------------------------------------
  std::vector<int> parts_of(int link) {
    std::vector<int> ps;
    for (int i = 0; i < static_cast<int>(info_.size()); ++i)
      if (uf_.find(i) == link) ps.push_back(i);
    return ps;
  }
  double link_volume(int link) {
    double v = 0;
    for (int p : parts_of(link)) v += volume_[static_cast<std::size_t>(p)];
    return v;
  }
  std::string link_name(int link) {
    // The largest part names the link (ties by name).
    int best = -1;
    for (int p : parts_of(link))
      if (best < 0 || volume_[static_cast<std::size_t>(p)] > volume_[static_cast<std::size_t>(best)] ||
          (volume_[static_cast<std::size_t>(p)] == volume_[static_cast<std::size_t>(best)] && info_[static_cast<std::size_t>(p)].name < info_[static_cast<std::size_t>(best)].name))
        best = p;
    return info_[static_cast<std::size_t>(best)].name;
  }

  // Readings for every pair of links in contact, keyed by (link a, link b), a < b (representatives).
  std::map<std::pair<int, int>, PairReading>& readings() {
    current_.clear();
    std::map<std::pair<int, int>, std::vector<const Contact*>> by_links;
    for (const auto& [k, c] : contacts_) {
      int la = uf_.find(k.first), lb = uf_.find(k.second);
      if (la == lb) continue;
      if (la > lb) std::swap(la, lb);
      by_links[{la, lb}].push_back(&c);
    }
    for (const auto& [key, cs] : by_links) {
      const std::string sig = signature(key.first, key.second);
      auto it = cache_.find(sig);
      if (it == cache_.end()) it = cache_.emplace(sig, read_pair(key.first, key.second, cs)).first;
      current_[key] = it->second;
    }
    return current_;
  }
  std::string signature(int la, int lb) {
    std::ostringstream s;
    for (int p : parts_of(la)) s << p << ',';
    s << '|';
    for (int p : parts_of(lb)) s << p << ',';
    return s.str();
  }

  // ---- reading one link pair ---------------------------------------------------------------------
  std::vector<Patch> patches(int part, const std::vector<std::int32_t>& elems) {
    // Region growing over neighbouring elements, while their normals stay within patch_angle.
    const double cos_limit = std::cos(opt_.patch_angle_deg * kRadPerDeg);
    const auto nb = g_.adjacency(part, elems);
    std::vector<Eigen::Vector3d> nrm(elems.size());
    for (std::size_t i = 0; i < elems.size(); ++i) nrm[i] = g_.normal(part, elems[i]);
    std::vector<int> label(elems.size(), -1);
    std::vector<Patch> out;
    for (std::size_t s = 0; s < elems.size(); ++s) {
      if (label[s] >= 0) continue;
      Patch pt;
      pt.part = part;
      std::vector<std::size_t> stack{s};
      label[s] = static_cast<int>(out.size());
      while (!stack.empty()) {
        const std::size_t i = stack.back();
        stack.pop_back();
        pt.elems.push_back(elems[i]);
        for (std::size_t j : nb[i])
          if (label[j] < 0 && nrm[i].dot(nrm[j]) >= cos_limit) {
            label[j] = label[s];
            stack.push_back(j);
          }
      }
      std::sort(pt.elems.begin(), pt.elems.end());
      pt.samples = g_.samples(part, pt.elems);
      pt.area = g_.area(part, pt.elems);
      pt.gauss = gauss_map(pt.samples);
      out.push_back(std::move(pt));
    }
    return out;
  }

  // How closely the two sides of a contact sit: the median distance of each side's contact vertices from
  // the other part's surface (faceting and clearance both show in it).
  double surface_gap(const std::vector<const Contact*>& cs) {
    std::vector<double> d;
    for (const Contact* c : cs)
      for (int side = 0; side < 2; ++side) {
        const int from = side ? c->b : c->a, to = side ? c->a : c->b;
        const OrientedPoints s = g_.samples(from, side ? c->elems_b : c->elems_a);
        for (std::size_t i = 0; i < s.size(); ++i)
          if (s.on_surface.empty() || s.on_surface[i]) d.push_back(g_.distance(to, s.p[i], 2 * tol_));
      }
    if (d.empty()) return 0;
    std::nth_element(d.begin(), d.begin() + static_cast<long>(d.size() / 2), d.end());
    return d[d.size() / 2];
  }

  struct RingFit {
    Eigen::Vector3d centre, normal;
    double radius, rms, arc_deg;
  };
  // The rings of a flat contact, as one axis: circles on the outlines of its plane patches (either side),
  // grouped by the axis they share (concentric rims, holes and a second ring along the normal agree);
  // of the groups holding a rim (a circle over 240 degrees or more), the one with the most support (each
  // circle counts its arc times its radius, so a screw hole weighs little against a rim) wins.
  // Best-supported circle first; empty when no outline has a rim.
  std::vector<RingFit> rings(const std::vector<const Patch*>& planes) {
    std::vector<RingFit> found;
    for (const Patch* p : planes)
      for (const auto& pts : g_.outline(p->part, p->elems, p->gauss.direction)) {
        if (pts.size() < 12) continue;
        for (const CircleFit& c : find_circles(pts, p->gauss.direction, tol_, 12, 4)) {
          // A rim: a circle most of the way round (a slot or a flat may break it; the rounded end of a
          // bar, half a circle, is not a rim), on a good part of its loop.
          // Circles over less (down to half) only corroborate a rim on the same axis.
          if (c.radius < 3 * tol_ || c.rms > 0.02 * c.radius || c.arc_deg < 150 || c.inliers < 0.3 * static_cast<double>(pts.size()))
            continue;
          found.push_back({c.centre, canonical(p->gauss.direction), c.radius, c.rms, c.arc_deg});
        }
      }
    // Group by axis: parallel normals, centres on one line along them.
    std::vector<std::vector<RingFit>> groups;
    for (const auto& f : found) {
      bool placed = false;
      for (auto& g : groups) {
        const RingFit& h = g.front();
        if (angle_deg(f.normal, h.normal) < 2 && line_distance(h.centre, h.normal, f.centre) <= std::max(tol_, 0.01 * h.radius)) {
          g.push_back(f);
          placed = true;
          break;
        }
      }
      if (!placed) groups.push_back({f});
    }
    auto support = [](const std::vector<RingFit>& g) {
      double s = 0;
      for (const auto& f : g) s += f.arc_deg / 360.0 * f.radius;
      return s;
    };
    std::vector<RingFit> best;
    for (auto& g : groups) {
      const bool rim = std::any_of(g.begin(), g.end(), [](const RingFit& f) { return f.arc_deg >= 240; });
      if (rim && (best.empty() || support(g) > support(best))) best = g;
    }
    std::sort(best.begin(), best.end(), [](const RingFit& x, const RingFit& y) {
      return x.arc_deg * x.radius > y.arc_deg * y.radius;
    });
    return best;
  }

  double penetration(const std::vector<int>& moving, const std::vector<int>& obstacles, const Eigen::Matrix3d& R,
                     const Eigen::Vector3d& t) {
    double worst = 0;
    for (int p : moving) {
      worst = std::max(worst, g_.penetration_increase(p, R, t, obstacles, tol_));
      if (worst > tol_) break;  // collides: no need for the deepest point
    }
    return worst;
  }

  PairReading read_pair(int la, int lb, const std::vector<const Contact*>& cs) {
    PairReading r;
    const std::vector<int> A = parts_of(la), B = parts_of(lb);
    std::vector<Patch> all;
    double best_area = -1;
    Eigen::Vector3d wc = Eigen::Vector3d::Zero();
    for (const Contact* c : cs) {
      // Orient each part pair so that side "a" is in link la.
      const bool a_in_la = uf_.find(c->a) == la;
      const int pa = a_in_la ? c->a : c->b, pb = a_in_la ? c->b : c->a;
      const auto& ta = a_in_la ? c->elems_a : c->elems_b;
      const auto& tb = a_in_la ? c->elems_b : c->elems_a;
      r.tris_a += static_cast<long>(ta.size());
      r.tris_b += static_cast<long>(tb.size());
      r.area += c->area;
      wc += c->area * c->centroid;
      if (c->area > best_area) {
        best_area = c->area;
        r.part_a = pa;
        r.part_b = pb;
      }
      for (auto& p : patches(pa, ta)) all.push_back(std::move(p));
      for (auto& p : patches(pb, tb)) all.push_back(std::move(p));
    }
    r.centroid = r.area > 0 ? Eigen::Vector3d(wc / r.area) : wc;
    // Pressed together: where a good share of the contact is interference (faces passed each other by more than
    // the tolerance), the two are fitted into one another and rigid; trial motions from an overlap
    // that deep would say nothing.
    double overlap = 0;
    for (const Contact* c : cs) overlap += c->overlap_area;
    if (overlap > 0 && overlap >= kPressedShare * r.area) {
      std::ostringstream why;
      why << "pressed together: " << overlap << " of the contact's " << r.area << " interferes by more than the tolerance";
      r.type = Outcome::Fixed;
      r.reason = why.str();
      r.surface = "mixed";
      return r;
    }

    // Surface kind of the contact: what its significant patches are.
    const double significant = 0.02 * r.area;
    std::set<std::string> kinds;
    std::vector<const Patch*> cyl, planes;
    for (const auto& p : all) {
      if (p.area < significant) continue;
      kinds.insert(to_string(p.gauss.kind));
      if (p.gauss.kind == SurfaceKind::Cylinder) cyl.push_back(&p);
      if (p.gauss.kind == SurfaceKind::Plane) planes.push_back(&p);
    }
    r.surface = kinds.size() == 1 ? *kinds.begin() : "mixed";
    if (kinds.size() == 2 && kinds.count("cylinder") && kinds.count("plane")) r.surface = "cylinder";  // thrust faces beside a bearing

    // One plane (all plane patches parallel: a face, or the two cheeks of a bracket) and how much of the
    // contact it is.
    bool one_plane = !planes.empty();
    for (const Patch* p : planes) one_plane &= angle_deg(p->gauss.direction, planes.front()->gauss.direction) < 10;
    // A flat ring is a bearing: the axis is the plane's normal through the rims' centre; a second ring
    // beside it gives the axis as the line through both centres.
    auto read_rings = [&](const std::vector<RingFit>& rs) {
      r.kind = PairReading::Ring;
      r.surface = "plane";
      r.cue = "ring";
      r.direction = rs[0].normal;
      r.point = rs[0].centre;
      r.radius = rs[0].radius;
      r.rms = rs[0].rms;
      r.needs_check = true;
      // The two rings of the group furthest apart along the axis: a second ring beside the first.
      double lo = 0, hi = 0;
      std::size_t ilo = 0, ihi = 0;
      for (std::size_t k = 0; k < rs.size(); ++k) {
        const double at = (rs[k].centre - rs[0].centre).dot(rs[0].normal);
        if (at < lo) lo = at, ilo = k;
        if (at > hi) hi = at, ihi = k;
      }
      if (ilo != ihi) {
        const Eigen::Vector3d d = rs[ihi].centre - rs[ilo].centre;
        const double agree = angle_deg(d, rs[0].normal);
        if (d.norm() > 2 * rs[0].radius && agree < 2.0) {
          r.cue = "two_rings";
          r.direction = canonical(d.normalized());
          r.cue_agreement_deg = agree;
          r.needs_check = false;
        }
      }
      r.point = r.point + (r.centroid - r.point).dot(r.direction) * r.direction;
    };
    // Mostly flat (a servo horn with short walls beside it, or a stop face): the rims of the main plane
    // give the axis, walls only corroborate it.
    std::vector<const Patch*> main_planes;
    double main_area = 0, all_area = 0;
    if (!planes.empty()) {
      const Patch* big = *std::max_element(planes.begin(), planes.end(), [](auto x, auto y) { return x->area < y->area; });
      for (const Patch* p : planes)
        if (angle_deg(p->gauss.direction, big->gauss.direction) < 10) main_planes.push_back(p), main_area += p->area;
    }
    for (const auto& p : all)
      if (p.area >= significant) all_area += p.area;
    // A wall most of the way round is a bore or a shaft, which gives the axis itself (a pin with thrust
    // collars); short walls over part of the arc (bosses in non-round holes) do not.
    const bool full_wall = std::any_of(cyl.begin(), cyl.end(), [](const Patch* p) { return p->gauss.arc_deg >= 240; });
    if (!main_planes.empty() && !full_wall && (!cyl.empty() || !one_plane) && main_area >= 0.75 * all_area) {
      const auto rs = rings(main_planes);
      if (!rs.empty()) {
        read_rings(rs);
        if (!cyl.empty()) {
          const Patch* wall = *std::max_element(cyl.begin(), cyl.end(), [](auto x, auto y) { return x->area < y->area; });
          r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(wall->gauss.direction, r.direction));
        }
      }
    }
    if (r.kind == PairReading::Unclear && !cyl.empty()) {
      // The largest cylinder patch sets the axis; coaxial patches on each side are fitted together.
      const Patch* ref = *std::max_element(cyl.begin(), cyl.end(), [](auto x, auto y) { return x->area < y->area; });
      std::optional<CylinderFit> best;
      for (int side = 0; side < 2; ++side) {
        OrientedPoints s;
        for (const Patch* p : cyl) {
          const bool in_a = uf_.find(p->part) == la;
          if (in_a != (side == 0) || angle_deg(p->gauss.direction, ref->gauss.direction) > opt_.coaxial_deg) continue;
          append(s, p->samples);
        }
        if (s.size() < 6) continue;
        CylinderFit f = fit_cylinder(s, ref->gauss.direction);
        if (f.ok) {
          // Samples whose normal is not radial about the fitted axis are not on the cylinder (a D-shaft's
          // flat that a patch of estimated normals ran into): fit again without them.
          OrientedPoints on;
          for (std::size_t k = 0; k < s.size(); ++k) {
            const Eigen::Vector3d v = s.p[k] - f.point;
            const Eigen::Vector3d radial = v - v.dot(f.direction) * f.direction;
            if (radial.norm() > 0 && std::abs(radial.normalized().dot(s.n[k])) >= kRadialCos) {
              on.p.push_back(s.p[k]);
              on.n.push_back(s.n[k]);
              on.w.push_back(s.w[k]);
              if (!s.on_surface.empty()) on.on_surface.push_back(s.on_surface[k]);
            }
          }
          if (on.size() >= 6 && on.size() < s.size()) {
            const CylinderFit g = fit_cylinder(on, f.direction);
            if (g.ok) f = g;
          }
        }
        if (f.ok && (!best || f.rms < best->rms)) best = f;
      }
      if (best) {
        r.kind = PairReading::Axis;
        r.cue = "cylinder";
        r.direction = canonical(best->direction);
        r.point = best->point + (r.centroid - best->point).dot(r.direction) * r.direction;
        r.radius = best->radius;
        r.rms = best->rms;
        r.gap = surface_gap(cs);
        if (std::isfinite(best->direction_sigma_deg)) r.sigma_deg = best->direction_sigma_deg;
      }
    }
    if (r.kind == PairReading::Unclear && !planes.empty()) {
      OrientedPoints ns;
      for (const Patch* p : planes) {
        ns.p.push_back(p->samples.p.front());
        ns.n.push_back(p->gauss.direction);
        ns.w.push_back(p->area);
      }
      const SlideDirection sd = slide_direction(ns);
      const auto rs = one_plane ? rings(planes) : std::vector<RingFit>{};
      if (one_plane && !rs.empty()) {
        read_rings(rs);
      } else if (one_plane) {
        r.kind = PairReading::Stop;
      } else if (sd.ok) {
        r.kind = PairReading::Slide;
        r.cue = "planes";
        r.direction = canonical(sd.direction);
        r.point = r.centroid;
        r.surface = "plane";
      } else {
        r.kind = PairReading::Locked;
        r.surface = "plane";
      }
    }

    // STEP input: the exact axis of the B-rep faces the contact lies on; the mesh fit is the cross-check.
    if (r.kind == PairReading::Axis || r.kind == PairReading::Ring)
      apply_brep_cue(g_, cs, r.centroid, tol_, opt_.coaxial_deg, {r.cue, r.point, r.direction, r.radius, r.cue_agreement_deg});

    const double step = opt_.step_tolerances * tol_;
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    auto blocked = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) { return penetration(A, B, R, t) > tol_; };
    // Turns both ways about the axis, by the angle that moves the farthest contact point one step.
    auto try_turn = [&] {
      double rmax = 0;
      for (const auto& p : all)
        for (const auto& x : p.samples.p) rmax = std::max(rmax, line_distance(r.point, r.direction, x));
      const Eigen::Matrix3d Rp = Eigen::AngleAxisd(step / std::max(rmax, step), r.direction).toRotationMatrix();
      const Eigen::Matrix3d Rn = Rp.transpose();
      r.turn_pos = blocked(Rp, r.point - Rp * r.point);
      r.turn_neg = blocked(Rn, r.point - Rn * r.point);
    };
    switch (r.kind) {
      case PairReading::Axis: {
        r.slide_pos = blocked(I, step * r.direction);
        r.slide_neg = blocked(I, -step * r.direction);
        try_turn();
        const bool slide = r.slide_pos && r.slide_neg, turn = r.turn_pos && r.turn_neg;
        r.type = slide ? (turn ? Outcome::Fixed : Outcome::Revolute) : (turn ? Outcome::Prismatic : Outcome::Cylindrical);
        r.reason = std::string("cylinder axis; slide ") + (slide ? "blocked" : (r.slide_pos || r.slide_neg ? "free one way" : "free")) +
                   ", turn " + (turn ? "blocked" : (r.turn_pos || r.turn_neg ? "free one way" : "free"));
        break;
      }
      case PairReading::Ring: {
        // Lift-off and in-plane slip do not count (the holding shaft is seldom modelled): the turn decides.
        try_turn();
        r.slide_pos = r.slide_neg = true;
        r.type = (r.turn_pos && r.turn_neg) ? Outcome::Fixed : Outcome::Revolute;
        r.reason = std::string(r.cue == "two_rings" ? "two flat rings" : "a flat ring") + " read as a bearing; turn " +
                   (r.turn_pos && r.turn_neg ? "blocked" : (r.turn_pos || r.turn_neg ? "free one way" : "free"));
        break;
      }
      case PairReading::Slide: {
        r.slide_pos = blocked(I, step * r.direction);
        r.slide_neg = blocked(I, -step * r.direction);
        r.turn_pos = r.turn_neg = true;  // plane pairs across the direction hold the turn
        r.type = (r.slide_pos && r.slide_neg) ? Outcome::Fixed : Outcome::Prismatic;
        r.reason = std::string("planes meet along a common direction; slide ") +
                   (r.slide_pos && r.slide_neg ? "blocked" : (r.slide_pos || r.slide_neg ? "free one way" : "free"));
        break;
      }
      case PairReading::Locked: {
        // Planes facing every way: rigid only if no principal translation or turn gets free.
        Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
        for (const Patch* p : planes) M += p->area * p->gauss.direction * p->gauss.direction.transpose();
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
        bool all_blocked = true;
        for (int k = 0; k < 3 && all_blocked; ++k) {
          const Eigen::Vector3d d = es.eigenvectors().col(k);
          const Eigen::Matrix3d Rp = Eigen::AngleAxisd(step / 10.0, d).toRotationMatrix();
          all_blocked = blocked(I, step * d) && blocked(I, -step * d) && blocked(Rp, r.centroid - Rp * r.centroid) &&
                        blocked(Rp.transpose(), r.centroid - Rp.transpose() * r.centroid);
        }
        r.type = all_blocked ? Outcome::Fixed : Outcome::Unresolved;
        r.reason = all_blocked ? "planes facing every way hold every motion" : "planar contact in several directions with no common axis";
        break;
      }
      case PairReading::Stop:
        r.type = Outcome::Stop;
        r.reason = "one plane: blocks one direction and defines no axis";
        break;
      case PairReading::Unclear:
        r.type = Outcome::Unresolved;
        r.reason = "contact has no cylinder or plane patch large enough to read an axis";
        break;
    }
    {
      const std::set<int> side_a(A.begin(), A.end());
      for (const Patch& p : all) {
        auto& to = side_a.count(p.part) ? r.contact_a : r.contact_b;
        to.insert(to.end(), p.samples.p.begin(), p.samples.p.end());
      }
    }
    return r;
  }

  // ---- pins --------------------------------------------------------------------------------------
  bool merge_pins(Model& m) {
    auto& rs = readings();
    std::map<int, std::vector<std::pair<int, const PairReading*>>> by_link;
    for (const auto& [k, r] : rs) {
      by_link[k.first].push_back({k.second, &r});
      by_link[k.second].push_back({k.first, &r});
    }
    for (const auto& [link, nb] : by_link) {
      if (parts_of(link).size() != 1 || nb.size() < 2 || base_.count(link)) continue;
      bool coaxial = true;
      const PairReading* first = nb.front().second;
      for (const auto& [other, r] : nb) {
        coaxial &= r->kind == PairReading::Axis && is_joint(r->type);
        if (!coaxial) break;
        coaxial &= angle_deg(r->direction, first->direction) <= opt_.coaxial_deg &&
                   line_distance(first->point, first->direction, r->point) <= std::max(10 * tol_, 0.05 * first->radius.value_or(0));
      }
      if (!coaxial) continue;
      // Into the link it fits tightest (smallest surface gap), else the larger (nearer the root). Gaps
      // within half again of the smallest (plus 2 % of the tolerance) are a tie.
      double min_gap = nb.front().second->gap;
      for (const auto& e : nb) min_gap = std::min(min_gap, e.second->gap);
      const auto tight = [&](const PairReading* r) { return r->gap <= 1.5 * min_gap + 0.02 * tol_; };
      const std::pair<int, const PairReading*>* best = nullptr;
      for (const auto& e : nb)
        if (tight(e.second) && (!best || link_volume(e.first) > link_volume(best->first) ||
                                (link_volume(e.first) == link_volume(best->first) && link_name(e.first) < link_name(best->first))))
          best = &e;
      const std::string pin = info_[static_cast<std::size_t>(link)].name;
      const std::string into = link_name(best->first);
      std::ostringstream why;
      why << "all its contacts are coaxial and reach " << nb.size() << " links; it fits " << into << " tightest (median surface gap "
          << best->second->gap << ")";
      m.merged.push_back({pin, into, why.str()});
      for (const auto& e : nb)
        if (e.first != best->first && tight(e.second)) clamp_links_.insert(e.first);
      uf_.unite(link, best->first);
      return true;
    }
    return false;
  }

  // ---- links held by a face only ----------------------------------------------------------------

  // The root of each group of touching links: a --base part's link, else the largest by volume.
  std::map<int, int> roots_by_group(std::map<std::pair<int, int>, PairReading>& rs, UnionFind& groups) {
    std::map<int, int> root;
    for (int l = 0; l < static_cast<int>(info_.size()); ++l) {
      if (uf_.find(l) != l) continue;
      const int g = groups.find(l);
      auto it = root.find(g);
      if (it == root.end()) {
        root[g] = l;
        continue;
      }
      const int cur = it->second;
      if (base_.count(cur)) continue;
      const double v = link_volume(l), vc = link_volume(cur);
      if (base_.count(l) || v > vc || (v == vc && link_name(l) < link_name(cur))) it->second = l;
    }
    (void)rs;
    return root;
  }

  // A link that no joint reaches from its root but that lies on a reached link with a face (a stop
  // reading: one plane, no axis) is fastened to it: a part held only by a face is bolted there (a
  // gripper's bar on the gripper). The largest such face goes first, one at a time, as each changes
  // what the next can reach. Links with a joint of their own keep their faces as stops.
  bool fasten_floating(Model& m) {
    auto& rs = readings();
    UnionFind groups(info_.size());
    for (const auto& [k, r] : rs) groups.unite(k.first, k.second);
    const auto roots = roots_by_group(rs, groups);
    std::set<int> reached;
    std::vector<int> queue;
    for (const auto& [g, r] : roots) reached.insert(r), queue.push_back(r);
    for (std::size_t qi = 0; qi < queue.size(); ++qi)
      for (const auto& [k, r] : rs) {
        if (!is_joint(r.type) || (k.first != queue[qi] && k.second != queue[qi])) continue;
        const int other = k.first == queue[qi] ? k.second : k.first;
        if (reached.insert(other).second) queue.push_back(other);
      }
    const PairReading* best = nullptr;
    std::pair<int, int> best_key;
    for (const auto& [k, r] : rs) {
      if (r.type != Outcome::Stop || reached.count(k.first) == reached.count(k.second)) continue;
      if (!best || r.area > best->area) best = &r, best_key = k;
    }
    if (!best) return false;
    const int floating = reached.count(best_key.first) ? best_key.second : best_key.first;
    const int onto = floating == best_key.first ? best_key.second : best_key.first;
    std::ostringstream why;
    why << "no joint reaches it; it lies on " << link_name(onto) << " with one flat face (area " << best->area
        << ") that defines no axis: read as fastened there";
    m.merged.push_back({link_name(floating), link_name(onto), why.str()});
    uf_.unite(floating, onto);
    return true;
  }

  // ---- the model ---------------------------------------------------------------------------------
  void build_model(Model& m, std::vector<std::string>& warnings) {
    auto& rs = readings();
    std::vector<int> links;
    for (int i = 0; i < static_cast<int>(info_.size()); ++i)
      if (uf_.find(i) == i) links.push_back(i);
    std::map<int, std::string> names;
    for (int l : links) names[l] = link_name(l);
    std::set<int> touched;
    for (const auto& [k, c] : contacts_) touched.insert(k.first), touched.insert(k.second);
    // Not touching, or sunk into another part with no contact that faces: say which, and guess nothing.
    std::set<int> sunk_pair;
    for (int i = 0; i < static_cast<int>(info_.size()); ++i) {
      if (touched.count(i)) continue;
      int into = -1;
      double share = 0;
      for (int j = 0; j < static_cast<int>(info_.size()); ++j)
        if (j != i) {
          const double s = g_.inside_share(i, j, kPressDepthTolerances * tol_);
          if (s > share) share = s, into = j;
        }
      if (into < 0 || share < 0.2) continue;
      std::ostringstream why;
      why << "lies inside " << info_[static_cast<std::size_t>(into)].name << " (" << static_cast<int>(std::lround(100 * share))
          << " % of its surface deeper than " << kPressDepthTolerances << " tolerances) with no contact that faces: not read; check its pose";
      m.unresolved.push_back({{info_[static_cast<std::size_t>(i)].name, info_[static_cast<std::size_t>(into)].name}, why.str()});
      warnings.push_back("part " + info_[static_cast<std::size_t>(i)].name + " " + why.str());
      sunk_pair.insert(i);
      sunk_pair.insert(into);
    }
    for (int i = 0; i < static_cast<int>(info_.size()); ++i)
      if (!touched.count(i) && !sunk_pair.count(i)) m.isolated.push_back(info_[static_cast<std::size_t>(i)].name);

    // Groups of touching links, each with its root.
    UnionFind groups(info_.size());
    for (const auto& [k, r] : rs) groups.unite(k.first, k.second);
    std::map<int, std::vector<int>> members;
    for (int l : links) members[groups.find(l)].push_back(l);
    struct Group { int root; double volume; std::vector<int> links; };
    std::vector<Group> gs;
    for (auto& [g, ls] : members) {
      int root = -1;
      for (int l : ls)
        if (base_.count(l)) root = l;
      if (root < 0)
        for (int l : ls) {
          const double v = link_volume(l);
          if (root < 0 || v > link_volume(root) || (v == link_volume(root) && names[l] < names[root])) root = l;
        }
      gs.push_back({root, link_volume(root), ls});
    }
    std::sort(gs.begin(), gs.end(), [&](const Group& x, const Group& y) {
      return x.volume > y.volume || (x.volume == y.volume && names[x.root] < names[y.root]);
    });

    for (const auto& g : gs) {
      m.roots.push_back(names[g.root]);
      // Spanning tree over joints, breadth first from the root.
      std::set<int> seen{g.root};
      std::vector<int> queue{g.root};
      for (std::size_t qi = 0; qi < queue.size(); ++qi) {
        const int here = queue[qi];
        for (const auto& [k, r] : rs) {
          if (k.first != here && k.second != here) continue;
          const int other = k.first == here ? k.second : k.first;
          const bool joint = is_joint(r.type);
          if (!joint) continue;
          if (seen.count(other)) continue;  // a second path to a link: reported as a loop below
          seen.insert(other);
          queue.push_back(other);
          m.joints.push_back(joint_of(here, other, r, k.first == here, names));
          const bool child_is_a = k.first == other;
          sweeps_.push_back({m.joints.size() - 1, other, here, child_is_a ? &r.contact_a : &r.contact_b, child_is_a ? &r.contact_b : &r.contact_a});
        }
      }
      // Joint edges not in the tree close loops.
      for (const auto& [k, r] : rs) {
        if (!seen.count(k.first) || !seen.count(k.second)) continue;
        const bool joint = is_joint(r.type);
        if (!joint) continue;
        const std::string pa = names[k.first], pb = names[k.second];
        bool in_tree = false;
        for (const auto& j : m.joints) in_tree |= (j.parent == pa && j.child == pb) || (j.parent == pb && j.child == pa);
        if (!in_tree) m.loops.push_back({{pa, pb}, "a " + std::string(to_string(r.type)) + " contact between links already joined through others: closed loop"});
      }
      for (int l : g.links)
        if (!seen.count(l)) {
          m.unresolved.push_back({{names[l]}, "no joint reaches this link from its root; it touches its group only through stops or unreadable contacts"});
          warnings.push_back("link " + names[l] + " is not joined to its root " + names[g.root]);
        }
    }
    for (int l : links) {
      ModelLink ml{names[l], {}};
      for (int p : parts_of(l)) ml.parts.push_back(info_[static_cast<std::size_t>(p)].name);
      m.links.push_back(ml);
    }
    for (const auto& [k, r] : rs) {
      const std::vector<std::string> parts{info_[static_cast<std::size_t>(r.part_a)].name, info_[static_cast<std::size_t>(r.part_b)].name};
      if (r.type == Outcome::Stop) m.stops.push_back({parts, r.reason});
      if (r.type == Outcome::Unresolved) {
        m.unresolved.push_back({parts, r.reason});
        warnings.push_back("contact " + parts[0] + " / " + parts[1] + ": " + r.reason);
      }
    }
  }

  ModelJoint joint_of(int parent, int child, const PairReading& r, bool parent_is_a, std::map<int, std::string>& names) {
    ModelJoint j;
    j.parent = names[parent];
    j.child = names[child];
    j.name = j.parent + "__" + j.child;
    j.type = joint_type(r.type);
    j.point = r.point;
    j.direction = r.direction;
    // Trial motions moved link a; seen from the child moving, the signs flip when the child is b.
    const bool sp = parent_is_a ? r.slide_neg : r.slide_pos, sn = parent_is_a ? r.slide_pos : r.slide_neg;
    const bool tp = parent_is_a ? r.turn_neg : r.turn_pos, tn = parent_is_a ? r.turn_pos : r.turn_neg;
    auto one_way = [](bool pos_blocked, bool neg_blocked) -> std::optional<Limits> {
      if (pos_blocked == neg_blocked) return std::nullopt;
      Limits l;
      if (pos_blocked) l.upper = 0.0;
      else l.lower = 0.0;
      return l;
    };
    if (r.type == Outcome::Revolute) j.limits = one_way(tp, tn);
    if (r.type == Outcome::Prismatic) j.limits = one_way(sp, sn);
    if (r.type == Outcome::Cylindrical) {
      j.limits = one_way(sp, sn);
      j.turn_limits = one_way(tp, tn);
    }
    const int pc = parent_is_a ? r.part_a : r.part_b, cc = parent_is_a ? r.part_b : r.part_a;
    j.contact_parts = {info_[static_cast<std::size_t>(pc)].name, info_[static_cast<std::size_t>(cc)].name};
    j.contact_triangles = parent_is_a ? std::array<long, 2>{r.tris_a, r.tris_b} : std::array<long, 2>{r.tris_b, r.tris_a};
    j.contact_points = info_[static_cast<std::size_t>(pc)].points >= 0;
    j.contact_area = r.area;
    j.surface = r.surface;
    j.radius = r.radius;
    j.rms = r.rms;
    j.direction_sigma_deg = r.sigma_deg;
    j.reason = r.reason;
    j.axis_cue = r.cue;
    j.cue_agreement_deg = r.cue_agreement_deg;
    if (r.needs_check) {
      j.needs_check = true;
      j.reason += " (read from one ring alone)";
    }
    if (clamp_links_.count(parent) || clamp_links_.count(child)) {
      j.needs_check = true;
      j.reason += "; read through a merged pin that fits this link as tightly as its own (a clamp or press fit?)";
    }
    return j;
  }

  // ---- limits ------------------------------------------------------------------------------------
  struct SweepInput {
    std::size_t joint;                                // index in the model's joints
    int child, parent;                                // links
    const std::vector<Eigen::Vector3d>* child_contact;  // the contact's samples on the child's side
    const std::vector<Eigen::Vector3d>* parent_contact;
  };

  // Positions of every element of a part (cached), for lever arms and thicknesses.
  const OrientedPoints& all_samples(int part) {
    auto it = all_samples_.find(part);
    if (it != all_samples_.end()) return it->second;
    const PartInfo& pi = info_[static_cast<std::size_t>(part)];
    const long n = pi.triangles >= 0 ? pi.triangles : pi.points;
    std::vector<std::int32_t> elems(static_cast<std::size_t>(std::max(0L, n)));
    std::iota(elems.begin(), elems.end(), 0);
    return all_samples_.emplace(part, g_.samples(part, elems)).first->second;
  }

  // How far along d the surface that slides on the contact reaches on one side: the samples of the side's
  // parts that lie on the contact's cross-section (within the tolerance of a contact sample's position
  // across d) and face across d. A bar longer than its channel slides on its whole length.
  std::pair<double, double> sliding_extent(const std::vector<int>& parts, const std::vector<Eigen::Vector3d>& contact,
                                           const Eigen::Vector3d& d) {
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
      const OrientedPoints& s = all_samples(p);
      for (std::size_t i = 0; i < s.size(); ++i) {
        if (std::abs(s.n[i].dot(d)) > 0.1) continue;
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

  // A part's bounding box (cached).
  const Eigen::AlignedBox3d& part_box(int part) {
    auto it = part_box_.find(part);
    if (it != part_box_.end()) return it->second;
    Eigen::AlignedBox3d b;
    for (const auto& x : all_samples(part).p) b.extend(x);
    return part_box_.emplace(part, b).first->second;
  }

  // The smallest extent of a part's principal box: how thin a wall of it can be at most.
  double thickness(int part) {
    auto it = thickness_.find(part);
    if (it != thickness_.end()) return it->second;
    const auto& xs = all_samples(part).p;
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

  // Every joint's motion swept both ways (MODEL.md "limits"): the child link and everything beyond it move,
  // every other part is an obstacle.
  void sweep_limits(Model& m) {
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
      for (int p : pl.moving)
        for (const auto& x : all_samples(p).p) pl.rmax = std::max(pl.rmax, line_distance(j.point, j.direction, x));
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
        for (int p : pl.moving)
          for (const auto& x : all_samples(p).p) u_lo = std::min(u_lo, (x - j.point).dot(d)), u_hi = std::max(u_hi, (x - j.point).dot(d));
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
        so.tolerance = tol_;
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
          const detail::SweepSide side = detail::sweep(g_, pl.moving, pl.obstacles, mo, sign, so, names);
          sweep_log_.push_back({j.name, turn, sign, side.queries, side.limit.has_value()});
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

  Geometry& g_;
  ExtractOptions opt_;
  std::vector<SweepInput> sweeps_;
  std::map<int, OrientedPoints> all_samples_;
  std::map<int, double> thickness_;
  std::map<int, Eigen::AlignedBox3d> part_box_;
  std::vector<ExtractResult::Sweep> sweep_log_;
  std::vector<PartInfo> info_;
  UnionFind uf_;
  double tol_ = 0;
  std::map<std::string, int> by_name_;
  std::vector<double> volume_;
  std::set<int> base_;
  std::set<int> clamp_links_;
  std::map<std::pair<int, int>, Contact> contacts_;
  std::map<std::string, PairReading> cache_;
  std::map<std::pair<int, int>, PairReading> current_;
};

}  // namespace

ExtractResult extract(Geometry& g, const ExtractOptions& opt) {
  if (opt.step_tolerances <= 1) throw UsageError("trial-motion step must exceed the tolerance");
  return Extractor(g, opt).run();
}

ExtractResult extract(const Assembly& a, const ExtractOptions& opt) {
  if (opt.step_tolerances <= 1) throw UsageError("trial-motion step must exceed the tolerance");
  const auto g = mesh_geometry(a, opt.backend);
  return Extractor(*g, opt).run();
}

}  // namespace kx::fit
