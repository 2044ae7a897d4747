#include "kx/export/mjcf.h"

#include "names.h"
#include "palette.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <map>
#include <sstream>

namespace kx {
namespace {

using Vec3 = Eigen::Vector3d;

/// Two unit vectors spanning the plane normal to n, with (u, v, n) right-handed.
std::pair<Vec3, Vec3> plane_basis(const Vec3& n) {
  const Vec3 pick = std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 u = (pick - pick.dot(n) * n).normalized();
  return {u, n.cross(u)};
}

std::string range(const std::pair<double, double>& r) { return num(r.first) + " " + num(r.second); }

class Writer {
 public:
  explicit Writer(const RobotTree& t) : t_(t), names_(false) {
    // MuJoCo's world body is "world": a link of that name is renamed (bodies, their geoms and meshes alike).
    names_.take("world");
    for (std::size_t i = 1; i < t.links.size(); ++i) body_[i] = names_.take(t.links[i].name == "world" ? "kx_world" : t.links[i].name);
  }

  std::string text(const std::string& folder) {
    o_ << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       << "<!-- Written by kinex from a kinex-model/1 model. Lengths in metres (the model's " << t_.units
       << " scaled by " << num(t_.scale) << "), angles in radians. -->\n"
       << "<!-- Body frames: a root's is the input frame; every other body's is the input frame moved to the axis point "
          "of its joint, same orientation; joint axes are the model's unit directions. -->\n"
       << "<!-- Inertials from the meshes at " << num(t_.density)
       << " kg/m^3 (uniform; the material is unknown), written explicitly. Gravity along -z of the input frame. -->\n"
       << "<mujoco model=\"" << xml_attr(t_.name) << "\">\n"
       << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n"
       << "  <option gravity=\"0 0 -9.81\"/>\n"
       << "  <asset>\n";
    for (std::size_t i = 1; i < t_.links.size(); ++i)
      if (!t_.links[i].mesh_file.empty() && !t_.links[i].flat)
        o_ << "    <mesh name=\"" << xml_attr(body_.at(i)) << "\" file=\"" << xml_attr(folder + "/" + t_.links[i].mesh_file) << "\"/>\n";
    o_ << "  </asset>\n"
       << "  <worldbody>\n";
    for (const std::size_t k : t_.child_joints(0)) body(k, 2);
    o_ << "  </worldbody>\n";
    if (!t_.neighbours.empty()) {
      o_ << "  <contact>\n";
      for (const auto& [a, b] : t_.neighbours)
        o_ << "    <exclude body1=\"" << xml_attr(body_.at(a)) << "\" body2=\"" << xml_attr(body_.at(b)) << "\"/>\n";
      o_ << "  </contact>\n";
    }
    o_ << "</mujoco>\n";
    return o_.str();
  }

 private:
  void joint(int depth, const std::string& name, const char* type, const Vec3& axis,
             const std::optional<std::pair<double, double>>& lim) {
    o_ << pad(depth) << "<joint name=\"" << xml_attr(name) << "\" type=\"" << type << "\" pos=\"0 0 0\"";
    if (std::string(type) != "ball") o_ << " axis=\"" << num3(axis) << "\"";
    if (lim) o_ << " limited=\"true\" range=\"" << range(*lim) << "\"";
    else o_ << " limited=\"false\"";
    o_ << "/>\n";
  }

  void body(std::size_t k, int depth) {
    const TreeJoint& j = t_.joints[k];
    const TreeLink& l = t_.links[j.child];
    const std::string& name = body_.at(j.child);
    o_ << pad(depth) << "<body name=\"" << xml_attr(name) << "\" pos=\"" << num3(j.xyz) << "\">\n";
    const int in = depth + 1;
    if (j.model_joint && j.needs_check) o_ << pad(in) << "<!-- needs_check: the geometry allows this joint; a designer may mean otherwise -->\n";
    switch (j.kind) {
      case TreeJointKind::Fixed: break;
      case TreeJointKind::Revolute: joint(in, j.name, "hinge", j.axis, j.turn); break;
      case TreeJointKind::Prismatic: joint(in, j.name, "slide", j.axis, j.slide); break;
      case TreeJointKind::Cylindrical:
        joint(in, j.aux_joints[0], "slide", j.axis, j.slide);
        joint(in, j.aux_joints[1], "hinge", j.axis, j.turn);
        break;
      case TreeJointKind::Spherical: joint(in, j.name, "ball", j.axis, std::nullopt); break;
      case TreeJointKind::Planar: {
        const auto [u, v] = plane_basis(j.axis);
        joint(in, j.aux_joints[0], "slide", u, std::nullopt);
        joint(in, j.aux_joints[1], "slide", v, std::nullopt);
        joint(in, j.aux_joints[2], "hinge", j.axis, std::nullopt);
        break;
      }
    }
    const MassProperties& mp = l.inertial;
    const Eigen::Matrix3d& I = mp.inertia;
    o_ << pad(in) << "<inertial pos=\"" << num3(mp.com) << "\" mass=\"" << num(mp.mass) << "\" fullinertia=\"" << num(I(0, 0))
       << " " << num(I(1, 1)) << " " << num(I(2, 2)) << " " << num(I(0, 1)) << " " << num(I(0, 2)) << " " << num(I(1, 2))
       << "\"/>\n";
    const auto c = exporter::link_colour(j.child - 1);
    const std::string rgba = num(c[0]) + " " + num(c[1]) + " " + num(c[2]) + " 1";
    if (!l.mesh_file.empty() && !l.flat) {
      o_ << pad(in) << "<geom name=\"" << xml_attr(name) << "\" type=\"mesh\" mesh=\"" << xml_attr(name) << "\" rgba=\"" << rgba
         << "\"/>\n";
    } else if (!l.mesh_file.empty()) {
      // MuJoCo collides a mesh by its convex hull, which a flat mesh has not: its bounding box, every side at
      // least 1% of the longest, instead.
      const Vec3 lo = l.V.colwise().minCoeff().transpose(), hi = l.V.colwise().maxCoeff().transpose();
      const Vec3 half = ((hi - lo).cwiseMax(std::max(0.01 * (hi - lo).maxCoeff(), 1e-6))) / 2;
      o_ << pad(in) << "<geom name=\"" << xml_attr(name) << "\" type=\"box\" pos=\"" << num3((lo + hi) / 2) << "\" size=\""
         << num3(half) << "\" rgba=\"" << rgba << "\"/>\n";
      warnings_.push_back("link " + display_name(l.name) + ": its mesh is flat (no convex hull for MuJoCo); the MJCF gives it its bounding box as a geom");
    }
    for (const std::size_t c : t_.child_joints(j.child)) body(c, in);
    o_ << pad(depth) << "</body>\n";
  }

  static std::string pad(int depth) { return std::string(static_cast<std::size_t>(depth) * 2, ' '); }

  const RobotTree& t_;
  exporter::Names names_;
  std::map<std::size_t, std::string> body_;  ///< link index -> body (and geom and mesh) name

 public:
  std::vector<std::string> warnings_;

 private:
  std::ostringstream o_;
};

}  // namespace

ExportResult write_mjcf(const RobotTree& t, const std::string& path) {
  ExportResult r;
  Writer w(t);
  r.files = write_model_files(t, path, true, [&](const std::string& folder) { return w.text(folder); });
  r.warnings = w.warnings_;
  return r;
}

}  // namespace kx
