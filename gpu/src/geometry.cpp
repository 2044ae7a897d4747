// The mesh side of fit::Geometry: contact triangles, OBB trees and the contact kernels.
#include "kx/gpu/geometry.h"

#include "kx/fit/axis.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <iterator>
#include <map>
#include <set>

namespace kx::gpu {
namespace {

using namespace kx::fit;

// How deep faces may have passed each other, in tolerances, and still be read as pressed together
// rather than as a part sunk into another (0.4 mm at a 0.02 mm tolerance).
constexpr double kPressDepth = 20;

class MeshGeometry final : public Geometry {
 public:
  MeshGeometry(const Assembly& a, Backend backend) : a_(a), engine_(a, backend) {
    for (const Part& p : a.parts) volume_.push_back(std::abs(signed_volume(p.V, p.F)));
  }

  std::string source() const override { return a_.source; }
  std::string units() const override { return a_.units; }
  int part_count() const override { return static_cast<int>(a_.parts.size()); }
  PartInfo part(int i) const override {
    const Part& p = at(i);
    return {p.name, p.source, static_cast<long>(p.F.rows()), -1};
  }
  double volume(int i) const override { return volume_[static_cast<std::size_t>(i)]; }
  double default_tolerance() const override { return gpu::default_tolerance(a_); }
  std::string backend_name() const override { return engine_.backend_name(); }
  BrepView brep(int i) const override {
    const Part& p = at(i);
    if (p.face_of_triangle.empty() || p.face_of_triangle.size() != static_cast<std::size_t>(p.F.rows())) return {};
    return {&p.face_of_triangle, &p.brep_faces};
  }

  std::vector<Contact> contacts(double tolerance) override {
    gpu::ContactResult cr = engine_.contacts(tolerance);
    std::map<std::pair<int, int>, Contact> by_pair;
    for (auto& c : cr.pairs) by_pair[{c.a, c.b}] = {c.a, c.b, std::move(c.tris_a), std::move(c.tris_b), c.area, c.centroid, 0};
    // Press fits: faces that have passed each other by more than the tolerance (up to kPressDepth
    // tolerances) are in contact too, and their area is recorded as interference.
    std::vector<Eigen::AlignedBox3d> box(a_.parts.size());
    for (std::size_t i = 0; i < a_.parts.size(); ++i)
      for (Eigen::Index v = 0; v < a_.parts[i].V.rows(); ++v) box[i].extend(Eigen::Vector3d(a_.parts[i].V.row(v).transpose()));
    const int n = part_count();
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) {
        if (!box[static_cast<std::size_t>(i)].intersects(box[static_cast<std::size_t>(j)])) continue;
        const auto oi = engine_.overlap(i, j, tolerance, kPressDepth * tolerance);
        if (oi.empty()) continue;
        const auto oj = engine_.overlap(j, i, tolerance, kPressDepth * tolerance);
        if (oj.empty()) continue;
        Contact& c = by_pair[{i, j}];
        c.a = i;
        c.b = j;
        auto merge = [](std::vector<std::int32_t>& into, const std::vector<std::int32_t>& more) {
          std::vector<std::int32_t> u;
          std::set_union(into.begin(), into.end(), more.begin(), more.end(), std::back_inserter(u));
          into = std::move(u);
        };
        merge(c.elems_a, oi);
        merge(c.elems_b, oj);
        c.overlap_area = std::min(area(i, oi), area(j, oj));
        const double aa = area(i, c.elems_a), ab = area(j, c.elems_b);
        c.area = std::min(aa, ab);
        const int side = aa <= ab ? i : j;
        const auto& es = aa <= ab ? c.elems_a : c.elems_b;
        Eigen::Vector3d wc = Eigen::Vector3d::Zero();
        double w = 0;
        const Part& p = at(side);
        for (std::int32_t f : es) {
          const Eigen::Vector3d x = p.V.row(p.F(f, 0)), y = p.V.row(p.F(f, 1)), z = p.V.row(p.F(f, 2));
          const double af = 0.5 * (y - x).cross(z - x).norm();
          wc += af * (x + y + z) / 3.0;
          w += af;
        }
        c.centroid = w > 0 ? Eigen::Vector3d(wc / w) : wc;
      }
    std::vector<Contact> out;
    out.reserve(by_pair.size());
    for (auto& [k, c] : by_pair) out.push_back(std::move(c));
    return out;
  }

  Eigen::Vector3d normal(int part, std::int32_t f) const override {
    const Part& p = at(part);
    const Eigen::Vector3d a = p.V.row(p.F(f, 0)), b = p.V.row(p.F(f, 1)), c = p.V.row(p.F(f, 2));
    return (b - a).cross(c - a).normalized();
  }

  std::vector<std::vector<std::size_t>> adjacency(int part, const std::vector<std::int32_t>& tris) const override {
    // Triangles sharing a vertex.
    const Part& p = at(part);
    // (vertex, triangle) sorted by vertex: the triangles round a vertex are one run of it.
    std::vector<std::pair<std::int32_t, std::uint32_t>> at_vertex;
    at_vertex.reserve(3 * tris.size());
    for (std::size_t i = 0; i < tris.size(); ++i)
      for (int k = 0; k < 3; ++k) at_vertex.emplace_back(p.F(tris[i], k), static_cast<std::uint32_t>(i));
    std::sort(at_vertex.begin(), at_vertex.end());
    std::vector<std::vector<std::size_t>> nb(tris.size());
    std::vector<std::size_t> round;
    for (std::size_t i = 0; i < tris.size(); ++i) {
      round.clear();
      for (int k = 0; k < 3; ++k) {
        const std::int32_t v = p.F(tris[i], k);
        auto it = std::lower_bound(at_vertex.begin(), at_vertex.end(), std::pair<std::int32_t, std::uint32_t>{v, 0});
        for (; it != at_vertex.end() && it->first == v; ++it)
          if (it->second != i) round.push_back(it->second);
      }
      std::sort(round.begin(), round.end());
      round.erase(std::unique(round.begin(), round.end()), round.end());
      nb[i].assign(round.begin(), round.end());
    }
    return nb;
  }

  double area(int part, const std::vector<std::int32_t>& tris) const override {
    const Part& p = at(part);
    double sum = 0;
    for (std::int32_t f : tris) {
      const Eigen::Vector3d a = p.V.row(p.F(f, 0)), b = p.V.row(p.F(f, 1)), c = p.V.row(p.F(f, 2));
      sum += 0.5 * (b - a).cross(c - a).norm();
    }
    return sum;
  }

  OrientedPoints samples(int part, const std::vector<std::int32_t>& tris) const override {
    const Part& p = at(part);
    return samples_from_triangles(p.V, p.F, tris);
  }
  void samples_into(int part, const std::vector<std::int32_t>& tris, OrientedPoints& out) const override {
    const Part& p = at(part);
    samples_from_triangles(p.V, p.F, tris, out);
  }

  // The boundary loops of the patch, as their vertices (which lie on the CAD curve; chord midpoints do
  // not), in order.
  std::vector<std::vector<Eigen::Vector3d>> outline(int part, const std::vector<std::int32_t>& tris,
                                                    const Eigen::Vector3d&) const override {
    const Part& p = at(part);
    std::map<std::pair<std::int32_t, std::int32_t>, int> edges;
    for (std::int32_t f : tris)
      for (int k = 0; k < 3; ++k) {
        std::int32_t a = p.F(f, k), b = p.F(f, (k + 1) % 3);
        if (a > b) std::swap(a, b);
        ++edges[{a, b}];
      }
    std::map<std::int32_t, std::vector<std::int32_t>> next;
    for (const auto& [e, n] : edges)
      if (n == 1) {
        next[e.first].push_back(e.second);
        next[e.second].push_back(e.first);
      }
    std::set<std::pair<std::int32_t, std::int32_t>> used;
    std::vector<std::vector<Eigen::Vector3d>> loops;
    for (const auto& [start, nb] : next) {
      for (std::int32_t first : nb) {
        if (used.count({std::min(start, first), std::max(start, first)})) continue;
        std::vector<Eigen::Vector3d> pts;
        double len = 0;
        std::int32_t prev = start, cur = first;
        used.insert({std::min(start, first), std::max(start, first)});
        pts.push_back(p.V.row(start).transpose());
        for (std::size_t guard = 0; guard < edges.size() && cur != start; ++guard) {
          const Eigen::Vector3d a = p.V.row(prev).transpose(), b = p.V.row(cur).transpose();
          len += (b - a).norm();
          pts.push_back(b);
          std::int32_t nx = -1;
          for (std::int32_t c : next.at(cur))
            if (c != prev && !used.count({std::min(cur, c), std::max(cur, c)})) {
              nx = c;
              break;
            }
          if (nx < 0) break;
          used.insert({std::min(cur, nx), std::max(cur, nx)});
          prev = cur;
          cur = nx;
        }
        if (len > 0) loops.push_back(std::move(pts));
      }
    }
    return loops;
  }

  void set_reach(double reach) override { engine_.set_reach(reach); }
  void keep_tracking(const std::function<bool(int, int)>& keep) override { engine_.keep_tracking(keep); }
  double penetration_increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                              double stop_above, Eigen::Vector3d* where) override {
    return engine_.penetration_increase(moving, R, t, obstacles, stop_above, where);
  }
  bool penetrates(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                  double depth) override {
    return engine_.penetrates(moving, R, t, obstacles, depth);
  }
  double distance(int part, const Eigen::Vector3d& p, double cap) const override { return engine_.distance(part, p, cap); }
  double signed_distance(int part, const Eigen::Vector3d& p, double cap) const override { return engine_.signed_distance(part, p, cap); }
  double inside_share(int i, int j, double min_depth) const override {
    const Part& p = at(i);
    std::vector<std::int32_t> all(static_cast<std::size_t>(p.F.rows()));
    for (std::size_t f = 0; f < all.size(); ++f) all[f] = static_cast<std::int32_t>(f);
    const double total = area(i, all);
    // Any facing (180 degrees): depth, not contact, is the question.
    const double diag = (box_of(j).diagonal()).norm();
    return total > 0 ? area(i, engine_.overlap(i, j, min_depth, diag, 180)) / total : 0;
  }

 private:
  const Part& at(int i) const { return a_.parts[static_cast<std::size_t>(i)]; }
  Eigen::AlignedBox3d box_of(int i) const {
    Eigen::AlignedBox3d b;
    for (Eigen::Index v = 0; v < at(i).V.rows(); ++v) b.extend(Eigen::Vector3d(at(i).V.row(v).transpose()));
    return b;
  }
  const Assembly& a_;
  ContactEngine engine_;
  std::vector<double> volume_;
};

}  // namespace

std::unique_ptr<fit::Geometry> mesh_geometry(const Assembly& a, Backend backend) {
  return std::make_unique<MeshGeometry>(a, backend);
}

fit::ExtractResult extract(const Assembly& a, const fit::ExtractOptions& opt, Backend backend) {
  if (opt.step_tolerances <= 1) throw UsageError("trial-motion step must exceed the tolerance");
  const auto t0 = std::chrono::steady_clock::now();
  const auto g = mesh_geometry(a, backend);
  const double trees = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fit::ExtractResult r = fit::extract(*g, opt);
  r.phases.insert(r.phases.begin(), {"trees", trees});
  return r;
}

}  // namespace kx::gpu
