#include "kx/export/urdf.h"

#include "kx/mesh/io.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <system_error>
#include <utility>

namespace kx {
namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

constexpr double kDensity = 1000;        // kg/m^3, water: the material is unknown
constexpr double kTinyMass = 1e-6;       // kg, for links without a mesh
constexpr double kTinyInertia = 1e-12;   // kg m^2
constexpr double kEffort = 1000;         // N or N m, placeholder
constexpr double kVelocity = 10;         // m/s or rad/s, placeholder
constexpr std::size_t kMaxFileName = 100;
constexpr double kTwoPi = 2 * std::numbers::pi;

double unit_scale(const std::string& u) {
  if (u == "mm") return 0.001;
  if (u == "cm") return 0.01;
  if (u == "m") return 1.0;
  if (u == "in") return 0.0254;
  throw InputError("model: unknown unit '" + u + "' (expected mm, cm, m or in)");
}

/// Shortest text that reads back as the same double; never "-0".
std::string num(double v) {
  if (v == 0) v = 0;
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string vec(const Vec3& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

/// Length of the valid UTF-8 sequence starting at s[i] (its code point in cp), or 0.
std::size_t utf8_char(const std::string& s, std::size_t i, char32_t& cp) {
  const auto c0 = static_cast<unsigned char>(s[i]);
  if (c0 < 0x80) {
    cp = c0;
    return 1;
  }
  std::size_t n = 0;
  char32_t least = 0;
  if ((c0 & 0xE0) == 0xC0) {
    n = 2, cp = c0 & 0x1F, least = 0x80;
  } else if ((c0 & 0xF0) == 0xE0) {
    n = 3, cp = c0 & 0x0F, least = 0x800;
  } else if ((c0 & 0xF8) == 0xF0) {
    n = 4, cp = c0 & 0x07, least = 0x10000;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k) {
    const auto c = static_cast<unsigned char>(s[i + k]);
    if ((c & 0xC0) != 0x80) return 0;
    cp = cp << 6 | (c & 0x3F);
  }
  if (cp < least || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

/// The name with what XML 1.0 cannot hold (invalid UTF-8, control characters other than tab, LF, CR,
/// U+FFFE, U+FFFF) replaced by '_'.
std::string xml_clean(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size();) {
    char32_t cp = 0;
    const std::size_t n = utf8_char(s, i, cp);
    const bool ok = n > 0 && (cp >= 0x20 || cp == '\t' || cp == '\n' || cp == '\r') && cp != 0xFFFE && cp != 0xFFFF;
    if (ok)
      out.append(s, i, n);
    else
      out += '_';
    i += n > 0 ? n : 1;
  }
  return out;
}

/// Escaped for a double-quoted XML attribute (tab, LF and CR as references, which attribute
/// normalisation would otherwise turn into spaces).
std::string attr(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      case '\t': out += "&#9;"; break;
      case '\n': out += "&#10;"; break;
      case '\r': out += "&#13;"; break;
      default: out += c;
    }
  }
  return out;
}

/// A name for one-line warnings.
std::string display(const std::string& s) {
  std::string out = xml_clean(s);
  for (char& c : out)
    if (c == '\t' || c == '\n' || c == '\r') c = ' ';
  return "'" + out + "'";
}

std::string lower_ascii(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// Hands out unique names: the wanted one, else with _2, _3 ... appended (kept within max_len).
class Names {
 public:
  explicit Names(bool fold_case, std::size_t max_len = std::string::npos) : fold_(fold_case), max_(max_len) {}
  bool free(const std::string& n) const { return !used_.count(key(n)); }
  std::string take(const std::string& want) {
    if (free(want)) return keep(want);
    for (int k = 2;; ++k) {
      std::string suffix(1, '_');
      suffix += std::to_string(k);
      std::string base = want;
      if (max_ != std::string::npos && base.size() + suffix.size() > max_) base.resize(max_ - suffix.size());
      if (free(base + suffix)) return keep(base + suffix);
    }
  }

 private:
  std::string key(const std::string& n) const { return fold_ ? lower_ascii(n) : n; }
  std::string keep(const std::string& n) {
    used_.insert(key(n));
    return n;
  }
  bool fold_;
  std::size_t max_;
  std::set<std::string> used_;
};

struct Inertial {
  Vec3 origin = Vec3::Zero();
  double mass = kTinyMass;
  Vec3 diagonal = Vec3::Constant(kTinyInertia);
};

/// Solid box filling [lo, hi] (metres) of the given mass, about its centre. Every side is at least 1% of
/// the longest so that a flat or thin link still has three strictly positive, consistent moments.
Inertial box_inertial(const Vec3& lo, const Vec3& hi, double mass) {
  Inertial in;
  in.origin = (lo + hi) / 2;
  in.mass = std::max(mass, kTinyMass);
  Vec3 d = (hi - lo).cwiseMax(0.0);
  const double floor = std::max(0.01 * d.maxCoeff(), 1e-6);
  d = d.cwiseMax(floor);
  const Vec3 d2 = d.cwiseProduct(d);
  in.diagonal = Vec3(d2.y() + d2.z(), d2.x() + d2.z(), d2.x() + d2.y()) * (in.mass / 12);
  in.diagonal = in.diagonal.cwiseMax(kTinyInertia);
  return in;
}

struct UrdfLink {
  std::string name;
  std::string mesh;  ///< relative reference, empty for none
  Inertial inertial;
};

struct UrdfJoint {
  std::string name, type, parent, child;
  Vec3 xyz = Vec3::Zero();  ///< metres, child frame in the parent frame
  std::optional<Vec3> axis;
  std::optional<std::pair<double, double>> limit;
};

bool finite(const Vec3& v) { return v.allFinite(); }

void check_limits(const std::optional<Limits>& l, const std::string& joint, const char* what) {
  if (!l) return;
  if ((l->lower && !std::isfinite(*l->lower)) || (l->upper && !std::isfinite(*l->upper)))
    throw InputError("model: joint " + display(joint) + ": non-finite " + what);
  if (l->lower && l->upper && *l->lower > *l->upper)
    throw InputError("model: joint " + display(joint) + ": " + what + " lower above upper");
}

/// Turn limits: nullopt for a free turn (continuous); a single stop leaves one full turn to the other side.
std::optional<std::pair<double, double>> turn_limit(const std::optional<Limits>& l, const std::string& joint,
                                                    std::vector<std::string>& warnings) {
  if (!l || (!l->lower && !l->upper)) return std::nullopt;
  if (l->lower && l->upper) return std::pair{*l->lower, *l->upper};
  const double lo = l->lower ? *l->lower : *l->upper - kTwoPi;
  const double hi = l->upper ? *l->upper : *l->lower + kTwoPi;
  warnings.push_back("joint " + display(joint) + ": turn stopped on one side only; URDF limit set to [" + num(lo) +
                     ", " + num(hi) + "] rad (one full turn between the two sides of the stop)");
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
    warnings.push_back("joint " + display(joint) + ": no measured travel; URDF limit set to +-" + num(diagonal_m) + why);
  else if (!has_lo)
    warnings.push_back("joint " + display(joint) + ": no measured travel in the negative direction; URDF lower limit set to " +
                       num(lo) + why);
  else if (!has_hi)
    warnings.push_back("joint " + display(joint) + ": no measured travel in the positive direction; URDF upper limit set to " +
                       num(hi) + why);
  return {lo, hi};
}

void write_inertial(std::ostringstream& o, const Inertial& in) {
  o << "    <inertial>\n"
    << "      <origin xyz=\"" << vec(in.origin) << "\" rpy=\"0 0 0\"/>\n"
    << "      <mass value=\"" << num(in.mass) << "\"/>\n"
    << "      <inertia ixx=\"" << num(in.diagonal.x()) << "\" ixy=\"0\" ixz=\"0\" iyy=\"" << num(in.diagonal.y())
    << "\" iyz=\"0\" izz=\"" << num(in.diagonal.z()) << "\"/>\n"
    << "    </inertial>\n";
}

void write_link(std::ostringstream& o, const UrdfLink& l) {
  o << "  <link name=\"" << attr(l.name) << "\">\n";
  if (!l.mesh.empty()) {
    for (const char* tag : {"visual", "collision"})
      o << "    <" << tag << ">\n"
        << "      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n"
        << "      <geometry>\n"
        << "        <mesh filename=\"" << attr(l.mesh) << "\"/>\n"
        << "      </geometry>\n"
        << "    </" << tag << ">\n";
  }
  write_inertial(o, l.inertial);
  o << "  </link>\n";
}

void write_joint(std::ostringstream& o, const UrdfJoint& j) {
  o << "  <joint name=\"" << attr(j.name) << "\" type=\"" << j.type << "\">\n"
    << "    <origin xyz=\"" << vec(j.xyz) << "\" rpy=\"0 0 0\"/>\n"
    << "    <parent link=\"" << attr(j.parent) << "\"/>\n"
    << "    <child link=\"" << attr(j.child) << "\"/>\n";
  if (j.axis) o << "    <axis xyz=\"" << vec(*j.axis) << "\"/>\n";
  if (j.limit)
    o << "    <limit lower=\"" << num(j.limit->first) << "\" upper=\"" << num(j.limit->second) << "\" effort=\""
      << num(kEffort) << "\" velocity=\"" << num(kVelocity) << "\"/>\n";
  o << "  </joint>\n";
}

std::string robot_name(const std::string& source) {
  std::string s = source;
  while (s.size() > 1 && (s.back() == '/' || s.back() == '\\')) s.pop_back();
  const std::size_t cut = s.find_last_of("/\\");
  if (cut != std::string::npos) s = s.substr(cut + 1);
  s = xml_clean(s);
  return s.empty() ? "kinex" : s;
}

}  // namespace

UrdfResult write_urdf(const Model& m, const Assembly& a, const std::string& path) {
  UrdfResult result;
  const double scale = unit_scale(m.units);

  // Links and their parts.
  std::map<std::string, std::size_t> link_index;
  for (std::size_t i = 0; i < m.links.size(); ++i) {
    if (m.links[i].name.empty()) throw InputError("model: a link has an empty name");
    if (!link_index.emplace(m.links[i].name, i).second)
      throw InputError("model: link " + display(m.links[i].name) + " appears twice");
  }
  std::map<std::string, const Part*> part_by_name;
  for (const Part& p : a.parts) part_by_name.emplace(p.name, &p);
  std::vector<std::vector<const Part*>> link_parts(m.links.size());
  for (std::size_t i = 0; i < m.links.size(); ++i)
    for (const std::string& pn : m.links[i].parts) {
      const auto it = part_by_name.find(pn);
      if (it == part_by_name.end())
        throw InputError("model: link " + display(m.links[i].name) + ": part " + display(pn) + " is not in the assembly");
      link_parts[i].push_back(it->second);
    }

  // Joints: checked, then accepted into the tree unless they give a link a second parent or close a loop.
  auto index_of = [&](const std::string& link, const ModelJoint& j) {
    const auto it = link_index.find(link);
    if (it == link_index.end()) throw InputError("model: joint " + display(j.name) + ": unknown link " + display(link));
    return it->second;
  };
  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::vector<std::size_t> parent_joint(m.links.size(), kNone);
  std::vector<bool> accepted(m.joints.size(), false);
  for (std::size_t k = 0; k < m.joints.size(); ++k) {
    const ModelJoint& j = m.joints[k];
    const std::size_t p = index_of(j.parent, j), c = index_of(j.child, j);
    if (!finite(j.point)) throw InputError("model: joint " + display(j.name) + ": non-finite axis point");
    if (j.type != JointType::Spherical && (!finite(j.direction) || j.direction.norm() == 0))
      throw InputError("model: joint " + display(j.name) + ": axis direction is zero or non-finite");
    check_limits(j.limits, j.name, "limits");
    check_limits(j.turn_limits, j.name, "turn limits");
    bool loop = c == p || parent_joint[c] != kNone;
    for (std::size_t x = p; !loop && x != kNone;
         x = parent_joint[x] == kNone ? kNone : link_index.at(m.joints[parent_joint[x]].parent))
      loop = x == c;
    if (loop) {
      result.warnings.push_back("joint " + display(j.name) + ": link " + display(j.child) +
                                " already has a parent or the joint closes a loop; a URDF is a tree, so it is left out");
      continue;
    }
    parent_joint[c] = k;
    accepted[k] = true;
  }

  // Link frames: the input frame, moved to the axis point of the joint that holds the link.
  std::vector<Vec3> origin(m.links.size(), Vec3::Zero());
  for (std::size_t i = 0; i < m.links.size(); ++i)
    if (parent_joint[i] != kNone) origin[i] = m.joints[parent_joint[i]].point;

  // URDF names: clean model names first, then cleaned ones, then the added links.
  Names link_names(false);
  std::vector<std::string> lname(m.links.size());
  for (std::size_t i = 0; i < m.links.size(); ++i)
    if (xml_clean(m.links[i].name) == m.links[i].name) lname[i] = link_names.take(m.links[i].name);
  for (std::size_t i = 0; i < m.links.size(); ++i)
    if (lname[i].empty()) lname[i] = link_names.take(xml_clean(m.links[i].name));
  const std::string world = link_names.take("kinex_world");
  std::vector<std::string> added;
  auto add_link = [&](const std::string& want) { return added.emplace_back(link_names.take(want)); };

  // Joint names: the model's own (clean, then cleaned) before any made up for expanded or fixed joints.
  Names joint_names(false);
  auto single = [&](const ModelJoint& j) { return j.type == JointType::Revolute || j.type == JointType::Prismatic || j.type == JointType::Planar; };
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
  auto own_name = [&](std::size_t k, const std::string& parent, const std::string& child) {
    return jname[k].empty() ? joint_name("", parent, child) : jname[k];
  };

  const double diagonal_m = bounds(a).diagonal() * scale;
  std::vector<UrdfJoint> joints;
  for (std::size_t k = 0; k < m.joints.size(); ++k) {
    if (!accepted[k]) continue;
    const ModelJoint& j = m.joints[k];
    const std::size_t p = link_index.at(j.parent), c = link_index.at(j.child);
    const std::string& P = lname[p];
    const std::string& C = lname[c];
    const Vec3 xyz = (origin[c] - origin[p]) * scale;
    const Vec3 dir = j.type == JointType::Spherical ? Vec3(0, 0, 1) : Vec3(j.direction.normalized());
    if (j.type == JointType::Revolute) {
      const auto lim = turn_limit(j.limits, j.name, result.warnings);
      joints.push_back({own_name(k, P, C), lim ? "revolute" : "continuous", P, C, xyz, dir, lim});
    } else if (j.type == JointType::Prismatic) {
      const auto lim = slide_limit(j.limits, scale, diagonal_m, j.name, result.warnings);
      joints.push_back({own_name(k, P, C), "prismatic", P, C, xyz, dir, lim});
    } else if (j.type == JointType::Cylindrical) {
      const std::string S = add_link(C + "__slide");
      const auto slide = slide_limit(j.limits, scale, diagonal_m, j.name, result.warnings);
      const auto turn = turn_limit(j.turn_limits, j.name, result.warnings);
      const std::string base = xml_clean(j.name).empty() ? P + "__" + C : j.name;
      joints.push_back({joint_name(base + "__slide", P, S), "prismatic", P, S, xyz, dir, slide});
      joints.push_back({joint_name(base + "__turn", S, C), turn ? "revolute" : "continuous", S, C, Vec3::Zero(), dir, turn});
    } else if (j.type == JointType::Spherical) {
      const std::string X = add_link(C + "__x"), Y = add_link(C + "__y");
      const std::string base = xml_clean(j.name).empty() ? P + "__" + C : j.name;
      joints.push_back({joint_name(base + "__x", P, X), "continuous", P, X, xyz, Vec3(1, 0, 0), std::nullopt});
      joints.push_back({joint_name(base + "__y", X, Y), "continuous", X, Y, Vec3::Zero(), Vec3(0, 1, 0), std::nullopt});
      joints.push_back({joint_name(base + "__z", Y, C), "continuous", Y, C, Vec3::Zero(), Vec3(0, 0, 1), std::nullopt});
      result.warnings.push_back("joint " + display(j.name) +
                                ": URDF has no ball joint; written as three continuous joints about x, y, z through "
                                "two added links");
    } else {  // planar
      joints.push_back({own_name(k, P, C), "planar", P, C, xyz, dir, std::nullopt});
    }
  }

  // Every link no joint holds hangs on the world: the model's roots first.
  std::vector<UrdfJoint> fixed;
  std::vector<bool> on_world(m.links.size(), false);
  auto hang = [&](std::size_t i) {
    if (parent_joint[i] != kNone || on_world[i]) return;
    on_world[i] = true;
    fixed.push_back({joint_names.take(world + "__" + lname[i]), "fixed", world, lname[i], Vec3::Zero(), std::nullopt,
                     std::nullopt});
  };
  for (const std::string& r : m.roots) {
    const auto it = link_index.find(r);
    if (it == link_index.end()) throw InputError("model: root " + display(r) + " is not a link");
    hang(it->second);
  }
  for (std::size_t i = 0; i < m.links.size(); ++i) hang(i);

  // Files.
  const fs::path target(path);
  if (target.filename().empty() || target.filename() == "." || target.filename() == "..")
    throw InputError(path + ": not a file name");
  const fs::path parent = target.parent_path();
  std::error_code ec;
  if (!parent.empty() && !fs::is_directory(parent, ec)) throw InputError(path + ": folder " + parent.string() + " does not exist");
  const std::string folder = target.stem().string() + "_meshes";
  const fs::path mesh_dir = parent / folder;

  std::vector<UrdfLink> links;
  links.push_back({world, "", Inertial{}});
  bool created = false;
  try {
    created = fs::create_directory(mesh_dir, ec);
    if (ec || !fs::is_directory(mesh_dir)) throw InputError(mesh_dir.string() + ": cannot create folder" + (ec ? " (" + ec.message() + ")" : ""));
    Names files(true, kMaxFileName);
    for (std::size_t i = 0; i < m.links.size(); ++i) {
      Eigen::Index nv = 0, nf = 0;
      for (const Part* p : link_parts[i]) nv += p->V.rows(), nf += p->F.rows();
      UrdfLink l{lname[i], "", Inertial{}};
      if (nf > 0) {
        Vertices V(nv, 3);
        Faces F(nf, 3);
        Eigen::Index v0 = 0, f0 = 0;
        double volume = 0;
        for (const Part* p : link_parts[i]) {
          V.middleRows(v0, p->V.rows()) = (p->V.rowwise() - origin[i].transpose()) * scale;
          F.middleRows(f0, p->F.rows()) = p->F.array() + static_cast<std::int32_t>(v0);
          volume += std::abs(signed_volume(p->V, p->F));
          v0 += p->V.rows();
          f0 += p->F.rows();
        }
        const std::string file = files.take(safe_file_name(lname[i])) + ".stl";
        const fs::path out = mesh_dir / file;
        write_stl(out.string(), V, F, "kinex urdf mesh, metres, link frame");
        result.files.push_back(out.string());
        l.mesh = folder + "/" + file;
        l.inertial = box_inertial(V.colwise().minCoeff().transpose(), V.colwise().maxCoeff().transpose(),
                                  volume * scale * scale * scale * kDensity);
      }
      links.push_back(std::move(l));
    }
    for (const std::string& n : added) links.push_back({n, "", Inertial{}});

    std::ostringstream o;
    o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<!-- Written by kinex from a kinex-model/1 model. -->\n"
      << "<!-- Lengths in metres: the model's coordinates (" << (m.units == "m" ? "metres" : m.units)
      << ") are scaled by " << num(scale)
      << " in every origin, slide limit and mesh vertex (the meshes are written scaled; no mesh scale). Angles in radians. -->\n"
      << "<!-- Link frames: a root's frame is the input frame; every other link's frame is the input frame moved to the axis "
         "point of the joint that holds it, with the same orientation. Joint axes are unit vectors in those frames. -->\n"
      << "<!-- Inertials: mass = mesh volume x 1000 kg/m^3 (uniform density assumed; the material is unknown); inertia = "
         "diagonal, a solid box filling the link's bounding box, about the box centre. Links added for the URDF tree ("
      << attr(world) << ", slide and ball links) carry a tiny placeholder mass. -->\n"
      << "<!-- Joint effort and velocity limits are placeholders: kinex reads geometry only. -->\n"
      << "<robot name=\"" << attr(robot_name(m.source)) << "\">\n";
    for (const UrdfLink& l : links) write_link(o, l);
    for (const UrdfJoint& j : fixed) write_joint(o, j);
    for (const UrdfJoint& j : joints) write_joint(o, j);
    o << "</robot>\n";
    write_file_atomic(path, o.str());
    result.files.push_back(path);
  } catch (...) {
    std::error_code rm;
    for (const std::string& f : result.files) fs::remove(f, rm);
    if (created) fs::remove(mesh_dir, rm);  // only if empty
    throw;
  }
  return result;
}

}  // namespace kx
