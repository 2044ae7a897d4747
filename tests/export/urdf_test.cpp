// URDF output (kx/export/urdf.h): validity by check_urdf, frames composed back to the model's axes, meshes
// back to the input vertices, units, joint types and limits, inertials, untrusted names, I/O failures.
//
// Tolerances: axis points are at most a few hundred mm (a few tenths of a metre) and pass through one
// subtraction, one scaling and one shortest round-trip print, so the composed origins agree with the model to
// ~1e-16 m; 1e-9 m leaves ample room. Mesh vertices are stored as float32 in the link frame: each coordinate
// is within half an ulp of float (2^-24 relative) of the exact value.

#include "kx/mesh/io.h"
#include "kx/model/model.h"
#include "kx/synth/synth.h"
#include "kx/export/urdf.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

// ---- reading the URDF back ---------------------------------------------------------------------

using kxt::read_text;

std::string unescape(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out += s[i];
      continue;
    }
    const std::size_t end = s.find(';', i);
    const std::string ent = s.substr(i + 1, end - i - 1);
    if (ent == "amp") out += '&';
    else if (ent == "lt") out += '<';
    else if (ent == "gt") out += '>';
    else if (ent == "quot") out += '"';
    else if (ent == "apos") out += '\'';
    else if (!ent.empty() && ent[0] == '#') out += static_cast<char>(std::stoi(ent.substr(1)));
    else ADD_FAILURE() << "unknown entity &" << ent << ";";
    i = end;
  }
  return out;
}

/// The value of attribute `name` of the first element `<tag ...>` in `block`, unescaped; nullopt if absent.
std::optional<std::string> attribute(const std::string& block, const std::string& tag, const std::string& name) {
  std::size_t at = 0;
  while ((at = block.find("<" + tag, at)) != std::string::npos) {
    const char next = block[at + 1 + tag.size()];
    if (next == ' ' || next == '/' || next == '>') break;
    ++at;
  }
  if (at == std::string::npos) return std::nullopt;
  const std::size_t close = block.find('>', at);
  const std::string element = block.substr(at, close - at);
  const std::size_t a = element.find(" " + name + "=\"");
  if (a == std::string::npos) return std::nullopt;
  const std::size_t v = a + name.size() + 3;
  return unescape(element.substr(v, element.find('"', v) - v));
}

Vec3 vec3(const std::string& s) {
  std::istringstream in(s);
  Vec3 v;
  in >> v.x() >> v.y() >> v.z();
  EXPECT_FALSE(in.fail()) << s;
  return v;
}

struct XLink {
  std::string name, mesh;
  int visuals = 0, collisions = 0;
  bool inertial = false;
  double mass = 0;
  Vec3 com{0, 0, 0}, inertia{0, 0, 0};  ///< com, and the diagonal of the tensor
  Eigen::Matrix3d tensor = Eigen::Matrix3d::Zero();
};

struct XJoint {
  std::string name, type, parent, child;
  Vec3 xyz{0, 0, 0}, rpy{0, 0, 0};
  std::optional<Vec3> axis;
  std::optional<double> lower, upper;
  bool effort_and_velocity = false;
};

struct Urdf {
  std::string text, robot;
  std::vector<XLink> links;
  std::vector<XJoint> joints;
  const XLink* link(const std::string& n) const {
    for (const XLink& l : links)
      if (l.name == n) return &l;
    return nullptr;
  }
  const XJoint* joint(const std::string& n) const {
    for (const XJoint& j : joints)
      if (j.name == n) return &j;
    return nullptr;
  }
  const XJoint* joint_into(const std::string& child) const {
    for (const XJoint& j : joints)
      if (j.child == child) return &j;
    return nullptr;
  }
};

/// The blocks `<tag ...>...</tag>` of the document.
std::vector<std::string> blocks(const std::string& text, const std::string& tag) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while ((at = text.find("<" + tag + " ", at)) != std::string::npos) {
    const std::size_t end = text.find("</" + tag + ">", at);
    EXPECT_NE(end, std::string::npos);
    out.push_back(text.substr(at, end - at));
    at = end;
  }
  return out;
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t at = 0; (at = text.find(what, at)) != std::string::npos; at += what.size()) ++n;
  return n;
}

Urdf parse(const std::string& path) {
  Urdf u;
  u.text = read_text(path);
  u.robot = attribute(u.text, "robot", "name").value_or("");
  for (const std::string& b : blocks(u.text, "link")) {
    XLink l;
    l.name = attribute(b, "link", "name").value();
    l.visuals = count(b, "<visual>");
    l.collisions = count(b, "<collision>");
    l.mesh = attribute(b, "mesh", "filename").value_or("");
    const std::size_t in = b.find("<inertial>");
    if (in != std::string::npos) {
      const std::string ib = b.substr(in);
      l.inertial = true;
      l.com = vec3(attribute(ib, "origin", "xyz").value());
      l.mass = std::stod(attribute(ib, "mass", "value").value());
      l.inertia = {std::stod(attribute(ib, "inertia", "ixx").value()), std::stod(attribute(ib, "inertia", "iyy").value()),
                   std::stod(attribute(ib, "inertia", "izz").value())};
      const double ixy = std::stod(attribute(ib, "inertia", "ixy").value()), ixz = std::stod(attribute(ib, "inertia", "ixz").value()),
                   iyz = std::stod(attribute(ib, "inertia", "iyz").value());
      l.tensor << l.inertia[0], ixy, ixz, ixy, l.inertia[1], iyz, ixz, iyz, l.inertia[2];
    }
    u.links.push_back(l);
  }
  for (const std::string& b : blocks(u.text, "joint")) {
    XJoint j;
    j.name = attribute(b, "joint", "name").value();
    j.type = attribute(b, "joint", "type").value();
    j.parent = attribute(b, "parent", "link").value();
    j.child = attribute(b, "child", "link").value();
    j.xyz = vec3(attribute(b, "origin", "xyz").value());
    j.rpy = vec3(attribute(b, "origin", "rpy").value());
    if (auto a = attribute(b, "axis", "xyz")) j.axis = vec3(*a);
    if (auto lo = attribute(b, "limit", "lower")) j.lower = std::stod(*lo);
    if (auto hi = attribute(b, "limit", "upper")) j.upper = std::stod(*hi);
    j.effort_and_velocity = attribute(b, "limit", "effort") && attribute(b, "limit", "velocity");
    u.joints.push_back(j);
  }
  return u;
}

Eigen::Isometry3d joint_transform(const XJoint& j) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(j.xyz);
  t.rotate(Eigen::AngleAxisd(j.rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(j.rpy.y(), Vec3::UnitY()) *
           Eigen::AngleAxisd(j.rpy.x(), Vec3::UnitX()));
  return t;
}

/// Each link's frame in the frame of the URDF root (the joints composed along the tree); checks it is a tree.
std::map<std::string, Eigen::Isometry3d> frames(const Urdf& u, const std::string& root) {
  std::map<std::string, Eigen::Isometry3d> f;
  f[root] = Eigen::Isometry3d::Identity();
  for (std::size_t pass = 0; pass <= u.joints.size(); ++pass)
    for (const XJoint& j : u.joints)
      if (f.count(j.parent) && !f.count(j.child)) f[j.child] = f[j.parent] * joint_transform(j);
  EXPECT_EQ(f.size(), u.links.size()) << "every link reached from " << root;
  return f;
}

// ---- check_urdf ---------------------------------------------------------------------------------

std::string quote(const std::string& a) {
  std::string q = "'";
  for (char c : a) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

bool have_check_urdf() { return std::system("command -v check_urdf >/dev/null 2>&1") == 0; }

struct Checked {
  int code = -1;
  std::string out;
  int links = 0;  ///< the root and every "child(k):" line
};

Checked check_urdf(const std::string& path) {
  Checked c;
  std::FILE* p = ::popen(("check_urdf " + quote(path) + " 2>&1").c_str(), "r");
  if (!p) return c;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) c.out.append(buf, n);
  const int status = ::pclose(p);
  c.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  c.links = count(c.out, "root Link: ") + count(c.out, "child(") - count(c.out, "child(ren)");
  return c;
}

// ---- binary STL ---------------------------------------------------------------------------------

/// Triangle corners of a binary STL, three rows per triangle.
std::vector<Eigen::Vector3f> stl_corners(const std::string& path) {
  const std::string s = read_text(path);
  EXPECT_GE(s.size(), 84u);
  std::uint32_t n = 0;
  std::memcpy(&n, s.data() + 80, 4);
  EXPECT_EQ(s.size(), 84u + 50u * n);
  std::vector<Eigen::Vector3f> out;
  for (std::uint32_t t = 0; t < n; ++t)
    for (int k = 0; k < 3; ++k) {
      float v[3];
      std::memcpy(v, s.data() + 84 + 50 * t + 12 + 12 * k, 12);
      out.emplace_back(v[0], v[1], v[2]);
    }
  return out;
}

// ---- models ---------------------------------------------------------------------------------------

double scale_of(const std::string& u) { return u == "mm" ? 0.001 : u == "in" ? 0.0254 : u == "cm" ? 0.01 : 1.0; }

std::size_t expected_links(const kx::Model& m) {
  std::size_t n = m.links.size() + 1;
  for (const kx::ModelJoint& j : m.joints) n += j.type == kx::JointType::Cylindrical ? 1 : j.type == kx::JointType::Spherical ? 2 : 0;
  return n;
}

const kx::Part& find_part(const kx::Assembly& a, const std::string& name) {
  for (const kx::Part& p : a.parts)
    if (p.name == name) return p;
  throw std::runtime_error("no part " + name);
}

/// A truth joint as if its limits had not been measured.
void forget_limits(kx::ModelJoint& j) {
  j.limits.reset();
  j.limit_reasons.reset();
  j.turn_limits.reset();
  j.turn_limit_reasons.reset();
}

kx::ModelJoint make_joint(const std::string& name, const std::string& type, const std::string& parent,
                          const std::string& child, const Vec3& point, const Vec3& dir) {
  kx::ModelJoint j;
  j.name = name;
  j.type = *kx::parse_joint_type(type);
  j.parent = parent;
  j.child = child;
  j.point = point;
  j.direction = dir.normalized();
  return j;
}

/// Cubes of 10 mm, one link each, the first the root.
struct Fixture {
  kx::Assembly a;
  kx::Model m;
  void add(const std::string& name, const Vec3& at, double size = 10) {
    a.parts.push_back(kxt::cube(name, size, at));
    a.reports.emplace_back();
    m.parts.push_back({name, name + ".stl", 12, -1});
    m.links.push_back({name, {name}});
    if (m.roots.empty()) m.roots.push_back(name);
  }
};

/// Checks the URDF against the model: tree, counts, frames, axes, meshes, inertials.
void expect_matches(const kx::Model& m, const kx::Assembly& a, const std::string& path, const kx::UrdfResult& r) {
  const double s = scale_of(m.units);
  const Urdf u = parse(path);
  ASSERT_EQ(u.links.size(), expected_links(m));
  ASSERT_EQ(u.joints.size(), u.links.size() - 1);
  ASSERT_NE(u.link("kinex_world"), nullptr);
  EXPECT_EQ(u.joint_into("kinex_world"), nullptr);
  const auto f = frames(u, "kinex_world");

  for (const std::string& root : m.roots) {
    const XJoint* j = u.joint("kinex_world__" + root);
    ASSERT_NE(j, nullptr) << root;
    EXPECT_EQ(j->type, "fixed");
    EXPECT_EQ(j->parent, "kinex_world");
    EXPECT_EQ(j->child, root);
    EXPECT_LT((f.at(root).matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-15) << "a root's frame is the input frame";
  }

  for (const XJoint& j : u.joints) {
    EXPECT_EQ(j.axis.has_value(), j.type != "fixed") << j.name;
    if (j.axis) {
      EXPECT_NEAR(j.axis->norm(), 1.0, 1e-12) << j.name;
    }
    EXPECT_EQ(j.lower.has_value(), j.type == "revolute" || j.type == "prismatic") << j.name;
    if (j.lower) {
      EXPECT_TRUE(j.effort_and_velocity) << j.name;
      EXPECT_LE(*j.lower, *j.upper) << j.name;
    }
  }

  // Composed origins reproduce the axis points, joint axes the directions.
  for (const kx::ModelJoint& mj : m.joints) {
    SCOPED_TRACE(mj.name);
    std::vector<const XJoint*> chain;
    if (mj.type == kx::JointType::Cylindrical) {
      chain = {u.joint(mj.name + "__slide"), u.joint(mj.name + "__turn")};
      ASSERT_NE(chain[0], nullptr);
      ASSERT_NE(chain[1], nullptr);
      EXPECT_EQ(chain[0]->type, "prismatic");
      EXPECT_EQ(chain[0]->parent, mj.parent);
      EXPECT_EQ(chain[0]->child, mj.child + "__slide");
      EXPECT_EQ(chain[1]->type, mj.turn_limits && (mj.turn_limits->lower || mj.turn_limits->upper) ? "revolute" : "continuous");
      EXPECT_EQ(chain[1]->parent, mj.child + "__slide");
      EXPECT_EQ(chain[1]->child, mj.child);
    } else if (mj.type == kx::JointType::Spherical) {
      chain = {u.joint(mj.name + "__x"), u.joint(mj.name + "__y"), u.joint(mj.name + "__z")};
      for (const XJoint* j : chain) {
        ASSERT_NE(j, nullptr);
        EXPECT_EQ(j->type, "continuous");
      }
      EXPECT_EQ(chain[0]->parent, mj.parent);
      EXPECT_EQ(chain[2]->child, mj.child);
    } else {
      chain = {u.joint(mj.name)};
      ASSERT_NE(chain[0], nullptr);
      EXPECT_EQ(chain[0]->parent, mj.parent);
      EXPECT_EQ(chain[0]->child, mj.child);
      const std::string want = mj.type == kx::JointType::Revolute ? (mj.limits && (mj.limits->lower || mj.limits->upper) ? "revolute" : "continuous")
                                                     : std::string(kx::to_string(mj.type));
      EXPECT_EQ(chain[0]->type, want);
    }
    const Eigen::Isometry3d child = f.at(mj.child);
    EXPECT_LT((child.translation() - mj.point * s).norm(), 1e-9);
    for (std::size_t k = 0; k < chain.size(); ++k) {
      const Eigen::Isometry3d frame = f.at(chain[k]->child);  // a joint's axis is in its child's frame
      const Vec3 axis = frame.linear() * *chain[k]->axis;
      const Vec3 want = mj.type == kx::JointType::Spherical ? Vec3::Unit(static_cast<Eigen::Index>(k)) : mj.direction;
      EXPECT_LT((axis - want).norm(), 1e-9) << chain[k]->name;
      EXPECT_LT((frame.translation() - mj.point * s).norm(), 1e-9) << chain[k]->name;
    }
  }

  // Meshes: in the link frame, in metres; every file listed; every link with an inertial.
  std::set<std::string> listed(r.files.begin(), r.files.end());
  EXPECT_EQ(listed.size(), r.files.size());
  EXPECT_TRUE(listed.count(path));
  const fs::path dir = fs::path(path).parent_path();
  const std::string folder = fs::path(path).stem().string() + "_meshes";
  std::size_t meshes = 0;
  for (const kx::ModelLink& ml : m.links) {
    SCOPED_TRACE(ml.name);
    const XLink* l = u.link(ml.name);
    ASSERT_NE(l, nullptr);
    EXPECT_EQ(l->visuals, 1);
    EXPECT_EQ(l->collisions, 1);
    ASSERT_EQ(l->mesh.rfind(folder + "/", 0), 0u) << l->mesh;
    const std::string file = (dir / l->mesh).string();
    EXPECT_TRUE(listed.count(file)) << file;
    ++meshes;
    const std::vector<Eigen::Vector3f> corners = stl_corners(file);
    const Eigen::Isometry3d to_link = f.at(ml.name).inverse();
    std::size_t c = 0;
    double volume = 0;
    for (const std::string& pn : ml.parts) {
      const kx::Part& p = find_part(a, pn);
      volume += std::abs(kx::signed_volume(p.V, p.F));
      for (Eigen::Index t = 0; t < p.F.rows(); ++t)
        for (int k = 0; k < 3; ++k, ++c) {
          ASSERT_LT(c, corners.size());
          const Vec3 exact = to_link * (p.V.row(p.F(t, k)).transpose() * s);
          const Vec3 got = corners[c].cast<double>();
          for (int d = 0; d < 3; ++d) {
            const double err = std::abs(got[d] - exact[d]);
            EXPECT_LE(err, std::ldexp(std::abs(exact[d]), -24) + 1e-300) << "triangle " << t << " corner " << k;
          }
        }
    }
    EXPECT_EQ(c, corners.size());
    EXPECT_NEAR(l->mass, volume * s * s * s * 1000, 1e-9 * l->mass);
  }
  EXPECT_EQ(r.files.size(), meshes + 1);
  for (const XLink& l : u.links) {
    SCOPED_TRACE(l.name);
    EXPECT_TRUE(l.inertial);
    EXPECT_GT(l.mass, 0);
    // A physical tensor: principal moments positive and within the triangle inequality.
    const Vec3 pm = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(l.tensor).eigenvalues();
    for (int k = 0; k < 3; ++k) EXPECT_GT(pm[k], 0);
    EXPECT_GE(pm[0] + pm[1], pm[2]);
  }

  if (have_check_urdf()) {
    const Checked c = check_urdf(path);
    EXPECT_EQ(c.code, 0) << c.out;
    EXPECT_NE(c.out.find("root Link: kinex_world"), std::string::npos) << c.out;
    EXPECT_EQ(static_cast<std::size_t>(c.links), u.links.size()) << c.out;
  }
}

bool has_warning(const kx::UrdfResult& r, const std::string& what) {
  return std::any_of(r.warnings.begin(), r.warnings.end(), [&](const std::string& w) { return w.find(what) != std::string::npos; });
}

// ---- tests ----------------------------------------------------------------------------------------

TEST(Urdf, EveryGeneratorKindIsValidAndComposesBackToTheModel) {
  for (const std::string& kind : kx::synth::kinds()) {
    SCOPED_TRACE(kind);
    kx::synth::Options o;
    o.seed = 11;
    o.resolution = 0.5;
    const kx::synth::Scene s = kx::synth::make(kind, o);
    kxt::TempDir tmp;
    const std::string path = tmp.file("model.urdf");
    const kx::UrdfResult r = kx::write_urdf(s.truth, s.assembly, path);
    expect_matches(s.truth, s.assembly, path, r);
    const Urdf u = parse(path);
    EXPECT_EQ(u.robot, kind);
    EXPECT_NE(u.text.find("metres"), std::string::npos);
    EXPECT_NE(u.text.find("1000 kg/m^3"), std::string::npos);
    // Nothing beside the URDF but its meshes folder.
    std::set<std::string> entries;
    for (const auto& e : fs::directory_iterator(tmp.path())) entries.insert(e.path().filename().string());
    EXPECT_EQ(entries, (std::set<std::string>{"model.urdf", "model_meshes"}));
  }
  if (!have_check_urdf()) GTEST_SKIP() << "check_urdf (liburdfdom-tools) not installed: URDFs not validated by it";
}

TEST(Urdf, CylindricalIsPrismaticIntoASlideLinkThenContinuous) {
  kx::synth::Options o;
  o.seed = 4;
  o.resolution = 0.5;
  kx::synth::Scene s = kx::synth::make("cylindrical", o);
  ASSERT_EQ(s.truth.joints.size(), 1u);
  forget_limits(s.truth.joints[0]);  // the URDF of a joint whose travel was not measured
  const kx::ModelJoint& mj = s.truth.joints[0];
  kxt::TempDir tmp;
  const double diag = kx::bounds(s.assembly).diagonal() * 0.001;
  {
    const kx::UrdfResult r = kx::write_urdf(s.truth, s.assembly, tmp.file("free.urdf"));
    expect_matches(s.truth, s.assembly, tmp.file("free.urdf"), r);
    const Urdf u = parse(tmp.file("free.urdf"));
    const XJoint* slide = u.joint(mj.name + "__slide");
    const XJoint* turn = u.joint(mj.name + "__turn");
    ASSERT_TRUE(slide && turn);
    EXPECT_EQ(slide->type, "prismatic");
    EXPECT_EQ(turn->type, "continuous");
    EXPECT_EQ(slide->child, "rod__slide");
    EXPECT_EQ(turn->parent, "rod__slide");
    EXPECT_NEAR(*slide->lower, -diag, 1e-15);
    EXPECT_NEAR(*slide->upper, diag, 1e-15);
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_NE(r.warnings[0].find("joint 'tube__rod': no measured travel; limit set to"), std::string::npos) << r.warnings[0];
    const XLink* added = u.link("rod__slide");
    ASSERT_NE(added, nullptr);
    EXPECT_EQ(added->visuals, 0);
    EXPECT_TRUE(added->inertial);
    EXPECT_LT(added->mass, 1e-5);
  }
  s.truth.joints[0].limits = kx::Limits{-3.0, 4.0};
  s.truth.joints[0].turn_limits = kx::Limits{-1.0, 2.0};
  const kx::UrdfResult r = kx::write_urdf(s.truth, s.assembly, tmp.file("limited.urdf"));
  expect_matches(s.truth, s.assembly, tmp.file("limited.urdf"), r);
  EXPECT_TRUE(r.warnings.empty());
  const Urdf u = parse(tmp.file("limited.urdf"));
  const XJoint* slide = u.joint(mj.name + "__slide");
  const XJoint* turn = u.joint(mj.name + "__turn");
  ASSERT_TRUE(slide && turn);
  EXPECT_EQ(turn->type, "revolute");
  EXPECT_DOUBLE_EQ(*slide->lower, -0.003);
  EXPECT_DOUBLE_EQ(*slide->upper, 0.004);
  EXPECT_DOUBLE_EQ(*turn->lower, -1.0);
  EXPECT_DOUBLE_EQ(*turn->upper, 2.0);
}

TEST(Urdf, PrismaticWithoutLimitsWarnsAndSpansTheDiagonal) {
  kx::synth::Options o;
  o.seed = 5;
  o.resolution = 0.5;
  kx::synth::Scene s = kx::synth::make("channel", o);
  ASSERT_EQ(s.truth.joints.size(), 1u);
  ASSERT_EQ(s.truth.joints[0].type, kx::JointType::Prismatic);
  forget_limits(s.truth.joints[0]);  // the travel not measured
  const double diag = kx::bounds(s.assembly).diagonal() * 0.001;
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");

  kx::UrdfResult r = kx::write_urdf(s.truth, s.assembly, path);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_EQ(r.warnings[0].rfind("joint 'channel__bar': no measured travel; limit set to", 0), 0u) << r.warnings[0];
  Urdf u = parse(path);
  const XJoint* j = u.joint("channel__bar");
  ASSERT_NE(j, nullptr);
  EXPECT_EQ(j->type, "prismatic");
  EXPECT_NEAR(*j->lower, -diag, 1e-15);
  EXPECT_NEAR(*j->upper, diag, 1e-15);

  s.truth.joints[0].limits = kx::Limits{std::nullopt, 5.0};  // one side free
  r = kx::write_urdf(s.truth, s.assembly, path);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_TRUE(has_warning(r, "no measured travel in the negative direction")) << r.warnings[0];
  u = parse(path);
  EXPECT_NEAR(*u.joint("channel__bar")->lower, -diag, 1e-15);
  EXPECT_DOUBLE_EQ(*u.joint("channel__bar")->upper, 0.005);

  s.truth.joints[0].limits = kx::Limits{-2.0, 5.0};
  r = kx::write_urdf(s.truth, s.assembly, path);
  EXPECT_TRUE(r.warnings.empty());
  u = parse(path);
  EXPECT_DOUBLE_EQ(*u.joint("channel__bar")->lower, -0.002);
  EXPECT_DOUBLE_EQ(*u.joint("channel__bar")->upper, 0.005);
  expect_matches(s.truth, s.assembly, path, r);
}

TEST(Urdf, RevoluteLimits) {
  kx::synth::Options o;
  o.seed = 6;
  o.resolution = 0.5;
  kx::synth::Scene s = kx::synth::make("revolute", o);
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  kx::UrdfResult r = kx::write_urdf(s.truth, s.assembly, path);
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_EQ(parse(path).joint("bracket__shaft")->type, "continuous");

  s.truth.joints[0].limits = kx::Limits{-0.5, 1.25};
  r = kx::write_urdf(s.truth, s.assembly, path);
  EXPECT_TRUE(r.warnings.empty());
  Urdf u = parse(path);
  ASSERT_EQ(u.joint("bracket__shaft")->type, "revolute");
  EXPECT_EQ(*u.joint("bracket__shaft")->lower, -0.5);
  EXPECT_EQ(*u.joint("bracket__shaft")->upper, 1.25);
  expect_matches(s.truth, s.assembly, path, r);

  s.truth.joints[0].limits = kx::Limits{std::nullopt, 0.0};  // a single stop: a full turn the other way
  r = kx::write_urdf(s.truth, s.assembly, path);
  EXPECT_EQ(r.warnings.size(), 1u);
  u = parse(path);
  EXPECT_DOUBLE_EQ(*u.joint("bracket__shaft")->lower, -2 * std::numbers::pi);
  EXPECT_EQ(*u.joint("bracket__shaft")->upper, 0.0);

  s.truth.joints[0].limits = kx::Limits{std::nullopt, std::nullopt};  // measured, free both ways
  r = kx::write_urdf(s.truth, s.assembly, path);
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_EQ(parse(path).joint("bracket__shaft")->type, "continuous");
}

TEST(Urdf, SphericalAndPlanar) {
  Fixture fx;
  fx.add("base", {0, 0, 0});
  fx.add("ball", {20, 0, 0}, 4);
  fx.add("slider", {0, 20, 0});
  fx.m.joints.push_back(make_joint("base__ball", "spherical", "base", "ball", {22, 2, 2}, {0, 0, 1}));
  fx.m.joints.push_back(make_joint("base__slider", "planar", "base", "slider", {5, 25, 0}, {0.3, -0.2, 1}));
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  const kx::UrdfResult r = kx::write_urdf(fx.m, fx.a, path);
  expect_matches(fx.m, fx.a, path, r);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_TRUE(has_warning(r, "joint 'base__ball': URDF has no ball joint")) << r.warnings[0];
  const Urdf u = parse(path);
  EXPECT_NE(u.link("ball__x"), nullptr);
  EXPECT_NE(u.link("ball__y"), nullptr);
  EXPECT_EQ(u.joint("base__ball__x")->child, "ball__x");
  EXPECT_EQ(u.joint("base__ball__y")->parent, "ball__x");
  EXPECT_EQ(u.joint("base__ball__z")->parent, "ball__y");
  EXPECT_EQ(u.joint("base__slider")->type, "planar");
}

TEST(Urdf, UnitsScaleOriginsAndMeshes) {
  for (const std::string unit : {"mm", "cm", "in", "m"}) {
    SCOPED_TRACE(unit);
    Fixture fx;
    fx.a.units = fx.m.units = unit;
    fx.add("base", {-3, 1, 2});
    fx.add("arm", {10, 0, 0});
    fx.add("slide", {0, 10, 0});
    fx.m.joints.push_back(make_joint("hinge", "revolute", "base", "arm", {10.5, 1.25, -0.75}, {1, 2, 3}));
    fx.m.joints.push_back(make_joint("rail", "prismatic", "base", "slide", {1, 11, 1}, {0, 1, 0}));
    fx.m.joints.push_back(make_joint("stack", "cylindrical", "arm", "extra", {12, 3, 4}, {0, 0, -1}));
    fx.add("extra", {12, 0, 10});
    fx.m.roots = {"base"};
    kxt::TempDir tmp;
    const std::string path = tmp.file("m.urdf");
    const kx::UrdfResult r = kx::write_urdf(fx.m, fx.a, path);
    expect_matches(fx.m, fx.a, path, r);
    const Urdf u = parse(path);
    EXPECT_NE(u.text.find("scaled by " + std::string(unit == "mm" ? "0.001" : unit == "cm" ? "0.01" : unit == "in" ? "0.0254" : "1")),
              std::string::npos);
    // A cylindrical joint hangs below a revolute one: the composed frame is still its own axis point.
    EXPECT_NEAR(u.joint("stack__slide")->xyz.x(), (12 - 10.5) * scale_of(unit), 1e-12);
  }
  Fixture fx;
  fx.add("base", {0, 0, 0});
  fx.m.units = "ft";
  kxt::TempDir tmp;
  EXPECT_THROW(kx::write_urdf(fx.m, fx.a, tmp.file("m.urdf")), kx::InputError);
}

TEST(Urdf, InertialFromTheMeshes) {
  Fixture fx;
  fx.add("cube", {1, 2, 3}, 10);  // 10 mm cube: 1e-6 m^3, 1e-3 kg
  fx.add("plate", {20, 0, 0}, 10);
  fx.a.parts[1].V.col(2) *= 0;  // flattened to z = 0: no volume, no thickness
  fx.m.joints.push_back(make_joint("j", "revolute", "cube", "plate", {20, 0, 0}, {0, 0, 1}));
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  const kx::UrdfResult r = kx::write_urdf(fx.m, fx.a, path);
  const Urdf u = parse(path);
  const XLink* cube = u.link("cube");
  ASSERT_NE(cube, nullptr);
  EXPECT_NEAR(cube->mass, 1e-3, 1e-15);
  EXPECT_NEAR((cube->com - Vec3(0.006, 0.007, 0.008)).norm(), 0, 1e-15);
  // A solid cube: m s^2 / 6 about every axis through its centre, no products; the writer adds 1e-6 of the
  // trace to each principal moment (3e-6 i), and the sums lose ~1e-15 relative.
  const double i = 1e-3 / 6 * 1e-4;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(cube->tensor(k, k), i, 4e-6 * i);
  EXPECT_NEAR(cube->tensor(0, 1), 0, 1e-12 * i);
  EXPECT_NEAR(cube->tensor(1, 2), 0, 1e-12 * i);
  const XLink* plate = u.link("plate");
  ASSERT_NE(plate, nullptr);
  // The flat plate (its sides collapsed) has a flat hull: a 10 x 10 x 0.1 mm box (1% of the longest side).
  EXPECT_NEAR(plate->mass, 1e-5, 1e-17);
  EXPECT_TRUE(has_warning(r, "and its convex hull is flat; mass properties from its bounding box")) << r.warnings.size();
  for (int k = 0; k < 3; ++k) EXPECT_GT(plate->inertia[k], 0);
  EXPECT_GT(plate->inertia[0] + plate->inertia[1], plate->inertia[2]);  // strictly: a thin box, not a sheet
  if (have_check_urdf()) {
    EXPECT_EQ(check_urdf(path).code, 0);
  }
}

TEST(Urdf, NoMimicIsInvented) {
  // The fixture's joints (and every generator kind) are independent: kinex reads no coupling.
  for (const std::string& kind : {std::string("chain"), std::string("scene")}) {
    kx::synth::Options o;
    o.seed = 3;
    o.resolution = 0.5;
    const kx::synth::Scene s = kx::synth::make(kind, o);
    kxt::TempDir tmp;
    const std::string path = tmp.file("model.urdf");
    kx::write_urdf(s.truth, s.assembly, path);
    const std::string text = read_text(path);
    EXPECT_NE(text.find("<joint "), std::string::npos) << kind;
    EXPECT_EQ(text.find("<mimic"), std::string::npos) << kind;
  }
}

TEST(Urdf, MeshUriRelativeFileOrPackage) {
  Fixture fx;
  fx.add("cube", {0, 0, 0}, 10);
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  kx::write_urdf(fx.m, fx.a, path, {}, kx::UrdfOptions{"package://my_robot"});
  EXPECT_EQ(parse(path).link("cube")->mesh, "package://my_robot/m_meshes/cube.stl");
  kx::write_urdf(fx.m, fx.a, path, {}, kx::UrdfOptions{"file"});
  const std::string abs = parse(path).link("cube")->mesh;
  ASSERT_EQ(abs.rfind("file:///", 0), 0u) << abs;
  EXPECT_TRUE(fs::is_regular_file(abs.substr(7))) << abs;
  for (const char* bad : {"http://x", "package://", "package://a b", "files"})
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path, {}, kx::UrdfOptions{bad}), kx::UsageError) << bad;
}

TEST(Urdf, SafeFileName) {
  EXPECT_EQ(kx::safe_file_name("shaft"), "shaft");
  EXPECT_EQ(kx::safe_file_name("a-b_c.D9"), "a-b_c.D9");
  EXPECT_EQ(kx::safe_file_name("a/b"), "a_b");
  EXPECT_EQ(kx::safe_file_name("a\\b"), "a_b");
  EXPECT_EQ(kx::safe_file_name(".."), "__");
  EXPECT_EQ(kx::safe_file_name("."), "_");
  EXPECT_EQ(kx::safe_file_name("../../etc/passwd"), "_._.._etc_passwd");
  EXPECT_EQ(kx::safe_file_name(".hidden"), "_hidden");
  EXPECT_EQ(kx::safe_file_name("-rf"), "_rf");
  EXPECT_EQ(kx::safe_file_name(""), "_");
  EXPECT_EQ(kx::safe_file_name("<x>&\"q\" 'y'"), "_x___q___y_");
  EXPECT_EQ(kx::safe_file_name("caf\xc3\xa9"), "caf__");
  EXPECT_EQ(kx::safe_file_name(std::string("a\0b", 3)), "a_b");
  EXPECT_EQ(kx::safe_file_name("CON"), "_CON");
  EXPECT_EQ(kx::safe_file_name("nul.part"), "_nul.part");
  EXPECT_EQ(kx::safe_file_name("console"), "console");
  EXPECT_EQ(kx::safe_file_name(std::string(300, 'x')), std::string(100, 'x'));
  EXPECT_EQ(kx::safe_file_name(std::string(99, 'x') + ".."), std::string(99, 'x') + "_");
  for (const std::string n : {"..", "/", "a/../../b", ".", "\n", "~/x", "C:\\x"}) {
    const std::string f = kx::safe_file_name(n);
    EXPECT_FALSE(f.empty());
    EXPECT_NE(f[0], '.');
    EXPECT_NE(f[0], '-');
    EXPECT_EQ(f.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._-"), std::string::npos);
  }
}

TEST(Urdf, UntrustedNamesAreEscapedAndNothingIsWrittenOutsideTheOutputFolder) {
  const std::string nasty = "<x>&\"q\" 'y' z";
  const std::vector<std::string> names{"../../escape", "a/b", "a_b", "A_B", nasty, "..", ".hidden", "con",
                                       "tab\there", "bell\x01", "caf\xc3\xa9", "bad\xff", std::string(150, 'L'), "--opt"};
  Fixture fx;
  for (std::size_t i = 0; i < names.size(); ++i) fx.add(names[i], Vec3(20.0 * static_cast<double>(i), 0, 0));
  for (std::size_t i = 1; i < names.size(); ++i)
    fx.m.joints.push_back(make_joint("j</" + std::to_string(i) + "\"&'..", "revolute", names[0], names[i],
                                     Vec3(20.0 * static_cast<double>(i), 5, 5), {0, 0, 1}));
  kxt::TempDir tmp;
  const fs::path out = tmp.path() / "out";
  fs::create_directory(out);
  const std::string path = (out / "model.urdf").string();
  const kx::UrdfResult r = kx::write_urdf(fx.m, fx.a, path);

  // Every file is the URDF or a direct child of the meshes folder, named safely.
  std::set<std::string> seen_lower;
  std::vector<fs::path> all;
  for (const auto& e : fs::recursive_directory_iterator(tmp.path()))
    if (!e.is_directory()) all.push_back(e.path());
  EXPECT_EQ(all.size(), names.size() + 1);
  EXPECT_EQ(r.files.size(), names.size() + 1);
  for (const std::string& f : r.files) EXPECT_TRUE(fs::exists(f)) << f;
  for (const fs::path& p : all) {
    if (p == fs::path(path)) continue;
    EXPECT_EQ(p.parent_path(), out / "model_meshes") << p;
    const std::string n = p.filename().string();
    EXPECT_EQ(n.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._-"), std::string::npos) << n;
    EXPECT_NE(n[0], '.') << n;
    EXPECT_LE(n.size(), 104u) << n;
    std::string low = n;
    for (char& c : low) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    EXPECT_TRUE(seen_lower.insert(low).second) << "case-insensitive collision: " << n;
  }
  EXPECT_FALSE(fs::exists(tmp.path() / "escape.stl"));

  const Urdf u = parse(path);
  EXPECT_EQ(u.links.size(), names.size() + 1);
  // Names that XML can hold come back unchanged; control characters and invalid UTF-8 become '_'.
  for (const std::string& n : {names[0], names[1], names[4], names[5], names[8], names[10], names[12]}) {
    ASSERT_NE(u.link(n), nullptr) << n;
    EXPECT_EQ(u.link(n)->mesh.find("model_meshes/"), 0u);
    EXPECT_EQ(u.link(n)->mesh.find('/', 13), std::string::npos);
  }
  EXPECT_NE(u.link("bell_"), nullptr);
  EXPECT_NE(u.link("bad_"), nullptr);
  EXPECT_EQ(u.link("a/b")->mesh, "model_meshes/a_b.stl");
  EXPECT_EQ(u.link("a_b")->mesh, "model_meshes/a_b_2.stl");
  EXPECT_EQ(u.link("A_B")->mesh, "model_meshes/A_B_3.stl");
  EXPECT_EQ(u.link("..")->mesh, "model_meshes/__.stl");
  EXPECT_EQ(u.link(names[12])->mesh, "model_meshes/" + std::string(100, 'L') + ".stl");
  EXPECT_NE(u.joint("j</1\"&'.."), nullptr);
  EXPECT_NE(u.text.find("\"&lt;x&gt;&amp;&quot;q&quot; &apos;y&apos; z\""), std::string::npos);
  EXPECT_NE(u.text.find("tab&#9;here"), std::string::npos);
  EXPECT_EQ(u.text.find('\x01'), std::string::npos);
  EXPECT_EQ(u.text.find('\xff'), std::string::npos);
  const auto f = frames(u, "kinex_world");
  for (std::size_t i = 1; i < names.size(); ++i) {
    const XJoint* j = u.joint("j</" + std::to_string(i) + "\"&'..");
    ASSERT_NE(j, nullptr) << i;
    EXPECT_EQ(j->parent, names[0]);
    EXPECT_LT((f.at(j->child).translation() - Vec3(20.0 * static_cast<double>(i), 5, 5) * 0.001).norm(), 1e-9) << i;
  }

  if (!have_check_urdf()) GTEST_SKIP() << "check_urdf not installed";
  const Checked c = check_urdf(path);
  EXPECT_EQ(c.code, 0) << c.out;
  EXPECT_NE(c.out.find(nasty), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("../../escape"), std::string::npos) << c.out;
}

TEST(Urdf, AddedNamesNeverCollideWithModelNames) {
  Fixture fx;
  fx.add("kinex_world", {0, 0, 0});
  fx.add("rod", {20, 0, 0});
  fx.add("rod__slide", {40, 0, 0});
  fx.m.joints.push_back(make_joint("j", "cylindrical", "kinex_world", "rod", {20, 1, 1}, {1, 0, 0}));
  fx.m.joints.push_back(make_joint("j__slide", "revolute", "kinex_world", "rod__slide", {40, 1, 1}, {0, 1, 0}));
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  kx::write_urdf(fx.m, fx.a, path);
  const Urdf u = parse(path);
  std::set<std::string> links, joints;
  for (const XLink& l : u.links) EXPECT_TRUE(links.insert(l.name).second) << l.name;
  for (const XJoint& j : u.joints) EXPECT_TRUE(joints.insert(j.name).second) << j.name;
  EXPECT_EQ(u.links.size(), 5u);
  EXPECT_NE(u.link("kinex_world_2"), nullptr);
  EXPECT_EQ(u.joint_into("kinex_world"), u.joint("kinex_world_2__kinex_world"));
  EXPECT_EQ(u.joint("j__slide")->child, "rod__slide");  // the model's own joint keeps its name
  EXPECT_EQ(u.joint_into("rod")->parent, u.joint("j__slide_2")->child);
  frames(u, "kinex_world_2");
  if (have_check_urdf()) {
    EXPECT_EQ(check_urdf(path).code, 0);
  }
}

TEST(Urdf, LoopsAndExtraParentsAreLeftOutUnreachedLinksHangOnTheWorld) {
  Fixture fx;
  fx.add("a", {0, 0, 0});
  fx.add("b", {20, 0, 0});
  fx.add("c", {40, 0, 0});
  fx.add("loose", {80, 0, 0});
  fx.add("p", {0, 40, 0});
  fx.add("q", {0, 60, 0});
  fx.m.joints.push_back(make_joint("ab", "revolute", "a", "b", {20, 0, 0}, {0, 0, 1}));
  fx.m.joints.push_back(make_joint("bc", "revolute", "b", "c", {40, 0, 0}, {0, 0, 1}));
  fx.m.joints.push_back(make_joint("ca", "revolute", "c", "a", {0, 0, 0}, {0, 0, 1}));    // closes a loop
  fx.m.joints.push_back(make_joint("ac", "revolute", "a", "c", {40, 0, 0}, {0, 0, 1}));   // second parent
  fx.m.joints.push_back(make_joint("pq", "revolute", "p", "q", {0, 60, 0}, {0, 0, 1}));   // p is no root
  fx.m.joints.push_back(make_joint("qp", "revolute", "q", "p", {0, 40, 0}, {0, 0, 1}));   // closes a loop
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  const kx::UrdfResult r = kx::write_urdf(fx.m, fx.a, path);
  EXPECT_EQ(r.warnings.size(), 3u);
  EXPECT_TRUE(has_warning(r, "joint 'ca'"));
  EXPECT_TRUE(has_warning(r, "joint 'ac'"));
  EXPECT_TRUE(has_warning(r, "joint 'qp'"));
  const Urdf u = parse(path);
  EXPECT_EQ(u.links.size(), 7u);
  EXPECT_EQ(u.joints.size(), 6u);
  EXPECT_EQ(u.joint("ca"), nullptr);
  EXPECT_EQ(u.joint("ac"), nullptr);
  EXPECT_EQ(u.joint_into("loose")->parent, "kinex_world");
  EXPECT_EQ(u.joint_into("p")->parent, "kinex_world");
  EXPECT_EQ(u.joints[0].child, "a");  // the model's root first
  frames(u, "kinex_world");
  if (have_check_urdf()) {
    const Checked c = check_urdf(path);
    EXPECT_EQ(c.code, 0) << c.out;
    EXPECT_EQ(c.links, 7);
  }
}

TEST(Urdf, ModelErrors) {
  kxt::TempDir tmp;
  const std::string path = tmp.file("m.urdf");
  auto base = [] {
    Fixture fx;
    fx.add("a", {0, 0, 0});
    fx.add("b", {20, 0, 0});
    fx.m.joints.push_back(make_joint("ab", "revolute", "a", "b", {20, 0, 0}, {0, 0, 1}));
    return fx;
  };
  {
    Fixture fx = base();
    fx.m.links[1].parts = {"missing"};
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.links[1].name = "a";
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.links[1].name = "";
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.joints[0].child = "nowhere";
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.joints[0].direction = Vec3::Zero();
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.joints[0].point.x() = std::nan("");
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.joints[0].limits = kx::Limits{1.0, -1.0};
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  {
    Fixture fx = base();
    fx.m.roots = {"nothing"};
    EXPECT_THROW(kx::write_urdf(fx.m, fx.a, path), kx::InputError);
  }
  EXPECT_TRUE(fs::is_empty(tmp.path()));
}

TEST(Urdf, IoFailureThrowsAndLeavesNothingBehind) {
  Fixture fx;
  fx.add("a", {0, 0, 0});
  fx.add("b", {20, 0, 0});
  fx.m.joints.push_back(make_joint("ab", "revolute", "a", "b", {20, 0, 0}, {0, 0, 1}));
  kxt::TempDir tmp;
  // The folder does not exist.
  EXPECT_THROW(kx::write_urdf(fx.m, fx.a, tmp.file("no/such/m.urdf")), kx::InputError);
  EXPECT_TRUE(fs::is_empty(tmp.path()));
  // The meshes folder's name is taken by a file.
  kxt::write_text(tmp.file("m_meshes"), "x");
  EXPECT_THROW(kx::write_urdf(fx.m, fx.a, tmp.file("m.urdf")), kx::InputError);
  EXPECT_FALSE(fs::exists(tmp.file("m.urdf")));
  // The URDF cannot be put in place (a folder of that name): the meshes written are removed again.
  fs::create_directory(tmp.file("n.urdf"));
  fs::create_directory(tmp.file("n.urdf/keep"));
  EXPECT_THROW(kx::write_urdf(fx.m, fx.a, tmp.file("n.urdf")), kx::InputError);
  EXPECT_FALSE(fs::exists(tmp.file("n_meshes")));
  std::set<std::string> left;
  for (const auto& e : fs::directory_iterator(tmp.path())) left.insert(e.path().filename().string());
  EXPECT_EQ(left, (std::set<std::string>{"m_meshes", "n.urdf"}));
}

}  // namespace
