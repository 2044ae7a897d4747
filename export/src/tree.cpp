#include "kx/export/tree.h"

#include "mass.h"
#include "names.h"

#include "kx/mesh/io.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>
#include <set>
#include <system_error>

namespace kx {
namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;
using exporter::VolumeIntegrals;

constexpr double kTinyMass = 1e-6;      // kg, for links without a mesh
constexpr double kTinyInertia = 1e-12;  // kg m^2
constexpr double kTwoPi = 2 * std::numbers::pi;
constexpr double kRegular = 1e-6;       // of the trace, added to each principal moment

double unit_scale(const std::string& u) {
  if (u == "mm") return 0.001;
  if (u == "cm") return 0.01;
  if (u == "m") return 1.0;
  if (u == "in") return 0.0254;
  throw InputError("model: unknown unit '" + u + "' (expected mm, cm, m or in)");
}

void check_limits(const std::optional<Limits>& l, const std::string& joint, const char* what) {
  if (!l) return;
  if ((l->lower && !std::isfinite(*l->lower)) || (l->upper && !std::isfinite(*l->upper)))
    throw InputError("model: joint " + display_name(joint) + ": non-finite " + what);
  if (l->lower && l->upper && *l->lower > *l->upper)
    throw InputError("model: joint " + display_name(joint) + ": " + what + " lower above upper");
}

/// Turn limits: nullopt for a free turn; a single stop leaves one full turn to the other side.
std::optional<std::pair<double, double>> turn_limit(const std::optional<Limits>& l, const std::string& joint,
                                                    std::vector<std::string>& warnings) {
  if (!l || (!l->lower && !l->upper)) return std::nullopt;
  if (l->lower && l->upper) return std::pair{*l->lower, *l->upper};
  const double lo = l->lower ? *l->lower : *l->upper - kTwoPi;
  const double hi = l->upper ? *l->upper : *l->lower + kTwoPi;
  warnings.push_back("joint " + display_name(joint) + ": turn stopped on one side only; limit set to [" + num(lo) + ", " +
                     num(hi) + "] rad (one full turn between the two sides of the stop)");
  return std::pair{lo, hi};
}

/// Slide limits in metres; a side not measured spans the assembly's bounding-box diagonal.
std::pair<double, double> slide_limit(const std::optional<Limits>& l, double scale, double diagonal_m,
                                      const std::string& joint, std::vector<std::string>& warnings) {
  const bool has_lo = l && l->lower, has_hi = l && l->upper;
  const double lo = has_lo ? *l->lower * scale : -diagonal_m;
  const double hi = has_hi ? *l->upper * scale : diagonal_m;
  const std::string why = " m (the assembly's bounding-box diagonal)";
  if (!has_lo && !has_hi)
    warnings.push_back("joint " + display_name(joint) + ": no measured travel; limit set to +-" + num(diagonal_m) + why);
  else if (!has_lo)
    warnings.push_back("joint " + display_name(joint) + ": no measured travel in the negative direction; lower limit set to " +
                       num(lo) + why);
  else if (!has_hi)
    warnings.push_back("joint " + display_name(joint) + ": no measured travel in the positive direction; upper limit set to " +
                       num(hi) + why);
  return {lo, hi};
}

std::string robot_name(const std::string& source) {
  std::string s = source;
  while (s.size() > 1 && (s.back() == '/' || s.back() == '\\')) s.pop_back();
  const std::size_t cut = s.find_last_of("/\\");
  if (cut != std::string::npos) s = s.substr(cut + 1);
  s = xml_clean(s);
  return s.empty() ? "kinex" : s;
}

/// A solid box's integrals over the bounds of V, every side at least 1% of the longest (and 1 um).
VolumeIntegrals floored_box(const Vertices& V) {
  Vec3 lo = V.colwise().minCoeff().transpose(), hi = V.colwise().maxCoeff().transpose();
  const Vec3 d = hi - lo;
  const double floor = std::max(0.01 * d.maxCoeff(), 1e-6);
  const Vec3 c = (lo + hi) / 2, half = d.cwiseMax(floor) / 2;
  return exporter::box_integrals(c - half, c + half);
}

/// One part's integrals (metres, link frame), with a warning where the mesh itself cannot be used.
VolumeIntegrals part_integrals(const Vertices& V, const Faces& F, const std::string& link, const std::string& part,
                               std::string& method, std::vector<std::string>& warnings) {
  VolumeIntegrals mesh = exporter::mesh_integrals(V, F);
  const std::size_t open = exporter::unpaired_edges(V, F);
  if (open == 0 && mesh.volume < 0) {  // closed but inside out: the same solid
    mesh.volume = -mesh.volume, mesh.first = -mesh.first, mesh.second = -mesh.second;
  }
  const auto hull = exporter::convex_hull(V);
  const VolumeIntegrals h = hull ? exporter::mesh_integrals(hull->first, hull->second) : VolumeIntegrals{};
  const double hull_volume = hull ? h.volume : 0;
  const std::string who = "link " + display_name(link) + ": part " + display_name(part) + ": ";
  std::string why;
  if (open > 0)
    why = "mesh not closed (" + std::to_string(open) + " edges without a matching opposite edge)";
  else if (!(mesh.volume > 0))
    why = "mesh encloses no volume";
  else if (hull && mesh.volume > hull_volume * (1 + 1e-6))
    why = "mesh self-intersecting (its volume " + num(mesh.volume) + " m^3 exceeds its convex hull's " + num(hull_volume) + ")";
  if (why.empty()) return mesh;
  if (hull && hull_volume > 0) {
    warnings.push_back(who + why + "; mass properties from its convex hull (" + num(hull_volume) + " m^3)");
    if (method != "box") method = "hull";
    return h;
  }
  warnings.push_back(who + why + " and its convex hull is flat; mass properties from its bounding box (every side at "
                     "least 1% of the longest)");
  method = "box";
  return floored_box(V);
}

MassProperties mass_properties(const VolumeIntegrals& in, double density, std::string method) {
  MassProperties mp;
  mp.method = std::move(method);
  mp.volume = in.volume;
  mp.mass = std::max(in.volume * density, kTinyMass);
  if (!(in.volume > 0)) return mp;
  mp.com = in.first / in.volume;
  // Second moments about the centre of mass, then I = tr(C) 1 - C.
  const Eigen::Matrix3d c = (in.second - in.volume * mp.com * mp.com.transpose()) * density;
  Eigen::Matrix3d I = Eigen::Matrix3d::Identity() * c.trace() - c;
  I = (I + I.transpose()) / 2;
  // Principal moments kept positive and strictly within the triangle inequality.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
  Vec3 l = es.eigenvalues().cwiseMax(0.0);
  const double add = l.sum() > 0 ? kRegular * l.sum() : kTinyInertia;
  l.array() += add;
  for (int k = 0; k < 3; ++k) {
    const double others = l.sum() - l[k];
    if (l[k] > others) l[k] = others;  // a sheet's moments meet the inequality with equality; rounding may cross it
  }
  mp.inertia = es.eigenvectors() * l.asDiagonal() * es.eigenvectors().transpose();
  mp.inertia = (mp.inertia + mp.inertia.transpose()) / 2;
  return mp;
}

}  // namespace

std::string display_name(const std::string& s) { return exporter::display(s); }
std::string xml_clean(const std::string& s) { return exporter::xml_clean(s); }
std::string xml_attr(const std::string& s) { return exporter::attr(s); }

std::string num(double v) {
  if (v == 0) v = 0;
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string num3(const Vec3& v) {
  std::string s = num(v.x());
  s += ' ';
  s += num(v.y());
  s += ' ';
  s += num(v.z());
  return s;
}

std::vector<std::size_t> RobotTree::child_joints(std::size_t link) const {
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < joints.size(); ++k)
    if (joints[k].parent == link) out.push_back(k);
  return out;
}

RobotTree build_robot_tree(const Model& m, const Assembly& a, const ExportOptions& opt) {
  if (!std::isfinite(opt.density) || opt.density <= 0)
    throw UsageError("--density " + num(opt.density) + ": must be a finite number of kg/m^3 above 0");
  RobotTree t;
  t.units = m.units;
  t.scale = unit_scale(m.units);
  t.density = opt.density;
  t.name = robot_name(m.source);
  const double scale = t.scale;

  // Links and their parts.
  std::map<std::string, std::size_t> link_index;
  for (std::size_t i = 0; i < m.links.size(); ++i) {
    if (m.links[i].name.empty()) throw InputError("model: a link has an empty name");
    if (!link_index.emplace(m.links[i].name, i).second)
      throw InputError("model: link " + display_name(m.links[i].name) + " appears twice");
  }
  std::map<std::string, const Part*> part_by_name;
  for (const Part& p : a.parts) part_by_name.emplace(p.name, &p);
  std::vector<std::vector<const Part*>> link_parts(m.links.size());
  for (std::size_t i = 0; i < m.links.size(); ++i)
    for (const std::string& pn : m.links[i].parts) {
      const auto it = part_by_name.find(pn);
      if (it == part_by_name.end())
        throw InputError("model: link " + display_name(m.links[i].name) + ": part " + display_name(pn) + " is not in the assembly");
      link_parts[i].push_back(it->second);
    }

  // Joints: checked, then accepted into the tree unless they give a link a second parent or close a loop.
  auto index_of = [&](const std::string& link, const ModelJoint& j) {
    const auto it = link_index.find(link);
    if (it == link_index.end()) throw InputError("model: joint " + display_name(j.name) + ": unknown link " + display_name(link));
    return it->second;
  };
  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::vector<std::size_t> parent_joint(m.links.size(), kNone);
  std::vector<bool> accepted(m.joints.size(), false);
  for (std::size_t k = 0; k < m.joints.size(); ++k) {
    const ModelJoint& j = m.joints[k];
    const std::size_t p = index_of(j.parent, j), c = index_of(j.child, j);
    if (!j.point.allFinite()) throw InputError("model: joint " + display_name(j.name) + ": non-finite axis point");
    if (j.type != JointType::Spherical && (!j.direction.allFinite() || j.direction.norm() == 0))
      throw InputError("model: joint " + display_name(j.name) + ": axis direction is zero or non-finite");
    check_limits(j.limits, j.name, "limits");
    check_limits(j.turn_limits, j.name, "turn limits");
    bool loop = c == p || parent_joint[c] != kNone;
    for (std::size_t x = p; !loop && x != kNone;
         x = parent_joint[x] == kNone ? kNone : link_index.at(m.joints[parent_joint[x]].parent))
      loop = x == c;
    if (loop) {
      t.warnings.push_back("joint " + display_name(j.name) + ": link " + display_name(j.child) +
                           " already has a parent or the joint closes a loop; a tree cannot hold it, so it is left out");
      continue;
    }
    parent_joint[c] = k;
    accepted[k] = true;
  }

  // Link frames: the input frame, moved to the axis point of the joint that holds the link.
  std::vector<Vec3> origin(m.links.size(), Vec3::Zero());
  for (std::size_t i = 0; i < m.links.size(); ++i)
    if (parent_joint[i] != kNone) origin[i] = m.joints[parent_joint[i]].point;

  // Names: clean model names first, then cleaned ones, then the added links.
  exporter::Names link_names(false);
  std::vector<std::string> lname(m.links.size());
  for (std::size_t i = 0; i < m.links.size(); ++i)
    if (xml_clean(m.links[i].name) == m.links[i].name) lname[i] = link_names.take(m.links[i].name);
  for (std::size_t i = 0; i < m.links.size(); ++i)
    if (lname[i].empty()) lname[i] = link_names.take(xml_clean(m.links[i].name));
  const std::string world = link_names.take("kinex_world");

  exporter::Names joint_names(false);
  auto single = [&](const ModelJoint& j) {
    return j.type == JointType::Revolute || j.type == JointType::Prismatic || j.type == JointType::Planar;
  };
  std::vector<std::string> jname(m.joints.size());
  for (int pass = 0; pass < 2; ++pass)
    for (std::size_t k = 0; k < m.joints.size(); ++k) {
      const ModelJoint& j = m.joints[k];
      const std::string clean = xml_clean(j.name);
      if (!accepted[k] || !single(j) || clean.empty() || !jname[k].empty() || (pass == 0 && clean != j.name)) continue;
      jname[k] = joint_names.take(clean);
    }
  auto joint_name = [&](const std::string& want, const std::string& parent, const std::string& child) {
    const std::string clean = xml_clean(want);
    return joint_names.take(clean.empty() ? parent + "__" + child : clean);
  };

  // The world link, then the model's links.
  t.links.resize(m.links.size() + 1);
  t.links[0].name = world;
  for (std::size_t i = 0; i < m.links.size(); ++i) {
    TreeLink& l = t.links[i + 1];
    l.name = lname[i];
    l.model_link = i;
    l.origin = origin[i] * scale;
    for (const Part* p : link_parts[i]) l.parts.push_back(p->name);
  }

  const double diagonal_m = bounds(a).diagonal() * scale;
  for (std::size_t k = 0; k < m.joints.size(); ++k) {
    if (!accepted[k]) continue;
    const ModelJoint& j = m.joints[k];
    const std::size_t p = link_index.at(j.parent), c = link_index.at(j.child);
    const std::string& P = lname[p];
    const std::string& C = lname[c];
    TreeJoint tj;
    tj.parent = p + 1;
    tj.child = c + 1;
    tj.model_joint = k;
    tj.needs_check = j.needs_check;
    tj.xyz = (origin[c] - origin[p]) * scale;
    tj.axis = j.type == JointType::Spherical ? Vec3(0, 0, 1) : Vec3(j.direction.normalized());
    const std::string base = xml_clean(j.name).empty() ? P + "__" + C : j.name;
    switch (j.type) {
      case JointType::Revolute:
        tj.kind = TreeJointKind::Revolute;
        tj.turn = turn_limit(j.limits, j.name, t.warnings);
        break;
      case JointType::Prismatic:
        tj.kind = TreeJointKind::Prismatic;
        tj.slide = slide_limit(j.limits, scale, diagonal_m, j.name, t.warnings);
        break;
      case JointType::Cylindrical:
        tj.kind = TreeJointKind::Cylindrical;
        tj.slide = slide_limit(j.limits, scale, diagonal_m, j.name, t.warnings);
        tj.turn = turn_limit(j.turn_limits, j.name, t.warnings);
        tj.aux_links = {link_names.take(C + "__slide")};
        tj.aux_joints = {joint_name(base + "__slide", P, tj.aux_links[0]), joint_name(base + "__turn", tj.aux_links[0], C)};
        break;
      case JointType::Spherical:
        tj.kind = TreeJointKind::Spherical;
        tj.aux_links = {link_names.take(C + "__x"), link_names.take(C + "__y")};
        tj.aux_joints = {joint_name(base + "__x", P, tj.aux_links[0]), joint_name(base + "__y", tj.aux_links[0], tj.aux_links[1]),
                         joint_name(base + "__z", tj.aux_links[1], C)};
        break;
      case JointType::Planar:
        tj.kind = TreeJointKind::Planar;
        break;
    }
    tj.name = jname[k].empty() ? joint_name(base, P, C) : jname[k];
    if (j.type == JointType::Planar) {
      tj.aux_links = {link_names.take(C + "__u"), link_names.take(C + "__v")};
      tj.aux_joints = {joint_name(base + "__u", P, tj.aux_links[0]), joint_name(base + "__v", tj.aux_links[0], tj.aux_links[1]),
                       joint_name(base + "__turn", tj.aux_links[1], C)};
    }
    t.links[c + 1].parent_joint = t.joints.size();
    t.links[c + 1].needs_check = j.needs_check;
    t.joints.push_back(std::move(tj));
  }

  // Every link no joint holds hangs on the world: the model's roots first.
  std::vector<bool> on_world(m.links.size(), false);
  auto hang = [&](std::size_t i) {
    if (parent_joint[i] != kNone || on_world[i]) return;
    on_world[i] = true;
    TreeJoint f;
    f.name = joint_names.take(world + "__" + lname[i]);
    f.kind = TreeJointKind::Fixed;
    f.parent = 0;
    f.child = i + 1;
    f.xyz = origin[i] * scale;  // a root's frame is the input frame (origin zero)
    t.links[i + 1].parent_joint = t.joints.size();
    t.joints.push_back(std::move(f));
  };
  for (const std::string& r : m.roots) {
    const auto it = link_index.find(r);
    if (it == link_index.end()) throw InputError("model: root " + display_name(r) + " is not a link");
    hang(it->second);
  }
  for (std::size_t i = 0; i < m.links.size(); ++i) hang(i);

  // Meshes (metres, link frame), their file names, and mass properties.
  exporter::Names files(true, exporter::kMaxFileName);
  std::vector<std::pair<Vec3, Vec3>> box(t.links.size());
  for (std::size_t i = 0; i < m.links.size(); ++i) {
    TreeLink& l = t.links[i + 1];
    Eigen::Index nv = 0, nf = 0;
    for (const Part* p : link_parts[i]) nv += p->V.rows(), nf += p->F.rows();
    if (nf == 0) continue;
    l.V.resize(nv, 3);
    l.F.resize(nf, 3);
    Eigen::Index v0 = 0, f0 = 0;
    VolumeIntegrals sum;
    std::string method = "mesh";
    for (const Part* p : link_parts[i]) {
      const Vertices pv = (p->V.rowwise() - origin[i].transpose()) * scale;
      l.V.middleRows(v0, p->V.rows()) = pv;
      l.F.middleRows(f0, p->F.rows()) = p->F.array() + static_cast<std::int32_t>(v0);
      l.part_faces.push_back(p->F.rows());
      if (p->F.rows() > 0) sum += part_integrals(pv, p->F, l.name, p->name, method, t.warnings);
      v0 += p->V.rows();
      f0 += p->F.rows();
    }
    l.inertial = mass_properties(sum, t.density, method);
    l.flat = !exporter::convex_hull(l.V).has_value();
    l.mesh_file = files.take(safe_file_name(l.name)) + ".stl";
    box[i + 1] = {l.V.colwise().minCoeff().transpose() + l.origin, l.V.colwise().maxCoeff().transpose() + l.origin};
  }

  // Touching neighbours: overlapping boxes, grown by the contact tolerance.
  const double grow = (m.tolerance > 0 ? m.tolerance : 2e-4 * bounds(a).diagonal()) * scale;
  for (std::size_t i = 1; i < t.links.size(); ++i)
    for (std::size_t k = i + 1; k < t.links.size(); ++k) {
      if (t.links[i].F.rows() == 0 || t.links[k].F.rows() == 0) continue;
      const bool apart = ((box[i].first.array() - grow) > (box[k].second.array() + grow)).any() ||
                         ((box[k].first.array() - grow) > (box[i].second.array() + grow)).any();
      if (!apart) t.neighbours.emplace_back(i, k);
    }
  return t;
}

std::vector<std::string> write_model_files(const RobotTree& t, const std::string& path, bool with_meshes,
                                           const std::function<std::string(const std::string& folder)>& text) {
  const fs::path target(path);
  if (target.filename().empty() || target.filename() == "." || target.filename() == "..")
    throw InputError(path + ": not a file name");
  const fs::path parent = target.parent_path();
  std::error_code ec;
  if (!parent.empty() && !fs::is_directory(parent, ec)) throw InputError(path + ": folder " + parent.string() + " does not exist");
  const std::string folder = target.stem().string() + "_meshes";
  const fs::path mesh_dir = parent / folder;
  std::vector<std::string> written;
  bool created = false;
  try {
    if (with_meshes) {
      created = fs::create_directory(mesh_dir, ec);
      if (ec || !fs::is_directory(mesh_dir))
        throw InputError(mesh_dir.string() + ": cannot create folder" + (ec ? " (" + ec.message() + ")" : ""));
      for (const TreeLink& l : t.links) {
        if (l.mesh_file.empty()) continue;
        const fs::path out = mesh_dir / l.mesh_file;
        write_stl(out.string(), l.V, l.F, "kinex mesh, metres, link frame");
        written.push_back(out.string());
      }
    }
    write_file_atomic(path, text(folder));
    written.push_back(path);
  } catch (...) {
    std::error_code rm;
    for (const std::string& f : written) fs::remove(f, rm);
    if (created) fs::remove(mesh_dir, rm);  // only if empty
    throw;
  }
  return written;
}

}  // namespace kx
