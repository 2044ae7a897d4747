// Reading one pair of links: smooth patches, the cues they give (a cylinder, flat rings, face groups),
// the trial motions and what they decide (MODEL.md, "Reading the geometry").
#include "extractor.h"

#include "brep_cues.h"
#include "kx/core/parallel.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <array>
#include <numbers>

namespace kx::fit::detail {

namespace {

// Positions in lexicographic order (x, then y, then z): equal positions end up next to each other.
bool position_less(const Eigen::Vector3d& x, const Eigen::Vector3d& y) { return std::tie(x.x(), x.y(), x.z()) < std::tie(y.x(), y.y(), y.z()); }

// The connected pieces of `set` (positions into nb) over nb's edges among them.
std::vector<std::vector<std::size_t>> components(const std::vector<std::size_t>& set, const std::vector<std::vector<std::size_t>>& nb,
                                                 std::vector<std::uint8_t>& mark) {
  for (std::size_t i : set) mark[i] = 1;
  std::vector<std::vector<std::size_t>> out;
  for (std::size_t s : set) {
    if (mark[s] != 1) continue;
    std::vector<std::size_t> piece, stack{s};
    mark[s] = 2;
    while (!stack.empty()) {
      const std::size_t i = stack.back();
      stack.pop_back();
      piece.push_back(i);
      for (std::size_t j : nb[i])
        if (mark[j] == 1) mark[j] = 2, stack.push_back(j);
    }
    out.push_back(std::move(piece));
  }
  for (std::size_t i : set) mark[i] = 0;
  return out;
}

// A region of noisy normals that reads as no one surface (the normals of a cloud's edges blend its faces
// gradually, so region growing walks across the edge) taken apart on the Gauss map: planes first, each a peak
// of the normals (within a cone of three times the normals' noise, three times the weight of the ring of
// the same width around it), then great circles (the normals of a cylinder or cone: the axis the cross
// product of two of them), as long as each holds a twentieth of the region. Each surface's connected pieces
// are the new regions, and so are those of what is left. The candidates are drawn from evenly spaced
// points, so the answer does not depend on a random seed.
std::vector<std::vector<std::size_t>> split_by_gauss_map(const std::vector<std::size_t>& region, const std::vector<Eigen::Vector3d>& nrm,
                                                         const std::vector<double>& w, const std::vector<std::vector<std::size_t>>& nb,
                                                         double noise, std::vector<std::uint8_t>& mark) {
  const double cone = std::max(3 * std::sqrt(noise), 3 * kRadPerDeg);
  const double cos1 = std::cos(cone), cos2 = std::cos(2 * cone), sin1 = std::sin(cone);
  const double cos_take = std::cos(1.5 * cone), sin_take = std::sin(1.5 * cone);
  double total = 0;
  for (std::size_t i : region) total += w[i];
  std::vector<std::size_t> rest = region;
  std::vector<std::vector<std::size_t>> out;
  for (int model = 0; model < 6 && rest.size() >= 20; ++model) {
    const std::size_t stride = std::max<std::size_t>(1, rest.size() / 4096);
    const std::size_t nseed = std::min<std::size_t>(64, rest.size());
    auto seed = [&](std::size_t k) { return rest[k * rest.size() / nseed]; };
    // Planes: the seed normal whose cone holds the most, refined to its members' mean.
    double best_cap = 0;
    Eigen::Vector3d plane = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < nseed; ++k) {
      Eigen::Vector3d u = nrm[seed(k)];
      double cap = 0, ring = 0;
      for (int round = 0; round < 3; ++round) {
        Eigen::Vector3d m = Eigen::Vector3d::Zero();
        cap = ring = 0;
        for (std::size_t j = 0; j < rest.size(); j += stride) {
          const double c = nrm[rest[j]].dot(u);
          if (c >= cos1) cap += w[rest[j]], m += w[rest[j]] * nrm[rest[j]];
          else if (c >= cos2) ring += w[rest[j]];
        }
        if (m.norm() == 0) break;
        u = m.normalized();
      }
      if (cap >= 3 * ring && cap > best_cap) best_cap = cap, plane = u;
    }
    std::vector<std::size_t> take;
    if (best_cap > 0)
      for (std::size_t i : rest)
        if (nrm[i].dot(plane) >= cos_take) take.push_back(i);
    double took = 0;
    for (std::size_t i : take) took += w[i];
    if (took < total / 20) {
      // Great circles: the axis square to two seed normals well apart whose band holds the most, refined to
      // the least-squares normal of its members' normals.
      double best_band = 0;
      Eigen::Vector3d axis = Eigen::Vector3d::Zero();
      const std::size_t nc = std::min<std::size_t>(24, nseed);
      for (std::size_t a = 0; a < nc; ++a)
        for (std::size_t b = a + 1; b < nc; ++b) {
          Eigen::Vector3d e = nrm[seed(a * nseed / nc)].cross(nrm[seed(b * nseed / nc)]);
          if (e.norm() < std::sin(20 * kRadPerDeg)) continue;
          e.normalize();
          double band = 0;
          for (int round = 0; round < 2; ++round) {
            Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
            band = 0;
            for (std::size_t j = 0; j < rest.size(); j += stride)
              if (std::abs(nrm[rest[j]].dot(e)) <= sin1) band += w[rest[j]], M += w[rest[j]] * nrm[rest[j]] * nrm[rest[j]].transpose();
            if (round == 0) e = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(M).eigenvectors().col(0);
          }
          if (band > best_band) best_band = band, axis = e;
        }
      take.clear();
      took = 0;
      if (best_band > 0)
        for (std::size_t i : rest)
          if (std::abs(nrm[i].dot(axis)) <= sin_take) take.push_back(i), took += w[i];
      if (took < total / 20) break;
    }
    for (auto& piece : components(take, nb, mark)) out.push_back(std::move(piece));
    for (std::size_t i : take) mark[i] = 3;
    std::vector<std::size_t> left;
    for (std::size_t i : rest)
      if (mark[i] != 3) left.push_back(i);
    for (std::size_t i : take) mark[i] = 0;
    rest = std::move(left);
  }
  for (auto& piece : components(rest, nb, mark)) out.push_back(std::move(piece));
  return out;
}

}  // namespace

std::vector<Patch> Extractor::patches(int part, const std::vector<std::int32_t>& elems, double* sagitta) {
  // Region growing over neighbouring elements, while their normals stay within patch_angle.
  const double cos_limit = std::cos(opt_.patch_angle_deg * kRadPerDeg);
  const auto nb = g_.adjacency(part, elems);
  std::vector<Eigen::Vector3d> nrm(elems.size());
  for (std::size_t i = 0; i < elems.size(); ++i) nrm[i] = g_.normal(part, elems[i]);
  GaussMapOptions go;
  go.normal_noise = g_.normal_noise(part);
  std::vector<int> label(elems.size(), -1);
  std::vector<std::vector<std::size_t>> regions;
  for (std::size_t s = 0; s < elems.size(); ++s) {
    if (label[s] >= 0) continue;
    std::vector<std::size_t> region, stack{s};
    label[s] = static_cast<int>(regions.size());
    while (!stack.empty()) {
      const std::size_t i = stack.back();
      stack.pop_back();
      region.push_back(i);
      for (std::size_t j : nb[i])
        if (label[j] < 0 && nrm[i].dot(nrm[j]) >= cos_limit) {
          label[j] = label[s];
          stack.push_back(j);
        }
    }
    regions.push_back(std::move(region));
  }
  auto make = [&](const std::vector<std::size_t>& region) {
    Patch pt;
    pt.part = part;
    for (std::size_t i : region) pt.elems.push_back(elems[i]);
    std::sort(pt.elems.begin(), pt.elems.end());
    pt.samples = g_.samples(part, pt.elems);
    pt.area = g_.area(part, pt.elems);
    pt.gauss = gauss_map(pt.samples, go);
    return pt;
  };
  std::vector<Patch> out;
  auto keep = [&](Patch&& pt) {
    if (sagitta) {
      *sagitta = std::max(*sagitta, chord_sagitta(pt));
      pt.samples = OrientedPoints{};
      pt.sampled = false;
    }
    out.push_back(std::move(pt));
  };
  std::vector<double> w;
  std::vector<std::uint8_t> mark;
  for (const auto& region : regions) {
    Patch pt = make(region);
    // Noisy normals (a cloud's) only: a mesh's region stops at its edges, and one that reads as no surface is
    // one. A cloud's region may read as a cylinder and be faces in several directions round one line (a
    // channel's floor and walls): their normals lie on a great circle too, as peaks of it.
    const bool one = pt.gauss.kind == SurfaceKind::Plane || pt.gauss.kind == SurfaceKind::Sphere;
    if (one || go.normal_noise <= 0 || region.size() < 40) {
      keep(std::move(pt));
      continue;
    }
    if (w.empty()) {
      w.resize(elems.size());
      mark.assign(elems.size(), 0);
      for (std::size_t i = 0; i < elems.size(); ++i) w[i] = g_.area(part, {elems[i]});
    }
    const auto pieces = split_by_gauss_map(region, nrm, w, nb, go.normal_noise, mark);
    if (pieces.size() <= 1) {
      keep(std::move(pt));
      continue;
    }
    for (const auto& piece : pieces) keep(make(piece));
  }
  return out;
}

double Extractor::surface_gap(const std::vector<const Contact*>& cs) {
  // The median of every on-surface sample's signed distance to the other side (negative inside it: an
  // interference), each counted as often as it is a sample. A vertex is a sample of every triangle round
  // it: within a block of elements its distance is looked up once and kept with how often it counts, so
  // that no copy of all the samples is held.
  std::vector<std::pair<double, std::size_t>> d;  // (distance, how many samples lie there)
  std::size_t total = 0;
  std::vector<Eigen::Vector3d> at;
  std::vector<std::size_t> count;
  std::vector<double> dist;
  for (const Contact* c : cs)
    for (int side = 0; side < 2; ++side) {
      const int from = side ? c->b : c->a, to = side ? c->a : c->b;
      sample_blocks(from, side ? c->elems_b : c->elems_a, [&](const OrientedPoints& s) {
        at.clear();
        for (std::size_t i = 0; i < s.size(); ++i)
          if (s.on_surface.empty() || s.on_surface[i]) at.push_back(s.p[i]);
        std::sort(at.begin(), at.end(), position_less);
        count.clear();
        std::size_t distinct = 0;
        for (std::size_t i = 0; i < at.size(); ++i) {
          if (i > 0 && at[i] == at[i - 1]) {
            ++count.back();
            continue;
          }
          at[distinct++] = at[i];
          count.push_back(1);
        }
        dist.resize(distinct);
        parallel_ranges(distinct, [&](std::size_t lo, std::size_t hi) {
          for (std::size_t k = lo; k < hi; ++k) dist[k] = g_.signed_distance(to, at[k], 2 * tol_);
        }, distinct < 4096 ? 1 : 0);
        for (std::size_t k = 0; k < distinct; ++k) d.emplace_back(dist[k], count[k]);
        total += at.size();
      });
    }
  if (total == 0) return 0;
  // The sample of rank total / 2 among all of them in order of distance.
  std::sort(d.begin(), d.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  std::size_t below = 0;
  for (const auto& [x, n] : d) {
    if (below + n > total / 2) return x;
    below += n;
  }
  return d.back().first;
}

Eigen::Vector3d Extractor::flat_normal(const Patch& p, double* sd) const {
  if (sd) *sd = INFINITY;
  const OrientedPoints& s = p.samples;
  Eigen::Vector3d n = p.gauss.direction;
  std::vector<char> keep(s.size(), 1);
  for (std::size_t k = 0; k < s.size(); ++k) keep[k] = s.on_surface.empty() || s.on_surface[k];
  for (int round = 0; round < 3; ++round) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    double W = 0;
    for (std::size_t k = 0; k < s.size(); ++k)
      if (keep[k]) c += s.w[k] * s.p[k], W += s.w[k];
    if (!(W > 0)) return p.gauss.direction;
    c /= W;
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    std::size_t used = 0;
    for (std::size_t k = 0; k < s.size(); ++k)
      if (keep[k]) C += s.w[k] * (s.p[k] - c) * (s.p[k] - c).transpose(), ++used;
    if (used < 6) return p.gauss.direction;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    // Collinear samples (a strip one triangle wide) leave the plane undetermined.
    if (es.eigenvalues()[1] <= 1e-6 * es.eigenvalues()[2]) return p.gauss.direction;
    n = es.eigenvectors().col(0);
    if (n.dot(p.gauss.direction) < 0) n = -n;
    if (angle_deg(n, p.gauss.direction) > 10) {
      if (sd) *sd = INFINITY;
      return p.gauss.direction;
    }
    // Its standard deviation (radians, the worse tilt): the rms distance off the plane over the spread
    // across it, over the square root of the samples.
    if (sd) *sd = std::sqrt(std::max(0.0, es.eigenvalues()[0]) / (es.eigenvalues()[1] * static_cast<double>(used)));
    bool changed = false;
    for (std::size_t k = 0; k < s.size(); ++k) {
      const bool on = (s.on_surface.empty() || s.on_surface[k]) && std::abs((s.p[k] - c).dot(n)) <= tol_;
      changed |= static_cast<bool>(keep[k]) != on;
      keep[k] = on;
    }
    if (!changed) break;
  }
  return n;
}

namespace {

// How many of the 18 sectors of 20 degrees about a circle's centre hold one of its inliers (points within
// the fit's loss scale of it).
int sectors_filled(const std::vector<Eigen::Vector3d>& pts, const CircleFit& c) {
  const Eigen::Vector3d n = c.normal.normalized(), u = n.unitOrthogonal(), v = n.cross(u);
  std::array<bool, 18> hit{};
  for (const auto& q : pts) {
    const Eigen::Vector3d d = q - c.centre;
    const double x = d.dot(u), y = d.dot(v);
    if (std::abs(std::hypot(x, y) - c.radius) > c.loss_scale) continue;
    const double a = std::atan2(y, x) + std::numbers::pi;
    hit[static_cast<std::size_t>(std::min(17.0, a / (2 * std::numbers::pi) * 18))] = true;
  }
  return static_cast<int>(std::count(hit.begin(), hit.end(), true));
}

}  // namespace

std::vector<Extractor::RingFit> Extractor::rings(const std::vector<const Patch*>& planes) {
  std::vector<RingFit> found, by_sectors;
  // The circles on boundary points pts of a face made of `faces` (one patch, or patches of one plane):
  // rims by their share of the points into found, by their sectors into by_sectors.
  auto circles_on = [&](const std::vector<Eigen::Vector3d>& pts, const std::vector<const Patch*>& faces, const Eigen::Vector3d& normal,
                        double normal_sd, bool noisy, std::vector<RingFit>& by_share_out, std::vector<RingFit>& by_sectors_out) {
    if (pts.size() < 12) return;
    // A rim: a circle most of the way round (a slot or a flat may break it; the rounded end of a
    // bar, half a circle, is not a rim), on a good part of its loop.
    // Circles over less (down to half) only corroborate a rim on the same axis.
    std::vector<CircleFit> cs;
    for (const CircleFit& c : find_circles(pts, normal, tol_, 12, 4)) {
      // Measured points scatter across a rim by about their noise and spacing: there the rms may reach half
      // the tolerance (which is at least four times the noise and half the spacing), but such a circle
      // counts only with another on the loop about the same centre (the two rims of an annulus).
      const double rms_max = std::max(0.02 * c.radius, noisy ? 0.5 * tol_ : 0.0);
      if (!(c.radius < 3 * tol_ || c.rms > rms_max || c.arc_deg < opt_.rules.circle_arc_deg)) cs.push_back(c);
    }
    // Circles about the same centre (in the plane, within twice the tolerance) with radii apart.
    auto concentric = [&](const CircleFit& a, const CircleFit& b) {
      const Eigen::Vector3d d = b.centre - a.centre;
      return &a != &b && std::abs(a.radius - b.radius) > 4 * tol_ && (d - d.dot(normal) * normal).norm() <= 2 * tol_;
    };
    for (const CircleFit& c : cs) {
      if (c.rms > 0.02 * c.radius && std::none_of(cs.begin(), cs.end(), [&](const CircleFit& o) { return concentric(c, o); })) continue;
      // On a good part of its loop; or, for measured points, whose outline loops run together where a
      // screw hole or a gap lies near the rim, along most of the circle itself: its inliers in at least
      // 13 of its 18 sectors of 20 degrees (a rounded rectangle's corners fill a few of them). Circles
      // admitted that way count only where no loop gives a rim by its share.
      // For measured points a loop may also run round both rims of an annulus (too few points between
      // them to part the loops): the share is then that of the circles on it that share the centre (in
      // the plane, within twice the tolerance), each of them most of the way round.
      double share = c.inliers;
      if (noisy)
        for (const CircleFit& o : cs)
          if (concentric(c, o)) share += o.inliers;
      const bool by_share = share >= 0.3 * static_cast<double>(pts.size());
      if (!by_share && !(noisy && sectors_filled(pts, c) >= 13)) continue;
      // Which side of it the face lies on: inside, it is the face's rim; outside, a hole in it, which
      // bears like a rim only where the face lies all round it (a washer, a two-armed horn about its
      // hub: the face's centroid on the axis), not beside it (a servo case on its bracket around the
      // bracket's opening for the horn).
      double in = 0, w = 0, reach = 0;
      Eigen::Vector3d mid = Eigen::Vector3d::Zero();
      for (const Patch* p : faces)
        for (std::size_t k = 0; k < p->samples.size(); ++k) {
          const Eigen::Vector3d v = p->samples.p[k] - c.centre;
          const double rho = (v - v.dot(normal) * normal).norm();
          w += p->samples.w[k];
          mid += p->samples.w[k] * (v - v.dot(normal) * normal);
          reach = std::max(reach, rho);
          if (rho <= c.radius + 2 * tol_) in += p->samples.w[k];
        }
      const bool outer = w > 0 && in >= opt_.rules.rim_inside_share * w;
      const bool around = w > 0 && (mid / w).norm() <= opt_.rules.ring_centring * reach;
      (by_share ? by_share_out : by_sectors_out)
          .push_back({c.centre, canonical(normal), c.radius, c.rms, c.arc_deg, outer || around, normal_sd,
                      c.inliers > 0 ? c.rms * std::sqrt(2.0 / c.inliers) : INFINITY});
    }
  };
  struct Face {
    const Patch* p;
    bool noisy;
    Eigen::Vector3d normal;
    double normal_sd;
    std::vector<std::vector<Eigen::Vector3d>> loops;
  };
  std::vector<Face> faces;
  for (const Patch* p : planes) {
    const bool noisy = g_.normal_noise(p->part) > 0;
    double normal_sd = INFINITY;
    const Eigen::Vector3d normal = flat_normal(*p, &normal_sd);
    faces.push_back({p, noisy, normal, normal_sd, g_.outline(p->part, p->elems, normal)});
  }
  // Whether face j lies in face i's plane: the same part, normals within 2 degrees, j's first point within
  // twice the tolerance of i's plane (as the faces' normals stand when asked).
  auto same_plane = [&](std::size_t i, std::size_t j) {
    const Face& f = faces[j];
    const Eigen::Vector3d n = faces[i].normal, o = faces[i].p->samples.p.empty() ? Eigen::Vector3d::Zero() : faces[i].p->samples.p.front();
    return f.p->part == faces[i].p->part && f.normal.dot(n) >= std::cos(2 * std::numbers::pi / 180) && !f.p->samples.p.empty() &&
           std::abs((f.p->samples.p.front() - o).dot(n)) <= 2 * tol_;
  };
  // The face a patch is part of: itself; for measured points, the patches of its plane on its part (points
  // thinned to a contact break a face up, and a piece round a screw hole would bear like a washer).
  auto one_plane_with = [&](std::size_t i) {
    std::vector<const Patch*> group{faces[i].p};
    if (!faces[i].noisy || faces[i].p->samples.p.empty()) return group;
    for (std::size_t j = 0; j < faces.size(); ++j)
      if (j != i && same_plane(i, j)) group.push_back(faces[j].p);
    return group;
  };
  std::vector<std::vector<const Patch*>> face_of(faces.size());
  for (std::size_t i = 0; i < faces.size(); ++i) face_of[i] = one_plane_with(i);
  // A measured face's plane from all its patches' points.
  for (std::size_t i = 0; i < faces.size(); ++i) {
    if (face_of[i].size() < 2) continue;
    Patch whole;
    whole.part = faces[i].p->part;
    whole.gauss = faces[i].p->gauss;
    whole.gauss.direction = faces[i].normal;
    for (const Patch* q : face_of[i]) append(whole.samples, q->samples);
    faces[i].normal = flat_normal(whole, &faces[i].normal_sd);
  }
  for (std::size_t i = 0; i < faces.size(); ++i)
    for (const auto& pts : faces[i].loops) circles_on(pts, face_of[i], faces[i].normal, faces[i].normal_sd, faces[i].noisy, found, by_sectors);
  const double rim_arc = opt_.rules.rim_arc_deg;
  auto bearing_rim = [&](const RingFit& f) { return f.arc_deg >= rim_arc && f.outer; };
  // Where some loop gives one, those that are bearing rims themselves still compete (a measured loop that
  // runs on into a hole's rim leaves the outer rim under its share there, most of the way round).
  if (std::none_of(found.begin(), found.end(), bearing_rim)) found.insert(found.end(), by_sectors.begin(), by_sectors.end());
  else std::copy_if(by_sectors.begin(), by_sectors.end(), std::back_inserter(found), bearing_rim);
  // Measured points thinned to a contact may break one flat face into several patches of one plane (a
  // horn's ring in two halves, each a half circle of its rim): where no patch alone gives a bearing rim,
  // the boundary points of the patches of one plane on one part are read together, as one face's.
  if (std::none_of(found.begin(), found.end(), bearing_rim)) {
    std::vector<char> used(faces.size(), 0);
    for (std::size_t i = 0; i < faces.size(); ++i) {
      if (used[i] || !faces[i].noisy) continue;
      std::vector<const Patch*> group{faces[i].p};
      std::vector<Eigen::Vector3d> pts;
      for (const auto& l : faces[i].loops) pts.insert(pts.end(), l.begin(), l.end());
      for (std::size_t j = i + 1; j < faces.size(); ++j) {
        if (used[j] || !same_plane(i, j)) continue;
        used[j] = 1;
        group.push_back(faces[j].p);
        for (const auto& l : faces[j].loops) pts.insert(pts.end(), l.begin(), l.end());
      }
      if (group.size() < 2) continue;
      std::vector<RingFit> share, sectors;
      circles_on(pts, group, faces[i].normal, faces[i].normal_sd, true, share, sectors);
      found.insert(found.end(), share.begin(), share.end());
      found.insert(found.end(), sectors.begin(), sectors.end());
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
  // A ring bears where some rim bounds its face from outside (a bearing ring's edge) or from inside with
  // the face all round it. Rims of holes beside which a face lies only (a screw hole, the opening for a
  // servo's horn in the bracket its case lies on) make no ring; once there is one, every rim competes
  // for the axis (the best-supported one may be the edge of the hole that the ring turns in).
  const bool bears = std::any_of(found.begin(), found.end(), bearing_rim);
  std::vector<RingFit> best;
  if (!bears) return best;
  for (auto& g : groups) {
    const bool rim = std::any_of(g.begin(), g.end(), [&](const RingFit& f) { return f.arc_deg >= rim_arc; });
    if (rim && (best.empty() || support(g) > support(best))) best = g;
  }
  std::sort(best.begin(), best.end(), [](const RingFit& x, const RingFit& y) {
    return x.arc_deg * x.radius > y.arc_deg * y.radius;
  });
  return best;
}

std::array<std::vector<Patch>, 2>& Extractor::patch_entry(const Contact& c) {
  const std::pair<int, int> key{c.a, c.b};
  auto it = patch_cache_.find(key);
  if (it == patch_cache_.end()) it = patch_cache_.emplace(key, std::array<std::vector<Patch>, 2>{patches(c.a, c.elems_a), patches(c.b, c.elems_b)}).first;
  return it->second;
}

const std::array<std::vector<Patch>, 2>& Extractor::contact_patches(const Contact& c) {
  auto& sides = patch_entry(c);
  // The same samples as the patches were made from: the geometry's samples are a function of the part
  // and the elements.
  for (auto& side : sides)
    for (Patch& p : side)
      if (!p.sampled) {
        p.samples = g_.samples(p.part, p.elems);
        p.sampled = true;
      }
  return sides;
}

void Extractor::release_patch_samples() {
  for (auto& [key, sides] : patch_cache_)
    for (auto& side : sides)
      for (Patch& p : side)
        if (p.sampled) {
          p.samples = OrientedPoints{};
          p.sampled = false;
        }
}

double Extractor::chord_sagitta(const Patch& p) {
  if (p.gauss.kind != SurfaceKind::Cylinder || p.samples.on_surface.empty()) return 0;
  const Eigen::Vector3d d = p.gauss.direction.normalized();
  Eigen::Vector3d u = d.unitOrthogonal(), v = d.cross(u);
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  const Eigen::Vector3d o = p.samples.p.front();
  std::size_t corners = 0;
  for (std::size_t k = 0; k < p.samples.size(); ++k) {
    if (!p.samples.on_surface[k]) continue;
    const Eigen::Vector3d q = p.samples.p[k] - o;
    const double x = q.dot(u), y = q.dot(v);
    const Eigen::Vector3d row(x, y, 1);
    AtA += row * row.transpose();
    Atb -= row * (x * x + y * y);
    ++corners;
  }
  if (corners < 6 || std::abs(AtA.determinant()) < 1e-300) return 0;
  const Eigen::Vector3d D = AtA.ldlt().solve(Atb);
  const double cx = -D[0] / 2, cy = -D[1] / 2, rr = cx * cx + cy * cy - D[2];
  if (!(rr > 0)) return 0;
  const double r = std::sqrt(rr);
  std::vector<double> sag;
  for (std::size_t k = 0; k < p.samples.size(); ++k) {
    if (p.samples.on_surface[k]) continue;
    const Eigen::Vector3d q = p.samples.p[k] - o;
    const double x = q.dot(u) - cx, y = q.dot(v) - cy;
    sag.push_back(std::abs(r - std::hypot(x, y)) / 0.89);
  }
  if (sag.empty()) return 0;
  const std::size_t at = std::min(sag.size() - 1, static_cast<std::size_t>(0.9 * static_cast<double>(sag.size())));
  std::nth_element(sag.begin(), sag.begin() + static_cast<long>(at), sag.end());
  return std::min(sag[at], 0.05 * r);  // a patch that is no cylinder says nothing
}

double Extractor::allowance(int part) const {
  auto it = sagitta_.find(part);
  return it == sagitta_.end() ? 0.0 : it->second;
}

double Extractor::allowance(const std::vector<int>& parts) const {
  double e = 0;
  for (int p : parts) e = std::max(e, allowance(p));
  return e;
}

PatchRefs Extractor::counted_patches(const PatchRefs& all, double significant, bool measured) {
  PatchRefs out;
  if (!measured) {
    for (const Patch& p : all)
      if (p.area >= significant) out.emplace_back(p);
    return out;
  }
  // One face's patches: on one part, facing the same way within face_group_deg, their centroids within the
  // tolerance of one plane.
  std::vector<Eigen::Vector3d> centre(all.size(), Eigen::Vector3d::Zero());
  for (std::size_t i = 0; i < all.size(); ++i)
    with_samples(all[i].get(), [&](const OrientedPoints& s) {
      double w = 0;
      for (std::size_t k = 0; k < s.size(); ++k) centre[i] += s.w[k] * s.p[k], w += s.w[k];
      if (w > 0) centre[i] /= w;
    });
  const double same_cos = std::cos(opt_.rules.face_group_deg * kRadPerDeg);
  for (std::size_t i = 0; i < all.size(); ++i) {
    const Patch& p = all[i];
    double face = p.area;
    if (face < significant && p.gauss.kind == SurfaceKind::Plane)
      for (std::size_t j = 0; j < all.size() && face < significant; ++j) {
        const Patch& q = all[j];
        if (j == i || q.part != p.part || q.gauss.kind != SurfaceKind::Plane || q.gauss.direction.dot(p.gauss.direction) < same_cos) continue;
        if (std::abs((centre[j] - centre[i]).dot(p.gauss.direction)) <= tol_) face += q.area;
      }
    if (face >= significant) out.emplace_back(p);
  }
  return out;
}

std::vector<Extractor::SlidingFace> Extractor::sliding_faces(const PatchRefs& counted, int la, const std::vector<int>& A,
                                                            const std::vector<int>& B, const Eigen::Vector3d& d) {
  struct Face { Eigen::Vector3d n; bool cylinder; std::vector<Eigen::Vector3d> a, b; double area = 0; };
  std::vector<Face> faces;
  for (const Patch& p : counted) {
    const bool in_a = uf_.find(p.part) == la;
    const bool cyl = p.gauss.kind == SurfaceKind::Cylinder;
    if (cyl ? angle_deg(p.gauss.direction, d) > 10 : std::abs(p.gauss.direction.dot(d)) > std::sin(opt_.rules.tangential_deg * kRadPerDeg)) continue;
    const Eigen::Vector3d n = cyl ? canonical(p.gauss.direction) : (in_a ? p.gauss.direction : Eigen::Vector3d(-p.gauss.direction));
    std::size_t f = 0;
    for (; f < faces.size(); ++f)
      if (faces[f].cylinder == cyl && faces[f].n.dot(n) > std::cos(10 * kRadPerDeg)) break;
    if (f == faces.size()) faces.push_back({n, cyl, {}, {}, 0});
    auto& to = in_a ? faces[f].a : faces[f].b;
    with_samples(p, [&](const OrientedPoints& s) { to.insert(to.end(), s.p.begin(), s.p.end()); });
    faces[f].area += p.area;
  }
  std::vector<SlidingFace> out;
  for (const Face& f : faces) {
    if (f.a.empty() || f.b.empty()) continue;
    const Eigen::Vector3d na = f.n, nb = -f.n;  // a plane group faces along n from a's side
    const auto [alo, ahi] = sliding_extent(A, f.a, d, f.cylinder ? nullptr : &na);
    const auto [blo, bhi] = sliding_extent(B, f.b, d, f.cylinder ? nullptr : &nb);
    out.push_back({alo, ahi, blo, bhi, f.area});
  }
  return out;
}

double Extractor::contact_travel(const std::vector<SlidingFace>& faces, int sign) {
  std::vector<std::pair<double, double>> ends;  // (travel, area)
  double total = 0;
  for (const SlidingFace& f : faces) {
    ends.push_back({std::max(0.0, sign > 0 ? f.bhi - f.alo : f.ahi - f.blo), f.area});
    total += f.area;
  }
  if (ends.empty()) return 0;
  std::sort(ends.begin(), ends.end());
  double acc = 0;
  for (const auto& [t, w] : ends)
    if ((acc += w) >= 0.5 * total) return t;
  return ends.back().first;
}

std::vector<FaceGroup> Extractor::face_groups(const std::vector<const Patch*>& planes, int la) {
  std::vector<FaceGroup> gs;
  std::vector<Eigen::Vector3d> sum_n, sum_c;
  for (const Patch* p : planes) {
    const Eigen::Vector3d n = uf_.find(p->part) == la ? p->gauss.direction : Eigen::Vector3d(-p->gauss.direction);
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    double w = 0;
    for (std::size_t k = 0; k < p->samples.size(); ++k) c += p->samples.w[k] * p->samples.p[k], w += p->samples.w[k];
    if (w > 0) c /= w;
    std::size_t g = 0;
    for (; g < gs.size(); ++g)
      if (gs[g].normal.dot(n) > std::cos(opt_.rules.face_group_deg * kRadPerDeg)) break;  // facing the same way, not opposite
    if (g == gs.size()) {
      gs.push_back({n, c, 0});
      sum_n.push_back(Eigen::Vector3d::Zero());
      sum_c.push_back(Eigen::Vector3d::Zero());
    }
    sum_n[g] += p->area * n;
    sum_c[g] += p->area * c;
    gs[g].area += p->area;
  }
  double total = 0;
  for (std::size_t g = 0; g < gs.size(); ++g) {
    if (sum_n[g].norm() > 0) gs[g].normal = sum_n[g].normalized();
    if (gs[g].area > 0) gs[g].centroid = sum_c[g] / gs[g].area;
    total += gs[g].area;
  }
  // Slivers (see one_plane in read_pair) meet no face along a line that matters.
  gs.erase(std::remove_if(gs.begin(), gs.end(), [&](const FaceGroup& g) { return g.area < opt_.rules.min_face_share * total; }), gs.end());
  return gs;
}

double Extractor::keep_share_slide(const PatchRefs& counted, const Eigen::Vector3d& d) {
  const double tangential = std::sin(opt_.rules.tangential_deg * kRadPerDeg);
  double keep = 0, total = 0;
  for (const Patch& p : counted) {
    with_samples(p, [&](const OrientedPoints& s) {
      for (std::size_t k = 0; k < s.size(); ++k) {
        total += s.w[k];
        if (std::abs(s.n[k].dot(d)) <= tangential) keep += s.w[k];
      }
    });
  }
  return total > 0 ? keep / total : 0;
}

double Extractor::keep_share_turn(const PatchRefs& counted, const Eigen::Vector3d& point, const Eigen::Vector3d& d) {
  const double tangential = std::sin(opt_.rules.tangential_deg * kRadPerDeg);
  double keep = 0, total = 0;
  for (const Patch& p : counted) {
    with_samples(p, [&](const OrientedPoints& s) {
      for (std::size_t k = 0; k < s.size(); ++k) {
        total += s.w[k];
        const Eigen::Vector3d v = d.cross(s.p[k] - point);
        if (std::abs(s.n[k].dot(v)) <= tangential * v.norm()) keep += s.w[k];
      }
    });
  }
  return total > 0 ? keep / total : 0;
}

Extractor::Probe Extractor::probe(const std::vector<int>& moving, const std::vector<int>& obstacles, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const TrialClock clock(*this);
  Probe pr;
  double excess = -INFINITY;
  for (int p : moving)
    for (int q : obstacles) {
      const double allow = allowance(p) + allowance(q);
      // Whether it goes deeper than counts is the cheaper question; the depth itself is looked up where it
      // does, or where every trial's deepest point is wanted (kinex explain).
      if (!opt_.trial_depths && !g_.penetrates(p, R, t, {q}, tol_ + allow)) continue;
      Eigen::Vector3d at(NAN, NAN, NAN);
      const double d = g_.penetration_increase(p, R, t, {q}, tol_ + allow, &at);
      if (d - allow > excess) {
        excess = d - allow, pr.depth = d, pr.into = q, pr.allowance = allow;
        pr.at.reset();
        if (at.allFinite()) pr.at = at;
      }
      if (excess > tol_) {  // blocked: no need for the deepest point
        pr.blocked = true;
        return pr;
      }
    }
  return pr;
}

std::pair<double, double> Extractor::part_range(int part, const Eigen::Vector3d& d) {
  return reduce_samples(
      part, Range{INFINITY, -INFINITY},
      [&](Range& q, const OrientedPoints& s, std::size_t k) {
        q.first = std::min(q.first, s.p[k].dot(d));
        q.second = std::max(q.second, s.p[k].dot(d));
      },
      widen);
}

double Extractor::part_extent(int part, const Eigen::Vector3d& d) {
  const auto [lo, hi] = part_range(part, d);
  return hi > lo ? hi - lo : 0.0;
}

std::string Extractor::deepest(const std::vector<ExtractResult::Trial>& trials) {
  std::ostringstream s;
  bool first = true;
  for (const auto& t : trials) {
    if (!t.blocked) continue;
    if (!first) s << "; ";
    first = false;
    s << t.motion << (t.sign > 0 ? " +" : " -") << " along (" << fmt3(t.direction) << ") goes " << t.depth << " deeper into " << t.into;
    if (t.at) s << " at (" << fmt3(*t.at) << ")";
  }
  return first ? std::string("no motion tried was free") : s.str();
}

std::string Extractor::fmt3(const Eigen::Vector3d& v) {
  char b[96];
  std::snprintf(b, sizeof b, "%.3f, %.3f, %.3f", v.x(), v.y(), v.z());
  return b;
}

std::shared_ptr<const PairReading::ContactPoints> Extractor::contact_points(int la, const std::vector<const Contact*>& cs) {
  const std::vector<int> A = parts_of(la);
  const std::set<int> side_a(A.begin(), A.end());
  PairReading::ContactPoints cp;
  // A vertex is a sample of every triangle round it: each block's positions once, then all of them once.
  std::vector<Eigen::Vector3d> block;
  for (const Contact* c : cs)
    for (const auto& side : patch_entry(*c))  // their samples made again a block at a time where let go
      for (const Patch& p : side) {
        auto& to = side_a.count(p.part) ? cp.a : cp.b;
        with_samples(p, [&](const OrientedPoints& s) {
          block.assign(s.p.begin(), s.p.end());
          std::sort(block.begin(), block.end(), position_less);
          to.insert(to.end(), block.begin(), std::unique(block.begin(), block.end()));
        });
      }
  for (auto* v : {&cp.a, &cp.b}) {
    std::sort(v->begin(), v->end(), position_less);
    v->erase(std::unique(v->begin(), v->end()), v->end());
    v->shrink_to_fit();
  }
  return std::make_shared<const PairReading::ContactPoints>(std::move(cp));
}

PairReading Extractor::read_pair(int la, int lb, const std::vector<const Contact*>& cs) {
  PairReading r;
  const std::vector<int> A = parts_of(la), B = parts_of(lb);
  r.parts_a = A;
  r.parts_b = B;
  PatchRefs all;  // the contact's patches on both sides (held by the patch cache)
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
    const auto& pc = contact_patches(*c);
    for (const auto& p : pc[a_in_la ? 0 : 1]) all.emplace_back(p);
    for (const auto& p : pc[a_in_la ? 1 : 0]) all.emplace_back(p);
  }
  r.centroid = r.area > 0 ? Eigen::Vector3d(wc / r.area) : wc;
  // Pressed together: where a good share of the contact is interference (faces passed each other by more than
  // the tolerance), the two are fitted into one another and rigid; trial motions from an overlap
  // that deep would say nothing.
  double overlap = 0;
  for (const Contact* c : cs) overlap += c->overlap_area;
  // Coarse curved surfaces poke into each other by up to their chordal errors without being pressed: there
  // the interference counts only deeper than the tolerance plus both parts' sagittas.
  // A vertex of a shaft pokes into a bore's material by at most the bore's sagitta (the bore's chords stand
  // proud of its circle; the shaft's recede), so the larger of the two parts' sagittas is what chords explain;
  // and they explain only strips along the vertices, never most of a contact.
  if (overlap > 0 && overlap >= opt_.rules.pressed_share * r.area && overlap < opt_.rules.pressed_by_chords_share * r.area && allowance(A) + allowance(B) > 0) {
    double deep = 0;
    for (const Contact* c : cs) {
      const double allow = std::max(allowance(c->a), allowance(c->b));
      if (allow <= 0) {
        deep += c->overlap_area;
        continue;
      }
      for (const auto& [i, j] : {std::pair{c->a, c->b}, std::pair{c->b, c->a}}) {
        double area = 0;
        each_sample(i, [&](const OrientedPoints& s, std::size_t k) {
          if (s.on_surface.empty() || !s.on_surface[k]) area += s.w[k];
        });
        deep = std::max(deep, g_.inside_share(i, j, tol_ + allow) * area);
      }
    }
    overlap = std::min(overlap, deep);
  }
  if (overlap > 0 && overlap >= opt_.rules.pressed_share * r.area) {
    std::ostringstream why;
    why << "pressed together: " << overlap << " of the contact's " << r.area << " interferes by more than the tolerance";
    r.type = Outcome::Fixed;
    r.rigid_kind = "press";
    r.reason = why.str();
    r.surface = "mixed";
    return r;
  }

  // Surface kind of the contact: what its significant patches are.
  const double significant = opt_.rules.significant_share * r.area;
  // Measured points (a cloud's): every cue's direction has an uncertainty to weigh it by.
  const bool noisy = g_.normal_noise(r.part_a) > 0 || g_.normal_noise(r.part_b) > 0;
  const PatchRefs counted = counted_patches(all, significant, noisy);
  std::set<std::string> kinds;
  std::vector<const Patch*> cyl, planes;
  for (const Patch& p : counted) {
    kinds.insert(to_string(p.gauss.kind));
    if (p.gauss.kind == SurfaceKind::Cylinder) cyl.push_back(&p);
    if (p.gauss.kind == SurfaceKind::Plane) planes.push_back(&p);
  }
  r.surface = kinds.size() == 1 ? *kinds.begin() : "mixed";
  if (kinds.size() == 2 && kinds.count("cylinder") && kinds.count("plane")) r.surface = "cylinder";  // thrust faces beside a bearing

  // One plane (all plane patches parallel: a face, or the two cheeks of a bracket) and how much of the
  // contact it is.
  // Slivers (a chamfer's edge grazing a face: a direction whose patches hold under min_face_share of the
  // plane area) do not turn one face into faces in several directions; a peg's four narrow sides in a slot
  // do, together.
  bool one_plane = !planes.empty();
  double plane_area = 0;
  for (const Patch* p : planes) plane_area += p->area;
  const Patch* biggest = planes.empty() ? nullptr : *std::max_element(planes.begin(), planes.end(), [](auto x, auto y) { return x->area < y->area; });
  for (const Patch* p : planes) {
    if (angle_deg(p->gauss.direction, biggest->gauss.direction) < opt_.rules.face_group_deg) continue;
    double along = 0;  // the area of the patches lying the way this one does
    for (const Patch* q : planes)
      if (angle_deg(q->gauss.direction, p->gauss.direction) < opt_.rules.face_group_deg) along += q->area;
    one_plane &= along < opt_.rules.min_face_share * plane_area;
  }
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
        // Measured points (a cloud's) place each centre only so well, and the line through two of them
        // tilts by their errors over the distance; the rings' planes give the direction too. Each counts
        // by its inverse variance. (A mesh's rims are polygons on the circle, their centres exact.)
        if (noisy) {
          const double line_sd = std::hypot(rs[ilo].centre_sd, rs[ihi].centre_sd) / d.norm();
          Eigen::Vector3d sum = Eigen::Vector3d::Zero();
          double weight = 0;
          if (line_sd > 0 && std::isfinite(line_sd)) sum += r.direction / (line_sd * line_sd), weight += 1 / (line_sd * line_sd);
          for (std::size_t k : {ilo, ihi})
            if (rs[k].normal_sd > 0 && std::isfinite(rs[k].normal_sd)) {
              const Eigen::Vector3d nk = rs[k].normal.dot(r.direction) < 0 ? Eigen::Vector3d(-rs[k].normal) : rs[k].normal;
              sum += nk / (rs[k].normal_sd * rs[k].normal_sd);
              weight += 1 / (rs[k].normal_sd * rs[k].normal_sd);
            }
          if (sum.norm() > 0) r.direction = canonical(sum.normalized());
          if (weight > 0) r.sigma_deg = kDegPerRad / std::sqrt(weight);
        }
        r.cue_agreement_deg = agree;
        r.needs_check = false;
      }
    }
    if (noisy && !r.sigma_deg && rs[0].normal_sd > 0 && std::isfinite(rs[0].normal_sd)) r.sigma_deg = rs[0].normal_sd * kDegPerRad;
    r.point = r.point + (r.centroid - r.point).dot(r.direction) * r.direction;
  };
  // Mostly flat (a servo horn with short walls beside it, or a stop face): the rims of the main plane
  // give the axis, walls only corroborate it.
  std::vector<const Patch*> main_planes;
  double main_area = 0, all_area = 0;
  if (!planes.empty()) {
    const Patch* big = *std::max_element(planes.begin(), planes.end(), [](auto x, auto y) { return x->area < y->area; });
    for (const Patch* p : planes)
      if (angle_deg(p->gauss.direction, big->gauss.direction) < opt_.rules.face_group_deg) main_planes.push_back(p), main_area += p->area;
  }
  for (const Patch& p : counted) all_area += p.area;
  // A wall most of the way round is a bore or a shaft, which gives the axis itself (a pin with thrust
  // collars); short walls over part of the arc (bosses in non-round holes) do not.
  const bool full_wall = std::any_of(cyl.begin(), cyl.end(), [&](const Patch* p) { return p->gauss.arc_deg >= opt_.rules.rim_arc_deg; });
  const Patch* wall = cyl.empty() ? nullptr : *std::max_element(cyl.begin(), cyl.end(), [](auto x, auto y) { return x->area < y->area; });
  // A cloud's wall may be a short strip of noisy points whose axis is worse than the ring's: there both are
  // read and the more certain one wins (below).
  std::vector<RingFit> wall_rings;
  if (!main_planes.empty() && (!full_wall || noisy) && (!cyl.empty() || !one_plane) && main_area >= opt_.rules.flat_share * all_area) {
    const auto rs = rings(main_planes);
    if (full_wall) wall_rings = rs;
    else if (!rs.empty()) {
      read_rings(rs);
      if (wall) r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(wall->gauss.direction, r.direction));
    }
  }
  // The reading before the wall's, for the ring to start from.
  const std::optional<PairReading> before_wall = wall_rings.empty() ? std::nullopt : std::optional<PairReading>(r);
  if (r.kind == PairReading::Unclear && wall) {
    // The largest cylinder patch sets the axis; coaxial patches on each side are fitted together.
    const Patch* ref = wall;
    std::optional<CylinderFit> best;
    std::vector<CylinderFit> side_fits;
    for (int side = 0; side < 2; ++side) {
      // The side's coaxial patches' samples: the one patch's own where there is one, otherwise together
      // in a copy (the contact's largest allocations are these and the patches' samples).
      std::vector<const Patch*> sel;
      for (const Patch* p : cyl) {
        const bool in_a = uf_.find(p->part) == la;
        if (in_a != (side == 0) || angle_deg(p->gauss.direction, ref->gauss.direction) > opt_.coaxial_deg) continue;
        sel.push_back(p);
      }
      OrientedPoints joined;
      if (sel.size() > 1)
        for (const Patch* p : sel) append(joined, p->samples);
      const OrientedPoints& s = sel.size() == 1 ? sel.front()->samples : joined;
      if (s.size() < 6) continue;
      CylinderFit f = fit_cylinder(s, ref->gauss.direction);
      if (f.ok) {
        // Samples whose normal is not radial about the fitted axis are not on the cylinder (a D-shaft's
        // flat that a patch of estimated normals ran into): fit again without them.
        std::vector<std::uint8_t> radial_n(s.size(), 0);
        std::size_t kept = 0;
        for (std::size_t k = 0; k < s.size(); ++k) {
          const Eigen::Vector3d v = s.p[k] - f.point;
          const Eigen::Vector3d radial = v - v.dot(f.direction) * f.direction;
          radial_n[k] = radial.norm() > 0 && std::abs(radial.normalized().dot(s.n[k])) >= opt_.rules.radial_cos;
          kept += radial_n[k];
        }
        if (kept >= 6 && kept < s.size()) {
          OrientedPoints on;
          on.fit_normals = s.fit_normals;
          on.p.reserve(kept);
          on.n.reserve(kept);
          on.w.reserve(kept);
          if (!s.on_surface.empty()) on.on_surface.reserve(kept);
          for (std::size_t k = 0; k < s.size(); ++k) {
            if (!radial_n[k]) continue;
            on.p.push_back(s.p[k]);
            on.n.push_back(s.n[k]);
            on.w.push_back(s.w[k]);
            if (!s.on_surface.empty()) on.on_surface.push_back(s.on_surface[k]);
          }
          joined = OrientedPoints{};  // s is not looked at again
          const CylinderFit g = fit_cylinder(on, f.direction);
          if (g.ok) f = g;
        }
      }
      // Of the two sides' fits, the closer; for measured points, the more certain.
      if (f.ok && (!best || (noisy ? f.direction_sigma_deg < best->direction_sigma_deg : f.rms < best->rms))) best = f;
      if (f.ok) side_fits.push_back(f);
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
      // Measured points: the two sides' fits are two measurements of one axis, from points with noise of
      // their own. Where they agree (directions within three of their joint sigmas, lines within the
      // larger residual of each other), each counts by its inverse variance.
      if (noisy && side_fits.size() == 2 && r.sigma_deg) {
        const CylinderFit& f0 = side_fits[0];
        const CylinderFit& f1 = side_fits[1];
        const double s0 = f0.direction_sigma_deg * kRadPerDeg, s1 = f1.direction_sigma_deg * kRadPerDeg;
        if (s0 > 0 && s1 > 0 && std::isfinite(s0) && std::isfinite(s1)) {
          // The same sense for both (canonical alone may turn two nearly equal directions opposite ways).
          const Eigen::Vector3d d0 = canonical(f0.direction), d1 = f1.direction.dot(d0) < 0 ? Eigen::Vector3d(-f1.direction) : f1.direction;
          const Eigen::Vector3d p0 = f0.point + (r.centroid - f0.point).dot(d0) * d0, p1 = f1.point + (r.centroid - f1.point).dot(d1) * d1;
          const Eigen::Vector3d apart = (p1 - p0) - (p1 - p0).dot(r.direction) * r.direction;
          if (angle_deg(d0, d1) * kRadPerDeg <= 3 * std::hypot(s0, s1) && apart.norm() <= std::max(f0.rms, f1.rms)) {
            const double w0 = 1 / (s0 * s0), w1 = 1 / (s1 * s1);
            r.direction = canonical((w0 * d0 + w1 * d1).normalized());
            const Eigen::Vector3d c = (w0 * p0 + w1 * p1) / (w0 + w1);
            r.point = c + (r.centroid - c).dot(r.direction) * r.direction;
            r.sigma_deg = kDegPerRad / std::sqrt(w0 + w1);
            r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(d0, d1));
          }
        }
      }
    }
  }
  if (before_wall) {
    const PairReading by_wall = r;
    r = *before_wall;
    read_rings(wall_rings);
    const bool ring_better = by_wall.kind == PairReading::Unclear || (r.sigma_deg && (!by_wall.sigma_deg || *r.sigma_deg < *by_wall.sigma_deg));
    if (ring_better) {
      r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(by_wall.kind == PairReading::Unclear ? wall->gauss.direction : by_wall.direction, r.direction));
    } else {
      r = by_wall;
    }
  }
  if (r.kind == PairReading::Unclear && !planes.empty()) {
    const auto rs = one_plane ? rings(planes) : std::vector<RingFit>{};
    if (one_plane && !rs.empty()) {
      read_rings(rs);
    } else if (one_plane) {
      r.kind = PairReading::Stop;
    } else {
      r.kind = PairReading::Faces;
      r.surface = "plane";
      r.cue = "planes";
      r.point = r.centroid;
    }
  }
  // STEP input: the exact axis of the B-rep faces the contact lies on; the mesh fit is the cross-check.
  if (r.kind == PairReading::Axis || r.kind == PairReading::Ring)
    apply_brep_cue(g_, cs, r.centroid, tol_, opt_.coaxial_deg, {r.cue, r.point, r.direction, r.radius, r.cue_agreement_deg});
  // The cues, for `explain`.
  if (r.kind == PairReading::Axis || r.kind == PairReading::Ring)
    r.cues.push_back({r.cue, r.point, r.direction, r.radius, r.rms, r.area, ""});
  const std::vector<FaceGroup> groups = face_groups(planes, la);
  for (const FaceGroup& fg : groups) r.cues.push_back({"plane", fg.centroid, fg.normal, std::nullopt, 0, fg.area, "a face group"});
  // The trial motions' penetration queries build their largest allocations next; what they read of the
  // patches' samples is made again a block at a time.
  release_patch_samples();

  // The trial step: a few tolerances, and at least twice the depth that counts as blocked between these
  // links, so that a face met head-on is not missed where coarse tessellations raise that depth.
  const double step = std::max(opt_.step_tolerances * tol_, 2 * (tol_ + allowance(A) + allowance(B)));
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  // A small motion of link a, tried against link b, logged.
  auto try_motion = [&](bool turn, int sign, const Eigen::Vector3d& p, const Eigen::Vector3d& d, double amount) -> ExtractResult::Trial& {
    ExtractResult::Trial tr;
    tr.motion = turn ? "turn" : "slide";
    tr.sign = sign;
    tr.point = p;
    tr.direction = d;
    tr.step = amount;
    Eigen::Matrix3d R = I;
    Eigen::Vector3d t = sign * amount * d;
    if (turn) {
      R = Eigen::AngleAxisd(sign * amount, d).toRotationMatrix();
      t = p - R * p;
    }
    const Probe pr = probe(A, B, R, t);
    tr.depth = pr.depth;
    tr.allowance = pr.allowance;
    tr.blocked = pr.blocked;
    if (tr.blocked) tr.into = info_[static_cast<std::size_t>(pr.into)].name;
    if (pr.depth > 0) tr.at = pr.at;  // the deepest point, blocked or not (free ones where explain asks for depths)
    tr.keeps = turn ? keep_share_turn(counted, p, d) : keep_share_slide(counted, d);
    tr.verdict = tr.blocked ? "blocked" : (tr.keeps < opt_.rules.keep_share ? "lifts off" : "free");
    r.trials.push_back(tr);
    return r.trials.back();
  };
  // A free slide that keeps the contact: does it only pull a off or out of b (MODEL.md, "Pulling off is no
  // joint motion")? Its contact ends within the shorter part's extent along it and no stop comes first.
  std::vector<std::pair<Eigen::Vector3d, std::vector<SlidingFace>>> sliding;  // by direction: both senses read them
  auto pulls_off = [&](ExtractResult::Trial& tr) {
    const TrialClock clock(*this);
    const Eigen::Vector3d d = tr.direction.normalized();
    auto known = std::find_if(sliding.begin(), sliding.end(), [&](const auto& e) { return e.first == d; });
    if (known == sliding.end()) known = sliding.insert(sliding.end(), {d, sliding_faces(counted, la, A, B, d)});
    const double travel = contact_travel(known->second, tr.sign);
    tr.travel = travel;
    const double shorter = std::min(part_extent(r.part_a, d), part_extent(r.part_b, d));
    if (travel > shorter + 2 * tol_) return false;
    detail::Motion mo;
    mo.direction = d;
    detail::SweepOptions so;
    so.tolerance = tol_ + allowance(A) + allowance(B);
    so.range = travel;
    so.range_is_contact_end = true;
    so.precision = 0.05 * tol_;
    double thin = INFINITY;
    for (int q : A) thin = std::min(thin, thickness(q));
    for (int q : B) thin = std::min(thin, thickness(q));
    so.step = std::max({step, 0.5 * (std::isfinite(thin) ? thin : 0.0), travel / opt_.limit_max_steps});
    std::vector<std::string> names;
    for (const auto& pi : info_) names.push_back(pi.name);
    g_.set_reach(travel + 4 * step);
    const detail::SweepSide side = detail::sweep(g_, A, B, mo, tr.sign, so, names);
    g_.set_reach(4 * step);
    // A stop counts where it comes before the contact ends by more than the tolerance on both sides and
    // how near an edge the geometry's answers are uncertain (a cloud's).
    double edge = 0;
    for (const std::vector<int>* side_parts : {&A, &B})
      for (int q : *side_parts) edge = std::max(edge, g_.edge_reach(q));
    const bool stop_first = side.limit && side.reason != "contact ends" && *side.limit < travel - 2 * tol_ - edge;
    if (stop_first) return false;
    tr.verdict = "pulls off";
    return true;
  };
  auto side_word = [](bool pos, bool neg) { return pos && neg ? "blocked" : (pos || neg ? "free one way" : "free"); };
  // Turns both ways about the axis, by the angle that moves the farthest contact point one step.
  auto try_turn = [&] {
    double rmax = 0;
    for (const Patch& p : all)
      with_samples(p, [&](const OrientedPoints& s) {
        for (const auto& x : s.p) rmax = std::max(rmax, line_distance(r.point, r.direction, x));
      });
    const double angle = step / std::max(rmax, step);
    r.turn_pos = try_motion(true, +1, r.point, r.direction, angle).blocked;
    r.turn_neg = try_motion(true, -1, r.point, r.direction, angle).blocked;
  };
  // Measured points: the line along which faces meet, from their positions. Each plane patch lying along
  // the line (its normal within 10 degrees of square to it) gives the plane of its points; the line is the
  // direction square to all of them, each weighted by how well its points fix its tilt towards the line
  // (their second moment along it). Estimated normals blend the faces at edges and tilt narrow strips.
  // Each plane patch's scatter matrix of its points (about their centroid) and its plane's normal, made
  // once: a contact's face groups may meet along several lines.
  struct PointPlane {
    const Patch* patch;
    Eigen::Matrix3d scatter;
    Eigen::Vector3d normal;
    double residual;  // the points' sum of squared distances from their plane
    std::size_t count;
  };
  std::vector<PointPlane> point_planes;
  bool point_planes_made = false;
  auto measured_line = [&](const Eigen::Vector3d& d0, double prior_sigma = 0) -> Eigen::Vector3d {
    if (!point_planes_made) {
      point_planes_made = true;
      for (const Patch* p : planes)
        with_samples(*p, [&](const OrientedPoints& s) {
          if (s.size() < 6) return;
          Eigen::Vector3d c = Eigen::Vector3d::Zero();
          for (const auto& x : s.p) c += x;
          c /= static_cast<double>(s.size());
          Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
          for (const auto& x : s.p) C += (x - c) * (x - c).transpose();
          const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pe(C);
          point_planes.push_back({p, C, pe.eigenvectors().col(0), std::max(0.0, pe.eigenvalues()[0]), s.size()});
        });
    }
    Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
    double residual = 0, dof = 0;
    for (const PointPlane& pp : point_planes) {
      if (std::abs(pp.patch->gauss.direction.dot(d0)) > std::sin(10 * kRadPerDeg)) continue;
      const double along = d0.dot(pp.scatter * d0);  // the points' second moment along the line
      M += along * pp.normal * pp.normal.transpose();
      residual += pp.residual;
      dof += static_cast<double>(pp.count) - 3;
    }
    // A prior direction d0 known to sigma (radians, each way square to it: a cylinder's fit) counts with
    // the planes by their inverse variances: a plane's tilt towards the line is known to the variance of
    // its points about it (pooled over the planes) over their second moment along the line.
    if (prior_sigma > 0 && std::isfinite(prior_sigma)) {
      if (!(residual > 0) || !(dof > 0)) return d0;
      M /= residual / dof;
      M += (Eigen::Matrix3d::Identity() - d0 * d0.transpose()) / (prior_sigma * prior_sigma);
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
    if (es.info() != Eigen::Success || !(es.eigenvalues()[1] > 0)) return d0;
    const Eigen::Vector3d d = es.eigenvectors().col(0);
    return d.dot(d0) < 0 ? Eigen::Vector3d(-d) : d;
  };
  // Faces in several directions (MODEL.md): each line along which two face groups meet is a candidate
  // slide, tried both ways. A turn about such a line moves both faces across themselves, so it can only lift
  // off or penetrate: it is no candidate. Lines along `skip` (an axis already tried) are left out.
  struct FaceLines {
    std::vector<Eigen::Vector3d> lines;
    std::vector<std::size_t> joint_lines;
    std::vector<std::array<bool, 2>> blocked_sides;
    bool pulled = false;
  };
  auto try_face_lines = [&](const std::optional<Eigen::Vector3d>& skip) {
    FaceLines fl;
    for (std::size_t i = 0; i < groups.size(); ++i)
      for (std::size_t k = i + 1; k < groups.size(); ++k) {
        const Eigen::Vector3d c = groups[i].normal.cross(groups[k].normal);
        if (c.norm() < std::sin(opt_.rules.face_line_deg * kRadPerDeg)) continue;  // parallel faces meet nowhere
        const Eigen::Vector3d d = canonical(noisy ? measured_line(c.normalized()) : Eigen::Vector3d(c.normalized()));
        bool known = skip && angle_deg(canonical(*skip), d) < 3;
        for (const auto& e : fl.lines) known |= angle_deg(e, d) < 3;
        if (!known) fl.lines.push_back(d);
      }
    for (std::size_t li = 0; li < fl.lines.size(); ++li) {
      bool joint = false;
      std::array<bool, 2> bl{false, false};
      for (int sign : {+1, -1}) {
        ExtractResult::Trial& tr = try_motion(false, sign, r.centroid, fl.lines[li], step);
        bl[sign > 0 ? 0 : 1] = tr.blocked;
        if (tr.blocked || tr.keeps < opt_.rules.keep_share) continue;
        if (pulls_off(r.trials.back())) fl.pulled = true;
        else joint = true;
      }
      fl.blocked_sides.push_back(bl);
      if (joint) fl.joint_lines.push_back(li);
    }
    return fl;
  };
  // The one free line of faces in several directions as the joint: a prismatic joint along it.
  auto faces_prismatic = [&](const FaceLines& fl, std::ostringstream& why) {
    const std::size_t li = fl.joint_lines.front();
    r.direction = fl.lines[li];
    r.slide_pos = fl.blocked_sides[li][0];
    r.slide_neg = fl.blocked_sides[li][1];
    r.turn_pos = r.turn_neg = true;  // faces across the line hold the turn
    r.type = Outcome::Prismatic;
    why << "; the slide along their common line is " << side_word(r.slide_pos, r.slide_neg) << " and keeps the contact";
  };
  auto faces_word = [&](const FaceLines& fl, std::ostringstream& why) {
    why << "faces in " << groups.size() << " directions; " << fl.lines.size() << " candidate line" << (fl.lines.size() == 1 ? "" : "s");
  };
  // Besides a cylinder or ring axis whose motions are all blocked, faces in several directions leave their
  // common lines as candidates (MODEL.md); one free line makes the joint prismatic along it.
  auto faces_besides = [&] {
    if (groups.size() < 2) return;
    const FaceLines fl = try_face_lines(r.kind == PairReading::Axis ? std::optional<Eigen::Vector3d>(r.direction) : std::nullopt);
    if (fl.joint_lines.size() != 1) return;
    std::ostringstream why;
    why << r.reason << "; ";
    faces_word(fl, why);
    faces_prismatic(fl, why);
    r.reason = why.str();
    r.rigid_kind.clear();
    r.kind = PairReading::Faces;
    r.surface = "plane";
    r.cue = "planes";
    r.point = r.centroid;
    r.radius.reset();
    r.rms = 0;
    r.sigma_deg.reset();
    r.cue_agreement_deg.reset();
    r.needs_check = false;
  };
  switch (r.kind) {
    case PairReading::Axis: {
      // A slide that only pulls the part off its shaft or out of its bore is no joint motion.
      bool slide_joint = false, pulled = false;
      for (int sign : {+1, -1}) {
        ExtractResult::Trial& tr = try_motion(false, sign, r.point, r.direction, step);
        (sign > 0 ? r.slide_pos : r.slide_neg) = tr.blocked;
        if (tr.blocked) continue;
        if (pulls_off(r.trials.back())) pulled = true;
        else slide_joint = true;
      }
      try_turn();
      const bool turn = r.turn_pos && r.turn_neg;
      const bool slide = !slide_joint;
      r.type = slide ? (turn ? Outcome::Fixed : Outcome::Revolute) : (turn ? Outcome::Prismatic : Outcome::Cylindrical);
      r.reason = std::string("cylinder axis; slide ") + (pulled && !slide_joint ? "only pulls it off" : side_word(r.slide_pos, r.slide_neg)) +
                 ", turn " + side_word(r.turn_pos, r.turn_neg);
      // A free slide keeps every face of the contact running along it: for measured points the planes among
      // them (a D-shaft's flat) fix the slide's line too, with the cylinder's fit by their uncertainties.
      if (noisy && r.type == Outcome::Prismatic && r.sigma_deg) {
        const Eigen::Vector3d d = canonical(measured_line(r.direction, *r.sigma_deg * kRadPerDeg));
        if (angle_deg(d, r.direction) < 3 * *r.sigma_deg) {
          r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(d, r.direction));
          r.direction = d;
          r.point = r.point + (r.centroid - r.point).dot(r.direction) * r.direction;
          r.reason += "; its line with the faces along it";
        }
      }
      if (r.type == Outcome::Fixed) {
        r.rigid_kind = pulled ? "seated" : "blocked";
        if (pulled) {
          r.reason = "seated: on its cylinder axis the turn is blocked and the only free slide pulls it out within the shorter part's extent; "
                     "rigid (needs check: screws and press fits are seldom modelled)";
        } else {
          r.reason = "cylinder axis; every slide and turn blocked (" + deepest(r.trials) + ")";
          faces_besides();
        }
      }
      break;
    }
    case PairReading::Ring: {
      // Lift-off and in-plane slip do not count (the holding shaft is seldom modelled): the turn decides.
      try_turn();
      r.slide_pos = r.slide_neg = true;
      r.type = (r.turn_pos && r.turn_neg) ? Outcome::Fixed : Outcome::Revolute;
      r.reason = std::string(r.cue == "two_rings" ? "two flat rings" : "a flat ring") + " read as a bearing; turn " + side_word(r.turn_pos, r.turn_neg);
      if (r.type == Outcome::Fixed) {
        r.rigid_kind = "blocked";
        r.reason += " (" + deepest(r.trials) + ")";
        faces_besides();
      }
      break;
    }
    case PairReading::Faces: {
      const FaceLines fl = try_face_lines(std::nullopt);
      const auto& lines = fl.lines;
      const auto& joint_lines = fl.joint_lines;
      const bool pulled = fl.pulled;
      std::ostringstream why;
      // The other directions' patches may all be slivers (read_pair's one_plane counts patches, these groups
      // their areas): then one face is left, and no line.
      if (groups.size() == 1)
        why << "one face (the patches facing other ways are slivers, each direction under " << 100 * opt_.rules.min_face_share
            << " % of the plane area); no candidate line";
      else
        faces_word(fl, why);
      if (joint_lines.size() == 1) {
        faces_prismatic(fl, why);
      } else if (joint_lines.size() > 1) {
        r.type = Outcome::Unresolved;
        why << ": slides along " << joint_lines.size() << " lines keep the contact (a planar joint?)";
      } else if (lines.empty()) {
        // Only parallel faces (a plate between two faces): no line; rigid only if no principal motion is free.
        Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
        for (const Patch* p : planes) M += p->area * p->gauss.direction * p->gauss.direction.transpose();
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
        bool all_blocked = true;
        for (int k = 0; k < 3 && all_blocked; ++k) {
          const Eigen::Vector3d d = es.eigenvectors().col(k);
          all_blocked = try_motion(false, +1, r.centroid, d, step).blocked && try_motion(false, -1, r.centroid, d, step).blocked &&
                        try_motion(true, +1, r.centroid, d, step / 10.0).blocked && try_motion(true, -1, r.centroid, d, step / 10.0).blocked;
        }
        r.type = all_blocked ? Outcome::Fixed : Outcome::Unresolved;
        if (all_blocked) r.rigid_kind = "blocked";
        if (groups.size() == 1)
          why << (all_blocked ? ": every slide and turn along its principal directions is blocked" : ": a motion along it is free");
        else
          why << (all_blocked ? ": faces facing every way hold every motion" : ": parallel faces with no common line; a motion along them is free");
      } else {
        r.type = Outcome::Fixed;
        r.rigid_kind = pulled ? "seated" : "blocked";
        if (pulled) why << "; the only free slide pulls it out within the shorter part's extent: seated, rigid (needs check: screws and press fits are seldom modelled)";
        else why << "; every candidate slide is blocked or lifts off (" << deepest(r.trials) << ")";
      }
      r.reason = why.str();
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
  return r;
}

}  // namespace kx::fit::detail
