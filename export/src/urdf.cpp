#include "kx/export/urdf.h"

#include "names.h"

#include <filesystem>
#include <optional>
#include <sstream>
#include <utility>

namespace kx {
namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

constexpr double kEffort = 1000;   // N or N m, placeholder
constexpr double kVelocity = 10;   // m/s or rad/s, placeholder
constexpr double kTinyMass = 1e-6;
constexpr double kTinyInertia = 1e-12;

struct UrdfJoint {
  std::string name, type, parent, child;
  Vec3 xyz = Vec3::Zero();  ///< metres, child frame in the parent frame
  std::optional<Vec3> axis;
  std::optional<std::pair<double, double>> limit;
};

void write_inertial(std::ostringstream& o, const MassProperties& in) {
  const Eigen::Matrix3d& I = in.inertia;
  o << "    <inertial>\n"
    << "      <origin xyz=\"" << num3(in.com) << "\" rpy=\"0 0 0\"/>\n"
    << "      <mass value=\"" << num(in.mass) << "\"/>\n"
    << "      <inertia ixx=\"" << num(I(0, 0)) << "\" ixy=\"" << num(I(0, 1)) << "\" ixz=\"" << num(I(0, 2)) << "\" iyy=\""
    << num(I(1, 1)) << "\" iyz=\"" << num(I(1, 2)) << "\" izz=\"" << num(I(2, 2)) << "\"/>\n"
    << "    </inertial>\n";
}

void write_link(std::ostringstream& o, const std::string& name, const std::string& mesh, const MassProperties& in) {
  o << "  <link name=\"" << xml_attr(name) << "\">\n";
  if (!mesh.empty()) {
    for (const char* tag : {"visual", "collision"})
      o << "    <" << tag << ">\n"
        << "      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n"
        << "      <geometry>\n"
        << "        <mesh filename=\"" << xml_attr(mesh) << "\"/>\n"
        << "      </geometry>\n"
        << "    </" << tag << ">\n";
  }
  write_inertial(o, in);
  o << "  </link>\n";
}

void write_joint(std::ostringstream& o, const UrdfJoint& j) {
  o << "  <joint name=\"" << xml_attr(j.name) << "\" type=\"" << j.type << "\">\n"
    << "    <origin xyz=\"" << num3(j.xyz) << "\" rpy=\"0 0 0\"/>\n"
    << "    <parent link=\"" << xml_attr(j.parent) << "\"/>\n"
    << "    <child link=\"" << xml_attr(j.child) << "\"/>\n";
  if (j.axis) o << "    <axis xyz=\"" << num3(*j.axis) << "\"/>\n";
  if (j.limit)
    o << "    <limit lower=\"" << num(j.limit->first) << "\" upper=\"" << num(j.limit->second) << "\" effort=\""
      << num(kEffort) << "\" velocity=\"" << num(kVelocity) << "\"/>\n";
  o << "  </joint>\n";
}

/// The mesh reference for a file in the meshes folder, as --mesh-uri asks.
std::string mesh_reference(const std::string& uri, const fs::path& model, const std::string& folder, const std::string& file) {
  if (uri.empty()) return folder + "/" + file;
  if (uri == "file") {
    std::error_code ec;
    fs::path abs = fs::absolute(model, ec).parent_path() / folder / file;
    std::string s("file://");
    s += abs.lexically_normal().string();
    return s;
  }
  std::string s = uri;
  if (s.back() != '/') s += '/';
  s += folder;
  s += '/';
  s += file;
  return s;
}

}  // namespace

void check_mesh_uri(const std::string& uri) {
  if (uri.empty() || uri == "file") return;
  const std::string pkg = "package://";
  if (uri.rfind(pkg, 0) == 0 && uri.size() > pkg.size()) {
    std::string name = uri.substr(pkg.size());
    while (!name.empty() && name.back() == '/') name.pop_back();
    bool ok = !name.empty();
    for (const char c : name) ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' || c == '/');
    if (ok) return;
  }
  throw UsageError("--mesh-uri " + uri + ": expected file or package://NAME (NAME of letters, digits, _ - . /)");
}

UrdfResult write_urdf(const RobotTree& t, const std::string& path, const UrdfOptions& opt) {
  check_mesh_uri(opt.mesh_uri);
  UrdfResult result;
  const fs::path target(path);

  std::vector<UrdfJoint> joints, fixed;
  std::vector<std::string> added;
  for (const TreeJoint& j : t.joints) {
    const std::string& P = t.links[j.parent].name;
    const std::string& C = t.links[j.child].name;
    switch (j.kind) {
      case TreeJointKind::Fixed:
        fixed.push_back({j.name, "fixed", P, C, j.xyz, std::nullopt, std::nullopt});
        break;
      case TreeJointKind::Revolute:
        joints.push_back({j.name, j.turn ? "revolute" : "continuous", P, C, j.xyz, j.axis, j.turn});
        break;
      case TreeJointKind::Prismatic:
        joints.push_back({j.name, "prismatic", P, C, j.xyz, j.axis, j.slide});
        break;
      case TreeJointKind::Cylindrical: {
        const std::string& S = j.aux_links[0];
        added.push_back(S);
        joints.push_back({j.aux_joints[0], "prismatic", P, S, j.xyz, j.axis, j.slide});
        joints.push_back({j.aux_joints[1], j.turn ? "revolute" : "continuous", S, C, Vec3::Zero(), j.axis, j.turn});
        break;
      }
      case TreeJointKind::Spherical: {
        const std::string &X = j.aux_links[0], &Y = j.aux_links[1];
        added.push_back(X);
        added.push_back(Y);
        joints.push_back({j.aux_joints[0], "continuous", P, X, j.xyz, Vec3(1, 0, 0), std::nullopt});
        joints.push_back({j.aux_joints[1], "continuous", X, Y, Vec3::Zero(), Vec3(0, 1, 0), std::nullopt});
        joints.push_back({j.aux_joints[2], "continuous", Y, C, Vec3::Zero(), Vec3(0, 0, 1), std::nullopt});
        result.warnings.push_back("joint " + display_name(j.name) +
                                  ": URDF has no ball joint; written as three continuous joints about x, y, z through "
                                  "two added links");
        break;
      }
      case TreeJointKind::Planar:
        joints.push_back({j.name, "planar", P, C, j.xyz, j.axis, std::nullopt});
        break;
    }
  }

  const std::vector<std::string> files = write_model_files(t, path, true, [&](const std::string& folder) {
    std::ostringstream o;
    o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<!-- Written by kinex from a kinex-model/1 model. -->\n"
      << "<!-- Lengths in metres: the model's coordinates (" << (t.units == "m" ? "metres" : t.units) << ") are scaled by "
      << num(t.scale)
      << " in every origin, slide limit and mesh vertex (the meshes are written scaled; no mesh scale). Angles in radians. -->\n"
      << "<!-- Link frames: a root's frame is the input frame; every other link's frame is the input frame moved to the axis "
         "point of the joint that holds it, with the same orientation. Joint axes are unit vectors in those frames. -->\n"
      << "<!-- Inertials: from the link's meshes at a uniform density of " << num(t.density)
      << " kg/m^3 (the material is unknown): volume, centre of mass and inertia tensor about it by the divergence theorem "
         "(a part whose mesh is open or self-intersecting by its convex hull). Links added for the URDF tree ("
      << xml_attr(t.links[0].name) << ", slide and ball links) carry a tiny placeholder mass. -->\n"
      << "<!-- Joint effort and velocity limits are placeholders: kinex reads geometry only. -->\n"
      << "<robot name=\"" << xml_attr(t.name) << "\">\n";
    MassProperties tiny;
    tiny.mass = kTinyMass;
    tiny.inertia = Eigen::Matrix3d::Identity() * kTinyInertia;
    for (const TreeLink& l : t.links)
      write_link(o, l.name, l.mesh_file.empty() ? std::string() : mesh_reference(opt.mesh_uri, target, folder, l.mesh_file),
                 l.model_link ? l.inertial : tiny);
    for (const std::string& n : added) write_link(o, n, "", tiny);
    for (const UrdfJoint& j : fixed) write_joint(o, j);
    for (const UrdfJoint& j : joints) write_joint(o, j);
    o << "</robot>\n";
    return o.str();
  });
  result.files = files;
  return result;
}

UrdfResult write_urdf(const Model& m, const Assembly& a, const std::string& path, const ExportOptions& eo, const UrdfOptions& opt) {
  const RobotTree t = build_robot_tree(m, a, eo);
  UrdfResult r = write_urdf(t, path, opt);
  r.warnings.insert(r.warnings.begin(), t.warnings.begin(), t.warnings.end());
  return r;
}

}  // namespace kx
