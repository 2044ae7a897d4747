#include "kx/export/sdf.h"

#include "names.h"

#include <Eigen/Geometry>

#include <map>
#include <sstream>

namespace kx {
namespace {

using Vec3 = Eigen::Vector3d;

constexpr double kEffort = 1000;  // placeholders: kinex reads geometry only
constexpr double kVelocity = 10;

std::pair<Vec3, Vec3> plane_basis(const Vec3& n) {
  const Vec3 pick = std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 u = (pick - pick.dot(n) * n).normalized();
  return {u, n.cross(u)};
}

/// A name SDF accepts (see sdf.h).
std::string sdf_safe(std::string s) {
  for (char& c : s)
    if (c == ':') c = '_';
  const bool dunder = s.size() >= 4 && s.rfind("__", 0) == 0 && s.compare(s.size() - 2, 2, "__") == 0;
  if (s.empty() || s == "world" || dunder) s.insert(0, "kx_");
  return s;
}

class Writer {
 public:
  explicit Writer(const RobotTree& t) : t_(t), names_(false) {
    names_.take("world");
    for (std::size_t i = 1; i < t.links.size(); ++i) link_[i] = names_.take(sdf_safe(t.links[i].name));
  }

  std::string text(const std::string& folder) {
    o_ << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       << "<!-- Written by kinex from a kinex-model/1 model. Lengths in metres (the model's " << t_.units << " scaled by "
       << num(t_.scale) << "), angles in radians. Link poses in the model frame (the input frame); joint frames are their "
          "child links' (at the axis point); axes in the model frame. Inertials from the meshes at "
       << num(t_.density) << " kg/m^3 (uniform; the material is unknown). Effort and velocity limits are placeholders. -->\n"
       << "<sdf version=\"1.9\">\n"
       << "  <model name=\"" << xml_attr(sdf_safe(t_.name)) << "\">\n";
    for (std::size_t i = 1; i < t_.links.size(); ++i) {
      const TreeLink& l = t_.links[i];
      link(link_[i], l.origin, l.inertial, l.mesh_file.empty() ? std::string() : folder + "/" + l.mesh_file);
    }
    for (const TreeJoint& j : t_.joints) joint_of(j);
    o_ << "  </model>\n"
       << "</sdf>\n";
    return o_.str();
  }

 private:
  void link(const std::string& name, const Vec3& pose, const MassProperties& mp, const std::string& mesh) {
    const Eigen::Matrix3d& I = mp.inertia;
    o_ << "    <link name=\"" << xml_attr(name) << "\">\n"
       << "      <pose>" << num3(pose) << " 0 0 0</pose>\n"
       << "      <inertial>\n"
       << "        <pose>" << num3(mp.com) << " 0 0 0</pose>\n"
       << "        <mass>" << num(mp.mass) << "</mass>\n"
       << "        <inertia><ixx>" << num(I(0, 0)) << "</ixx><ixy>" << num(I(0, 1)) << "</ixy><ixz>" << num(I(0, 2))
       << "</ixz><iyy>" << num(I(1, 1)) << "</iyy><iyz>" << num(I(1, 2)) << "</iyz><izz>" << num(I(2, 2)) << "</izz></inertia>\n"
       << "      </inertial>\n";
    if (!mesh.empty())
      for (const char* tag : {"visual", "collision"})
        o_ << "      <" << tag << " name=\"" << tag << "\"><geometry><mesh><uri>" << xml_attr(mesh)
           << "</uri></mesh></geometry></" << tag << ">\n";
    o_ << "    </link>\n";
  }

  std::string added_link(const std::string& want, const Vec3& pose) {
    const std::string n = names_.take(sdf_safe(want));
    MassProperties tiny;
    link(n, pose, tiny, "");
    return n;
  }

  void joint(const std::string& name, const char* type, const std::string& parent, const std::string& child,
             const std::optional<Vec3>& axis, const std::optional<std::pair<double, double>>& lim) {
    o_ << "    <joint name=\"" << xml_attr(names_.take(sdf_safe(name))) << "\" type=\"" << type << "\">\n"
       << "      <parent>" << xml_attr(parent) << "</parent>\n"
       << "      <child>" << xml_attr(child) << "</child>\n";
    if (axis) {
      o_ << "      <axis>\n"
         << "        <xyz expressed_in=\"__model__\">" << num3(*axis) << "</xyz>\n";
      if (lim)
        o_ << "        <limit><lower>" << num(lim->first) << "</lower><upper>" << num(lim->second) << "</upper><effort>"
           << num(kEffort) << "</effort><velocity>" << num(kVelocity) << "</velocity></limit>\n";
      o_ << "      </axis>\n";
    }
    o_ << "    </joint>\n";
  }

  void joint_of(const TreeJoint& j) {
    const std::string P = j.parent == 0 ? std::string("world") : link_.at(j.parent);
    const std::string& C = link_.at(j.child);
    const Vec3 at = t_.links[j.child].origin;
    switch (j.kind) {
      case TreeJointKind::Fixed: joint(j.name, "fixed", P, C, std::nullopt, std::nullopt); break;
      case TreeJointKind::Revolute: joint(j.name, j.turn ? "revolute" : "continuous", P, C, j.axis, j.turn); break;
      case TreeJointKind::Prismatic: joint(j.name, "prismatic", P, C, j.axis, j.slide); break;
      case TreeJointKind::Cylindrical: {
        const std::string S = added_link(j.aux_links[0], at);
        joint(j.aux_joints[0], "prismatic", P, S, j.axis, j.slide);
        joint(j.aux_joints[1], j.turn ? "revolute" : "continuous", S, C, j.axis, j.turn);
        break;
      }
      case TreeJointKind::Spherical: joint(j.name, "ball", P, C, std::nullopt, std::nullopt); break;
      case TreeJointKind::Planar: {
        const auto [u, v] = plane_basis(j.axis);
        const std::string U = added_link(j.aux_links[0], at), V = added_link(j.aux_links[1], at);
        joint(j.aux_joints[0], "prismatic", P, U, u, std::nullopt);
        joint(j.aux_joints[1], "prismatic", U, V, v, std::nullopt);
        joint(j.aux_joints[2], "continuous", V, C, j.axis, std::nullopt);
        break;
      }
    }
  }

  const RobotTree& t_;
  exporter::Names names_;
  std::map<std::size_t, std::string> link_;
  std::ostringstream o_;
};

}  // namespace

ExportResult write_sdf(const RobotTree& t, const std::string& path) {
  ExportResult r;
  r.files = write_model_files(t, path, true, [&](const std::string& folder) { return Writer(t).text(folder); });
  return r;
}

}  // namespace kx
