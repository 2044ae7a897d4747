#include "brep_cues.h"

#include "kx/core/angles.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>

namespace kx::fit {
namespace {

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = a.normalized(), v = b.normalized();  // atan2: exact for small angles too, unlike acos
  return std::atan2(u.cross(v).norm(), std::abs(u.dot(v))) * kDegPerRad;
}

double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const Eigen::Vector3d& q) {
  const Eigen::Vector3d v = q - p;
  return (v - v.dot(d) * d).norm();
}

Eigen::Vector3d canonical(Eigen::Vector3d d) {  // as extraction writes directions: largest component positive
  int k = 0;
  d.cwiseAbs().maxCoeff(&k);
  return d[k] < 0 ? Eigen::Vector3d(-d) : d;
}

// The contact's elements of one side, grouped by the B-rep face they came from.
struct FaceTouch {
  int part;
  const BrepFace* face;
  double area;
};

std::vector<FaceTouch> touched_faces(const Geometry& g, const std::vector<const Contact*>& cs) {
  std::vector<FaceTouch> out;
  for (const Contact* c : cs)
    for (int side = 0; side < 2; ++side) {
      const int part = side ? c->b : c->a;
      const BrepView v = g.brep(part);
      if (!v) continue;
      std::map<std::int32_t, std::vector<std::int32_t>> by_face;
      for (std::int32_t e : side ? c->elems_b : c->elems_a)
        if (e >= 0 && static_cast<std::size_t>(e) < v.face_of->size()) by_face[(*v.face_of)[static_cast<std::size_t>(e)]].push_back(e);
      for (const auto& [f, elems] : by_face)
        if (f >= 0 && static_cast<std::size_t>(f) < v.faces->size()) out.push_back({part, &(*v.faces)[static_cast<std::size_t>(f)], g.area(part, elems)});
    }
  return out;
}

}  // namespace

bool apply_brep_cue(const Geometry& g, const std::vector<const Contact*>& cs, const Eigen::Vector3d& centroid, double tolerance,
                    double max_deg, AxisReadingRef r) {
  const bool ring = r.cue == "ring" || r.cue == "two_rings";
  if (!ring && r.cue != "cylinder") return false;
  const std::vector<FaceTouch> faces = touched_faces(g, cs);
  if (faces.empty()) return false;
  const Eigen::Vector3d mesh_dir = r.direction.normalized();
  if (!ring) {
    // The axis-symmetric face with the most contact area among those on the mesh fit's axis.
    const FaceTouch* best = nullptr;
    for (const FaceTouch& f : faces) {
      const BrepFace& b = *f.face;
      if (b.kind != BrepFace::Kind::Cylinder && b.kind != BrepFace::Kind::Cone && b.kind != BrepFace::Kind::Torus) continue;
      if (angle_deg(b.direction, mesh_dir) > max_deg) continue;
      if (line_distance(b.point, b.direction.normalized(), r.point) > std::max(4 * tolerance, 0.1 * b.radius)) continue;
      if (!best || f.area > best->area) best = &f;
    }
    if (!best) return false;
    const BrepFace& b = *best->face;
    const Eigen::Vector3d d = canonical(b.direction.normalized());
    r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(d, mesh_dir));
    r.direction = d;
    r.point = b.point + (centroid - b.point).dot(d) * d;
    if (b.kind == BrepFace::Kind::Cylinder) r.radius = b.radius;
    r.cue = "brep_cylinder";
    return true;
  }
  // A ring: the circular edge of a touched plane face on the ring's axis, of the radius nearest the fit's.
  const double fit_radius = r.radius.value_or(0.0);
  const BrepCircle* best = nullptr;
  double best_diff = INFINITY;
  for (const FaceTouch& f : faces) {
    if (f.face->kind != BrepFace::Kind::Plane) continue;
    for (const BrepCircle& c : f.face->circles) {
      if (angle_deg(c.normal, mesh_dir) > max_deg) continue;
      if (line_distance(r.point, mesh_dir, c.centre) > std::max(4 * tolerance, 0.05 * c.radius)) continue;
      const double diff = std::abs(c.radius - fit_radius);
      if (diff > std::max(4 * tolerance, 0.1 * c.radius)) continue;
      if (diff < best_diff) best_diff = diff, best = &c;
    }
  }
  if (!best) return false;
  const Eigen::Vector3d d = canonical(best->normal.normalized());
  r.cue_agreement_deg = std::max(r.cue_agreement_deg.value_or(0.0), angle_deg(d, mesh_dir));
  r.direction = d;
  r.point = best->centre + (centroid - best->centre).dot(d) * d;
  r.radius = best->radius;
  r.cue = "brep_circle";
  return true;
}

}  // namespace kx::fit
