// fit::Geometry over point clouds: FLANN k-d trees, local planes, point-based trial motions.
#include "kx/core/parallel.h"
#include "kx/cloud/geometry.h"

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <thread>

namespace kx::cloud {
namespace {

constexpr int kPlane = 8;     // neighbours whose centroid and mean normal are the local surface
constexpr int kDensity = 10;  // neighbours whose reach gives a point's share of the area
constexpr double kFacingCos = 0.5;  // normals within 60 degrees of opposed face each other
// A point is on an edge when its neighbourhood's variation exceeds kRoughFactor times the part's median (and
// kRoughFloor): noise raises the median, an edge raises the point's own.
constexpr double kRoughFactor = 3, kRoughFloor = 0.01;
// The centroid of kPlane random points on a disc lies within this share of its radius of the centre (in
// 99 % of draws); at a straight edge it lies 0.42 of it inside.
constexpr double kCentroidScatter = 0.6;
constexpr double kSameFaceCos = 0.8;  // neighbours within about 37 degrees of the nearest one's normal are its face

using Index = flann::KDTreeSingleIndex<flann::L2_Simple<double>>;

// A k-d tree over some positions (a copy, row-major xyz).
class Tree {
 public:
  Tree() = default;
  explicit Tree(std::vector<double> xyz) : xyz_(std::move(xyz)) {
    if (xyz_.empty()) return;
    flann::Matrix<double> m(xyz_.data(), xyz_.size() / 3, 3);
    index_ = std::make_unique<Index>(m, flann::KDTreeSingleIndexParams(12, false));
    index_->buildIndex();
  }
  std::size_t size() const { return xyz_.size() / 3; }
  // The k nearest (fewer when the tree is smaller), nearest first; squared distances.
  int knn(const Eigen::Vector3d& q, int k, std::size_t* idx, double* d2) const {
    if (!index_) return 0;
    const std::size_t n = std::min<std::size_t>(static_cast<std::size_t>(k), size());
    flann::KNNSimpleResultSet<double> rs(n);
    index_->findNeighbors(rs, q.data(), flann::SearchParams(-1, 0, true));
    rs.copy(idx, d2, n, true);
    return static_cast<int>(n);
  }

 private:
  std::vector<double> xyz_;
  std::unique_ptr<Index> index_;
};

std::vector<double> copy_rows(const Vertices& P, const std::vector<std::int32_t>* rows = nullptr) {
  std::vector<double> xyz;
  if (rows) {
    xyz.reserve(rows->size() * 3);
    for (std::int32_t r : *rows)
      for (int k = 0; k < 3; ++k) xyz.push_back(P(r, k));
  } else {
    xyz.assign(P.data(), P.data() + P.size());
  }
  return xyz;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Runs f(i) for i in [0, n) over the machine's cores, in contiguous chunks (one call per chunk).
template <class F>
void parallel_points(std::size_t n, F&& f) {
  if (n < 2048) {
    for (std::size_t i = 0; i < n; ++i) f(i);
    return;
  }
  parallel_ranges(n, [&](std::size_t lo, std::size_t hi) {
    for (std::size_t i = lo; i < hi; ++i) f(i);
  });
}

struct Plane {
  bool ok = false;
  double d = 0;        // signed distance of the query from the local plane (positive outside)
  double lateral = 0;  // distance of the query's foot from the neighbours' centroid
  double spread = 0;   // the farthest neighbour's distance from the query's foot, in the plane
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
};

class CloudGeometry final : public fit::Geometry {
 public:
  CloudGeometry(const CloudAssembly& c, CloudStats* stats) : c_(c) {
    parts_.resize(c.parts.size());
    std::vector<double> all_nn;
    double noise = 0;
    for (std::size_t i = 0; i < c.parts.size(); ++i) {
      const CloudPart& p = c.parts[i];
      PartData& d = parts_[i];
      d.tree = Tree(copy_rows(p.P));
      const std::size_t n = static_cast<std::size_t>(p.P.rows());
      d.area.assign(n, 0);
      d.variation.assign(n, 0);
      std::vector<double> nn(n, 0), resid(n, 0), turn(n, -1);
      parallel_points(n, [&](std::size_t j) {
        std::size_t idx[kDensity + 1];
        double d2[kDensity + 1];
        const Eigen::Vector3d q = p.P.row(static_cast<long>(j)).transpose();
        const int got = d.tree.knn(q, kDensity + 1, idx, d2);
        if (got < 2) return;
        nn[j] = std::sqrt(d2[1]);
        d.area[j] = std::numbers::pi * d2[got - 1] / (got - 1);
        // The point's distance from the plane of its neighbours (itself left out): the noise, plus the
        // surface's sag over the neighbourhood.
        Eigen::Vector3d cen = Eigen::Vector3d::Zero(), nrm = Eigen::Vector3d::Zero();
        const int m = std::min(got, kPlane + 1);
        for (int k = 1; k < m; ++k) {
          cen += p.P.row(static_cast<long>(idx[k])).transpose();
          nrm += p.N.row(static_cast<long>(idx[k])).transpose();
        }
        cen /= (m - 1);
        // How far the neighbours' normals on its face turn from its own: mean squared sine.
        const Eigen::Vector3d nj = p.N.row(static_cast<long>(j)).transpose();
        double s2 = 0;
        int same = 0;
        for (int k = 1; k < m; ++k) {
          const Eigen::Vector3d nk = p.N.row(static_cast<long>(idx[k])).transpose();
          if (nk.dot(nj) < kSameFaceCos) continue;
          s2 += nj.cross(nk).squaredNorm();
          ++same;
        }
        if (same > 0) turn[j] = s2 / same;
        if (nrm.norm() > 0) resid[j] = std::abs((q - cen).dot(nrm.normalized()));
        // Surface variation of the neighbourhood (itself included): the smallest eigenvalue's share.
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (int k = 0; k < got; ++k) mean += p.P.row(static_cast<long>(idx[k])).transpose();
        mean /= got;
        Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
        for (int k = 0; k < got; ++k) {
          const Eigen::Vector3d v = p.P.row(static_cast<long>(idx[k])).transpose() - mean;
          C += v * v.transpose();
        }
        const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C, Eigen::EigenvaluesOnly).eigenvalues();
        d.variation[j] = ev.sum() > 0 ? ev[0] / ev.sum() : 0;
      });
      // Points much rougher than the part's typical neighbourhood sit on edges, where estimated normals
      // blend two faces; smooth regions do not grow across them.
      d.rough_above = std::max(kRoughFactor * median(d.variation), kRoughFloor);
      d.spacing = median(nn);
      d.noise = 1.4826 * median(resid) / std::sqrt(1.0 + 1.0 / kPlane);
      // Two normals each off the surface's by variance v along both tangent directions differ by 4 v in
      // squared sine on average; the median point, so that edges and flipped normals do not count.
      turn.erase(std::remove(turn.begin(), turn.end(), -1.0), turn.end());
      d.normal_noise = median(turn) / 4;
      noise = std::max(noise, d.noise);
      all_nn.insert(all_nn.end(), nn.begin(), nn.end());
      d.box = Eigen::AlignedBox3d();
      for (long r = 0; r < p.P.rows(); ++r) d.box.extend(Eigen::Vector3d(p.P.row(r).transpose()));
      // Enclosed volume by the divergence theorem over the oriented, area-weighted points.
      const Eigen::Vector3d o = d.box.center();
      double v = 0;
      for (std::size_t j = 0; j < n; ++j)
        v += d.area[j] * (p.P.row(static_cast<long>(j)).transpose() - o).dot(p.N.row(static_cast<long>(j)).transpose());
      d.volume = std::abs(v) / 3.0;
    }
    stats_.spacing = median(all_nn);
    stats_.noise = noise;
    if (stats) *stats = stats_;
    Eigen::AlignedBox3d all;
    for (const auto& d : parts_) all.extend(d.box);
    reach_ = all.isEmpty() ? 0 : 0.02 * all.diagonal().norm();
  }

  std::string source() const override { return c_.source; }
  std::string units() const override { return c_.units; }
  int part_count() const override { return static_cast<int>(c_.parts.size()); }
  fit::PartInfo part(int i) const override {
    const CloudPart& p = cp(i);
    return {p.name, p.source, -1, static_cast<long>(p.P.rows())};
  }
  double volume(int i) const override { return pd(i).volume; }
  double default_tolerance() const override { return cloud::default_tolerance(stats_); }
  std::string backend_name() const override { return "cloud (FLANN k-d trees)"; }

  std::vector<fit::Contact> contacts(double tol) override {
    std::vector<fit::Contact> out;
    for (int a = 0; a < part_count(); ++a)
      for (int b = a + 1; b < part_count(); ++b) {
        Eigen::AlignedBox3d ba = pd(a).box, bb = pd(b).box;
        const Eigen::Vector3d pad = Eigen::Vector3d::Constant(4 * tol);
        ba.min() -= pad, ba.max() += pad;
        if (!ba.intersects(bb)) continue;
        fit::Contact c;
        c.a = a;
        c.b = b;
        c.elems_a = near_points(a, b, tol);
        c.elems_b = near_points(b, a, tol);
        if (c.elems_a.empty() || c.elems_b.empty()) continue;
        const double area_a = area(a, c.elems_a), area_b = area(b, c.elems_b);
        const bool a_smaller = area_a <= area_b;
        c.area = std::min(area_a, area_b);
        const int sp = a_smaller ? a : b;
        const auto& se = a_smaller ? c.elems_a : c.elems_b;
        double w = 0;
        for (std::int32_t e : se) {
          c.centroid += pd(sp).area[static_cast<std::size_t>(e)] * cp(sp).P.row(e).transpose();
          w += pd(sp).area[static_cast<std::size_t>(e)];
        }
        if (w > 0) c.centroid /= w;
        out.push_back(std::move(c));
      }
    return out;
  }

  Eigen::Vector3d normal(int part, std::int32_t e) const override { return cp(part).N.row(e).transpose(); }
  double normal_noise(int part) const override { return pd(part).normal_noise; }
  double edge_reach(int part) const override { return 2 * pd(part).spacing; }

  std::vector<std::vector<std::size_t>> adjacency(int part, const std::vector<std::int32_t>& elems) const override {
    const CloudPart& p = cp(part);
    const Tree sub(copy_rows(p.P, &elems));
    std::vector<std::vector<std::size_t>> nb(elems.size());
    parallel_points(elems.size(), [&](std::size_t i) {
      std::size_t idx[kPlane + 1];
      double d2[kPlane + 1];
      const int got = sub.knn(p.P.row(elems[i]).transpose(), kPlane + 1, idx, d2);
      if (rough(part, elems[i])) return;
      // Neighbours within 1.5 times the point's own density radius (its kDensity-th neighbour in the whole
      // part): random samples thinned to a contact leave fewer than kPlane within a few median spacings,
      // too few to connect a surface.
      const double reach2 = std::pow(std::max(3 * pd(part).spacing, 1.5 * density_radius(part, elems[i])), 2);
      for (int k = 1; k < got; ++k)
        if (d2[k] <= reach2 && !rough(part, elems[idx[k]])) nb[i].push_back(idx[k]);
    });
    // Symmetric, so region growing does not depend on where it starts.
    std::vector<std::vector<std::size_t>> sym = nb;
    for (std::size_t i = 0; i < nb.size(); ++i)
      for (std::size_t j : nb[i]) sym[j].push_back(i);
    for (auto& v : sym) {
      std::sort(v.begin(), v.end());
      v.erase(std::unique(v.begin(), v.end()), v.end());
    }
    return sym;
  }

  double area(int part, const std::vector<std::int32_t>& elems) const override {
    double s = 0;
    for (std::int32_t e : elems) s += pd(part).area[static_cast<std::size_t>(e)];
    return s;
  }

  fit::OrientedPoints samples(int part, const std::vector<std::int32_t>& elems) const override {
    fit::OrientedPoints s;
    samples_into(part, elems, s);
    return s;
  }
  void samples_into(int part, const std::vector<std::int32_t>& elems, fit::OrientedPoints& s) const override {
    s.p.clear();
    s.n.clear();
    s.w.clear();
    s.on_surface.clear();
    // Normals from the file are measurements in their own right: fit_cylinder fits them with the positions.
    // Estimated ones are not (they come from the same positions: fitted as if independent, the generator's
    // round joints at 0.5 % noise came out 6 % worse on average over 9 cases, 27 % on the worst one).
    s.fit_normals = cp(part).normals_from_file;
    const CloudPart& p = cp(part);
    for (std::int32_t e : elems) {
      s.p.push_back(p.P.row(e).transpose());
      s.n.push_back(p.N.row(e).transpose());
      s.w.push_back(pd(part).area[static_cast<std::size_t>(e)]);
    }
  }

  // Boundary points of the patch: those whose in-plane neighbours leave an angular gap wider than a
  // right angle (as PCL's BoundaryEstimation decides), each moved out to where the patch's edge lies,
  // grouped into connected runs, one per loop. The neighbourhood is twice the point's density radius
  // (about 40 points of a uniform sample): fewer leave gaps that wide inside a random sample too. Such a
  // neighbourhood flags a band along the edge, so each flagged point is moved out, away from its
  // neighbours' centroid, as far as the outermost of them: onto the edge, within about a spacing.
  std::vector<std::vector<Eigen::Vector3d>> outline(int part, const std::vector<std::int32_t>& elems,
                                                    const Eigen::Vector3d& normal) const override {
    const CloudPart& p = cp(part);
    const Tree sub(copy_rows(p.P, &elems));
    const Eigen::Vector3d nz = normal.normalized();
    const Eigen::Vector3d u = nz.unitOrthogonal(), v = nz.cross(u);
    constexpr int kRing = 48;
    constexpr double kLinkShare = 1.0;  // edge points this share of a neighbourhood apart are one loop
    std::vector<std::uint8_t> boundary(elems.size(), 0);
    std::vector<Eigen::Vector3d> edge(elems.size());
    std::vector<double> link(elems.size(), 0);
    parallel_points(elems.size(), [&](std::size_t i) {
      std::size_t idx[kRing + 1];
      double d2[kRing + 1];
      const Eigen::Vector3d q = p.P.row(elems[i]).transpose();
      const double R = std::max(2.5 * pd(part).spacing, 2 * density_radius(part, elems[i]));
      const int got = sub.knn(q, kRing + 1, idx, d2);
      std::vector<double> ang;
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      for (int k = 1; k < got; ++k) {
        if (d2[k] > R * R) break;
        const Eigen::Vector3d d = p.P.row(elems[idx[k]]).transpose() - q;
        const Eigen::Vector2d w(d.dot(u), d.dot(v));
        ang.push_back(std::atan2(w.y(), w.x()));
        m += w;
      }
      link[i] = R;
      edge[i] = q;
      if (ang.size() < 3) {
        boundary[i] = 1;
        return;
      }
      m /= static_cast<double>(ang.size());
      std::sort(ang.begin(), ang.end());
      double gap = ang.front() + 2 * std::numbers::pi - ang.back();
      for (std::size_t k = 1; k < ang.size(); ++k) gap = std::max(gap, ang[k] - ang[k - 1]);
      boundary[i] = gap > std::numbers::pi / 2;
      if (!boundary[i] || !(m.norm() > 0)) return;
      // Outward is away from the neighbours' centroid; the edge is as far out as the outermost of them.
      const Eigen::Vector2d e = -m.normalized();
      double h = 0;
      for (int k = 1; k < got; ++k) {
        if (d2[k] > R * R) break;
        const Eigen::Vector3d d = p.P.row(elems[idx[k]]).transpose() - q;
        h = std::max(h, e.x() * d.dot(u) + e.y() * d.dot(v));
      }
      edge[i] = q + h * (e.x() * u + e.y() * v);
    });
    std::vector<Eigen::Vector3d> bpts;
    std::vector<double> blink;
    for (std::size_t i = 0; i < elems.size(); ++i)
      if (boundary[i]) bpts.push_back(edge[i]), blink.push_back(link[i]);
    std::vector<double> bxyz;
    for (const auto& x : bpts) bxyz.insert(bxyz.end(), {x.x(), x.y(), x.z()});
    const Tree btree(std::move(bxyz));
    // Each edge point becomes the mean of the edge points within a quarter of its neighbourhood: the
    // edge's position along its normal averaged over a short run of it (the noise of single points and
    // the gaps between samples at the edge shrink; a rim of radius r is drawn in by less than R^2 / (96 r)).
    std::vector<Eigen::Vector3d> smooth(bpts.size());
    for (std::size_t i = 0; i < bpts.size(); ++i) {
      std::size_t idx[kRing + 1];
      double d2[kRing + 1];
      const int got = btree.knn(bpts[i], kRing + 1, idx, d2);
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      int n = 0;
      for (int k = 0; k < got; ++k)
        if (d2[k] <= std::pow(0.25 * blink[i], 2)) sum += bpts[idx[k]], ++n;
      smooth[i] = n > 0 ? Eigen::Vector3d(sum / n) : bpts[i];
    }
    std::vector<int> label(bpts.size(), -1);
    std::vector<std::vector<Eigen::Vector3d>> loops;
    for (std::size_t s = 0; s < bpts.size(); ++s) {
      if (label[s] >= 0) continue;
      std::vector<std::size_t> stack{s};
      label[s] = static_cast<int>(loops.size());
      std::vector<Eigen::Vector3d> pts;
      while (!stack.empty()) {
        const std::size_t i = stack.back();
        stack.pop_back();
        pts.push_back(smooth[i]);
        std::size_t idx[9];
        double d2[9];
        const int got = btree.knn(bpts[i], 9, idx, d2);
        for (int k = 1; k < got; ++k)
          if (d2[k] <= std::pow(kLinkShare * blink[i], 2) && label[idx[k]] < 0) {
            label[idx[k]] = label[s];
            stack.push_back(idx[k]);
          }
      }
      loops.push_back(std::move(pts));
    }
    return loops;
  }

  void set_reach(double reach) override {
    reach_ = reach;
    tracked_.clear();
  }

  double penetration_increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                              double stop_above, Eigen::Vector3d* /*where: a quorum of points, no one place*/) override {
    // Increases of depth of both sides' tracked points; the answer is the increase that at least
    // `quorum` of them reach, so one noisy point cannot make a collision.
    struct Side {
      int from, to;
      bool obstacle_side;  // the obstacle's points against the moving part, seen in its own frame
      const Tracked* tr;
    };
    std::vector<Side> sides;
    std::size_t tracked = 0;
    for (int o : obstacles) {
      if (o == moving) continue;
      for (int side = 0; side < 2; ++side) {
        const int from = side ? o : moving, to = side ? moving : o;
        sides.push_back({from, to, side == 1, &track(from, to)});
        tracked += sides.back().tr->idx.size();
      }
    }
    const std::size_t quorum = std::max<std::size_t>(4, tracked / 1000);
    const Eigen::Matrix3d Rt = R.transpose();
    std::vector<double> inc;
    std::size_t above = 0;
    for (const Side& sd : sides) {
      const Tracked& tr = *sd.tr;
      std::vector<double> here(tr.idx.size(), 0);
      parallel_points(tr.idx.size(), [&](std::size_t i) {
        const Eigen::Vector3d x0 = cp(sd.from).P.row(tr.idx[i]).transpose(), n0 = cp(sd.from).N.row(tr.idx[i]).transpose();
        const Eigen::Vector3d x = sd.obstacle_side ? Eigen::Vector3d(Rt * (x0 - t)) : Eigen::Vector3d(R * x0 + t);
        const Eigen::Vector3d n = sd.obstacle_side ? Eigen::Vector3d(Rt * n0) : Eigen::Vector3d(R * n0);
        here[i] = depth(sd.to, x, n) - tr.depth[i];
      });
      for (double v : here)
        if (v > 0) {
          inc.push_back(v);
          above += v > stop_above;
        }
      if (above >= quorum) return stop_above + (1 + std::abs(stop_above)) * 1e-9;  // collides: enough said
    }
    if (inc.size() < quorum) return 0;
    std::nth_element(inc.begin(), inc.begin() + static_cast<long>(quorum - 1), inc.end(), std::greater<>());
    return inc[quorum - 1];
  }

  double inside_share(int i, int j, double min_depth) const override {
    // Points of i below j's local surface by more than min_depth, by area.
    const CloudPart& p = cp(i);
    double in = 0, total = 0;
    for (long r = 0; r < p.P.rows(); ++r) {
      const double w = pd(i).area[static_cast<std::size_t>(r)];
      total += w;
      const Eigen::Vector3d x = p.P.row(r).transpose();
      if (!pd(j).box.contains(x)) continue;
      const Plane pl = plane(j, x);
      if (pl.ok && pl.d < -min_depth && pl.lateral <= 2 * pd(j).spacing - pl.d) in += w;
    }
    return total > 0 ? in / total : 0;
  }

  double distance(int part, const Eigen::Vector3d& x, double cap) const override { return std::abs(signed_distance(part, x, cap)); }
  // Inside where the query lies behind the local plane (its normal points outward).
  double signed_distance(int part, const Eigen::Vector3d& x, double cap) const override {
    const Plane pl = plane(part, x);
    if (!pl.ok) return cap;
    const double d = std::min(pl.lateral <= 2 * pd(part).spacing ? std::abs(pl.d) : std::hypot(pl.d, pl.lateral), cap);
    return pl.d < 0 ? -d : d;
  }

 private:
  struct PartData {
    Tree tree;
    std::vector<double> area;
    std::vector<double> variation;  // smallest PCA eigenvalue's share over the point's neighbourhood
    double rough_above = 1;         // variation above which a point is on an edge
    double spacing = 0, noise = 0, volume = 0, normal_noise = 0;
    Eigen::AlignedBox3d box;
  };
  struct Tracked {
    std::vector<std::int32_t> idx;
    std::vector<double> depth;  // at the pose as given
  };

  // Distance from a point to its kDensity-th neighbour in its part (from its area share).
  double density_radius(int part, std::int32_t e) const {
    return std::sqrt(pd(part).area[static_cast<std::size_t>(e)] * kDensity / std::numbers::pi);
  }
  bool rough(int part, std::int32_t e) const { return pd(part).variation[static_cast<std::size_t>(e)] > pd(part).rough_above; }
  const CloudPart& cp(int i) const { return c_.parts[static_cast<std::size_t>(i)]; }
  const PartData& pd(int i) const { return parts_[static_cast<std::size_t>(i)]; }

  // The surface of `part` near x: centroid and mean normal of its nearest points. With `facing` (the
  // normal of the point at x), only neighbours facing it count: the surface x would run into, not the
  // other face of an edge beside it. Without, those on the nearest point's side of an edge: there the
  // two faces' points would average to a plane that is neither face.
  Plane plane(int part, const Eigen::Vector3d& x, const Eigen::Vector3d* facing = nullptr) const {
    constexpr int kLook = 2 * kPlane;
    std::size_t idx[kLook];
    double d2[kLook];
    const int got = pd(part).tree.knn(x, facing ? kLook : kPlane, idx, d2);
    Plane pl;
    if (got == 0) return pl;
    const Eigen::Vector3d n0 = cp(part).N.row(static_cast<long>(idx[0])).transpose();
    Eigen::Vector3d cen = Eigen::Vector3d::Zero(), nrm = Eigen::Vector3d::Zero();
    int used = 0;
    std::size_t taken[kPlane];
    for (int k = 0; k < got && used < kPlane; ++k) {
      const Eigen::Vector3d nk = cp(part).N.row(static_cast<long>(idx[k])).transpose();
      if (facing ? nk.dot(*facing) > -kFacingCos || rough(part, static_cast<std::int32_t>(idx[k])) : nk.dot(n0) < kSameFaceCos) continue;
      taken[used] = idx[k];
      cen += cp(part).P.row(static_cast<long>(idx[k])).transpose();
      nrm += nk;
      ++used;
    }
    if (used == 0 || nrm.norm() == 0) return pl;
    cen /= used;
    pl.ok = true;
    pl.normal = nrm.normalized();
    const Eigen::Vector3d v = x - cen;
    pl.d = v.dot(pl.normal);
    pl.lateral = (v - pl.d * pl.normal).norm();
    for (int k = 0; k < used; ++k) {
      const Eigen::Vector3d u = x - cp(part).P.row(static_cast<long>(taken[k])).transpose();
      pl.spread = std::max(pl.spread, (u - u.dot(pl.normal) * pl.normal).norm());
    }
    return pl;
  }

  // How deep x (a point with normal nx) lies inside `part`: below the tangent planes of the nearest
  // points it faces, the shallowest of them (where two faces meet, their points' mean plane would cut
  // the corner and read depth where there is none).
  double depth(int part, const Eigen::Vector3d& x, const Eigen::Vector3d& nx) const {
    constexpr int kLook = 2 * kPlane, kUse = 4;
    std::size_t idx[kLook];
    double d2[kLook];
    const int got = pd(part).tree.knn(x, kLook, idx, d2);
    double best = -INFINITY, reach = 0;
    int used = 0;
    for (int k = 0; k < got && used < kUse; ++k) {
      const Eigen::Vector3d nk = cp(part).N.row(static_cast<long>(idx[k])).transpose();
      if (nk.dot(nx) > -kFacingCos || rough(part, static_cast<std::int32_t>(idx[k]))) continue;
      const double dk = (x - cp(part).P.row(static_cast<long>(idx[k])).transpose()).dot(nk);
      if (used == 0) reach = std::sqrt(d2[k]);
      best = std::max(best, dk);
      ++used;
    }
    if (used == 0 || best >= 0) return 0;
    // Beside the surface rather than under it: no depth.
    return reach <= 2 * pd(part).spacing - best ? -best : 0;
  }

  // Points of `from` on `to`'s surface: within tol outside it or a little inside it (parts pressed
  // together), near its points, facing them.
  std::vector<std::int32_t> near_points(int from, int to, double tol) const {
    const CloudPart& p = cp(from);
    Eigen::AlignedBox3d box = pd(to).box;
    box.min() -= Eigen::Vector3d::Constant(4 * tol);
    box.max() += Eigen::Vector3d::Constant(4 * tol);
    const double lat = std::max(2 * pd(to).spacing, tol);
    std::vector<std::uint8_t> hit(static_cast<std::size_t>(p.P.rows()), 0);
    parallel_points(hit.size(), [&](std::size_t i) {
      const Eigen::Vector3d x = p.P.row(static_cast<long>(i)).transpose();
      if (!box.contains(x)) return;
      const Eigen::Vector3d nx = p.N.row(static_cast<long>(i)).transpose();
      const Plane pl = plane(to, x, &nx);
      hit[i] = pl.ok && pl.d <= tol && pl.d >= -4 * tol && pl.lateral <= std::max(lat, kCentroidScatter * pl.spread) &&
               pl.normal.dot(p.N.row(static_cast<long>(i)).transpose()) <= -kFacingCos;
    });
    std::vector<std::int32_t> out;
    for (std::size_t i = 0; i < hit.size(); ++i)
      if (hit[i]) out.push_back(static_cast<std::int32_t>(i));
    return out;
  }

  const Tracked& track(int from, int to) {
    auto it = tracked_.find({from, to});
    if (it != tracked_.end()) return it->second;
    Tracked tr;
    const CloudPart& p = cp(from);
    Eigen::AlignedBox3d box = pd(to).box;
    box.min() -= Eigen::Vector3d::Constant(reach_);
    box.max() += Eigen::Vector3d::Constant(reach_);
    std::vector<double> dist(static_cast<std::size_t>(p.P.rows()), INFINITY), dep(dist.size(), 0);
    parallel_points(dist.size(), [&](std::size_t i) {
      const Eigen::Vector3d x = p.P.row(static_cast<long>(i)).transpose();
      if (!box.contains(x)) return;
      const Plane pl = plane(to, x);
      if (!pl.ok) return;
      dist[i] = std::hypot(pl.d, std::max(0.0, pl.lateral - 2 * pd(to).spacing));
      dep[i] = depth(to, x, p.N.row(static_cast<long>(i)).transpose());
    });
    // Edge points (whose normals blend two faces) are not tracked: their depth means little.
    for (std::size_t i = 0; i < dist.size(); ++i)
      if ((dist[i] <= reach_ || dep[i] > 0) && !rough(from, static_cast<std::int32_t>(i))) {
        tr.idx.push_back(static_cast<std::int32_t>(i));
        tr.depth.push_back(dep[i]);
      }
    return tracked_.emplace(std::make_pair(from, to), std::move(tr)).first->second;
  }

  const CloudAssembly& c_;
  std::vector<PartData> parts_;
  CloudStats stats_;
  double reach_ = 0;
  std::map<std::pair<int, int>, Tracked> tracked_;
};

}  // namespace

double default_tolerance(const CloudStats& s) { return std::max(0.5 * s.spacing, 4 * s.noise); }

std::unique_ptr<fit::Geometry> cloud_geometry(const CloudAssembly& c, CloudStats* stats) {
  return std::make_unique<CloudGeometry>(c, stats);
}

}  // namespace kx::cloud
