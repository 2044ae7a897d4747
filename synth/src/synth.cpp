// Mechanisms with known joints (see synth.h): poses, scenes and files.
//
// Conventions
// - Lengths are in mm.
// - Every part is a closed 2-manifold triangle mesh, each face counter-clockwise seen from outside, so its
//   signed volume is positive. Adjacent faces share vertices by index; no two vertices coincide.
// - Each mechanism is modelled in a local frame whose z axis is the joint axis, with the origin at the
//   centre of the parent's bearing (so the origin is the axis point nearest the contact's centroid).
//   make() then moves geometry and truth together by one rigid pose.
// - Parts are built from "chains" of rings: a ring is a closed polygon, counter-clockwise about the z axis
//   and star-shaped from it, placed at height z (or a single vertex on the axis). A chain lists the rings
//   of a part's cross-section outline in counter-clockwise order in the (radius, z) half-plane, e.g.
//   bottom centre -> bottom rim -> top rim -> top centre for a solid, or outer bottom -> outer top ->
//   inner top -> inner bottom (closed) for a block with a hole. Consecutive rings at different heights
//   are joined by a wall (equal vertex counts, vertex j to vertex j, subdivided along the wall); rings at
//   one height are joined by zipping the two polygons by angle (any vertex counts); an axis vertex is
//   joined to its ring by a fan. That order makes every face outward.
// - Parts of the servo kinds are stacks of prisms along z built from loops (a counter-clockwise polygon
//   at one height): walls between equal loops, and flat faces between an outer loop and the loops of
//   holes or of features standing on the face, triangulated on their boundary vertices (holes bridged to
//   the outline, ears clipped, edges flipped to constrained Delaunay). Features stacked on a face lie
//   strictly inside it, so every edge is shared by exactly two faces.

#include "kx/synth/synth.h"

#include "kinds.h"

#include "kx/mesh/io.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

namespace kx::synth {
namespace detail {
namespace {

/// The mechanism as exported with one file per link (a robot's link meshes): each link's parts become one
/// part named after the link, its bodies one mesh (closed each, touching where the parts touched); the
/// joints' contact parts, the stops and the isolated parts become their links (a stop inside one link
/// is dropped).
Mechanism per_link(const Mechanism& m) {
  std::map<std::string, std::string> link_of;
  for (const ModelLink& l : m.links)
    for (const std::string& p : l.parts) link_of[p] = l.name;
  std::map<std::string, const LocalPart*> part;
  for (const LocalPart& lp : m.parts) part[lp.name] = &lp;
  Mechanism out;
  out.root = m.root;
  std::vector<const ModelLink*> order;
  for (const ModelLink& l : m.links)
    if (l.name == m.root) order.insert(order.begin(), &l);
    else order.push_back(&l);
  for (const ModelLink* l : order) {
    LocalPart merged{l->name, {}};
    for (const std::string& name : l->parts) {
      const Mesh& mesh = part.at(name)->mesh;
      const auto base = static_cast<std::int32_t>(merged.mesh.v.size());
      merged.mesh.v.insert(merged.mesh.v.end(), mesh.v.begin(), mesh.v.end());
      for (const auto& f : mesh.f) merged.mesh.f.push_back({f[0] + base, f[1] + base, f[2] + base});
    }
    out.parts.push_back(std::move(merged));
    out.links.push_back({l->name, {l->name}});
  }
  out.joints = m.joints;
  for (ModelJoint& j : out.joints)
    for (std::string& c : j.contact_parts) c = link_of.at(c);
  for (const Model::PartsReason& st : m.stops) {
    Model::PartsReason t = st;
    for (std::string& q : t.parts) q = link_of.at(q);
    if (std::set<std::string>(t.parts.begin(), t.parts.end()).size() > 1) out.stops.push_back(std::move(t));
  }
  for (const std::string& q : m.isolated)
    if (std::find(out.isolated.begin(), out.isolated.end(), link_of.at(q)) == out.isolated.end()) out.isolated.push_back(link_of.at(q));
  return out;
}

Mechanism build(const std::string& kind, Rng& rng, const Res& res) {
  if (kind == "revolute") return revolute(rng, res, 0);
  if (kind == "clearance") return revolute(rng, res, 0.01);
  if (kind == "cylindrical") return cylindrical(rng, res);
  if (kind == "dshaft") return dshaft(rng, res);
  if (kind == "channel") return channel(rng, res);
  if (kind == "captured") return captured(rng, res);
  if (kind == "servo") return servo_pair(rng, res, false);
  if (kind == "stop") return servo_pair(rng, res, true);
  if (kind == "rest") return rest(rng, res);
  if (kind == "press") return press(rng, res);
  if (kind == "chain") return chain(rng, res);
  if (kind == "lever") return lever(rng, res);
  if (kind == "hinge") return hinge(rng, res);
  if (kind == "pocket") return pocket(rng, res);
  if (kind == "backmount") return backmount(rng, res);
  if (kind == "endstop") return carriage(rng, res, false);
  if (kind == "endstops") return carriage(rng, res, true);
  if (kind == "loosepin") return loose_pin(rng, res);
  if (kind == "tube") return tube_on_rod(rng, res);
  if (kind == "bolted") return bolted(rng, res, false);
  if (kind == "bolted_anon") return bolted(rng, res, true);
  if (kind == "horn") return horn(rng, res);
  if (kind == "lying") return lying(rng, res);
  if (kind == "play") return play(rng, res);
  if (kind == "enclosed") return enclosed(rng, res);
  if (kind == "arm") return arm(rng, res);
  if (kind == "arm_links") return per_link(arm(rng, res));
  if (kind == "pocket_links") return per_link(pocket(rng, res));
  throw UsageError("synth: unknown kind '" + kind + "'");
}

// ---- poses and assembly --------------------------------------------------------------------------

/// Rotation uniform over SO(3) (Shoemake's uniform unit quaternion), translation uniform in a cube of
/// +-`reach` mm.
Pose random_pose(Rng& rng, double reach) {
  const double u1 = rng.unit(), u2 = rng.unit(), u3 = rng.unit();
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  const Eigen::Quaterniond q(b * std::cos(kTwoPi * u3), a * std::sin(kTwoPi * u2), a * std::cos(kTwoPi * u2),
                             b * std::sin(kTwoPi * u3));
  Pose p;
  p.R = q.normalized().toRotationMatrix();
  for (int k = 0; k < 3; ++k) p.t[k] = rng.uniform(-reach, reach);
  return p;
}

void apply(const Pose& p, Mechanism& m) {
  for (LocalPart& part : m.parts)
    for (Vec3& v : part.mesh.v) v = p.R * v + p.t;
  for (ModelJoint& j : m.joints) {
    j.point = p.R * j.point + p.t;
    j.direction = (p.R * j.direction).normalized();
  }
}

void prefix(const std::string& pre, Mechanism& m) {
  for (LocalPart& p : m.parts) p.name = pre + p.name;
  for (ModelLink& l : m.links) {
    l.name = pre + l.name;
    for (std::string& s : l.parts) s = pre + s;
  }
  m.root = pre + m.root;
  for (ModelJoint& j : m.joints) {
    j.parent = pre + j.parent;
    j.child = pre + j.child;
    j.name = j.parent + "__" + j.child;
    for (std::string& s : j.contact_parts) s = pre + s;
  }
  for (Model::PartsReason& st : m.stops)
    for (std::string& s : st.parts) s = pre + s;
  for (std::string& s : m.isolated) s = pre + s;
}

Part to_part(const LocalPart& lp) {
  Part p;
  p.name = lp.name;
  p.source = lp.name + ".stl";
  p.V.resize(static_cast<Eigen::Index>(lp.mesh.v.size()), 3);
  for (std::size_t i = 0; i < lp.mesh.v.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = lp.mesh.v[i].transpose();
  p.F.resize(static_cast<Eigen::Index>(lp.mesh.f.size()), 3);
  for (std::size_t i = 0; i < lp.mesh.f.size(); ++i)
    for (int k = 0; k < 3; ++k) p.F(static_cast<Eigen::Index>(i), k) = lp.mesh.f[i][static_cast<std::size_t>(k)];
  return p;
}

/// Adds the mechanism's parts, links and joints to the scene; returns the volume of its root link, which
/// must be the largest link of the mechanism (the dimension ranges of each kind make sure of it).
double add(const Mechanism& m, Scene& s) {
  std::map<std::string, double> part_volume;
  for (const LocalPart& lp : m.parts) {
    Part p = to_part(lp);
    s.truth.parts.push_back({p.name, p.source, static_cast<long>(p.F.rows()), -1});
    part_volume[p.name] = signed_volume(p.V, p.F);
    s.assembly.parts.push_back(std::move(p));
    s.assembly.reports.emplace_back();
  }
  double root_volume = 0, largest_other = 0;
  for (const ModelLink& l : m.links) {
    double v = 0;
    for (const std::string& name : l.parts) v += part_volume.at(name);
    if (l.name == m.root)
      root_volume = v;
    else
      largest_other = std::max(largest_other, v);
  }
  if (!(root_volume > largest_other)) throw RuntimeFailure("synth: root " + m.root + " is not the largest link");
  s.truth.links.insert(s.truth.links.end(), m.links.begin(), m.links.end());
  s.truth.joints.insert(s.truth.joints.end(), m.joints.begin(), m.joints.end());
  s.truth.stops.insert(s.truth.stops.end(), m.stops.begin(), m.stops.end());
  s.truth.isolated.insert(s.truth.isolated.end(), m.isolated.begin(), m.isolated.end());
  return root_volume;
}

/// Axis-aligned bounds of a mechanism's vertices.
std::pair<Vec3, Vec3> extent(const Mechanism& m) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const LocalPart& p : m.parts)
    for (const Vec3& v : p.mesh.v) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  return {lo, hi};
}

/// The default contact tolerance of kinex for these parts: 2e-4 times their bounding box's diagonal.
double tolerance_of(const Mechanism& m) {
  const auto [lo, hi] = extent(m);
  return 2e-4 * (hi - lo).norm();
}

/// The coarse kinds: the fine kind's mechanism built again from the same draws with the chordal errors of
/// its bores (1.35 to 1.9 times the default tolerance of the posed fine mechanism) and of its shafts and
/// bosses (0.55 to 1.9 times), drawn from a generator of their own so that dimensions and pose stay the
/// fine kind's. Whole segment counts make the errors somewhat smaller than drawn (the tests check that
/// the deepest vertex pokes in by between the tolerance and twice it). The
/// tolerance is the posed one with or without `random_pose`, so that both give the same parts.
Mechanism coarse(const std::string& kind, Rng& rng, const Res& res, const Options& opt) {
  const bool servo = kind == "coarse_servo";
  if (!servo && kind != "coarse_revolute") throw UsageError("synth: unknown kind '" + kind + "'");
  Rng probe = rng;
  Mechanism fine = servo ? servo_pair(probe, res, false) : revolute(probe, res, 0);
  apply(random_pose(probe, 200), fine);
  const double tol = tolerance_of(fine);
  Rng own(opt.seed ^ 0x636f61727365ULL);  // "coarse"
  Chordal c;
  c.bore = own.uniform(1.35, 1.9) * tol;
  c.boss = own.uniform(0.55, 1.9) * tol;
  return servo ? servo_pair(rng, res, false, c) : revolute(rng, res, 0, c);
}

Scene start(const std::string& kind) {
  Scene s;
  s.assembly.source = kind;
  s.assembly.units = "mm";
  s.truth.units = "mm";
  s.truth.source = kind;
  return s;
}

/// All single mechanisms in a seed-dependent order, laid out along x with gaps of 20 to 35 mm between
/// their bounding boxes; each turned by its own random rotation, the whole moved by one random shift.
Scene make_scene(const Options& opt, const Res& res) {
  Rng rng(opt.seed);
  std::vector<std::string> order{"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance"};
  for (std::size_t i = order.size() - 1; i > 0; --i) std::swap(order[i], order[rng.index(i + 1)]);

  std::vector<Mechanism> mechs;
  double cursor = 0;
  for (std::size_t k = 0; k < order.size(); ++k) {
    Rng sub(rng.bits());
    Mechanism m = build(order[k], sub, res);
    Pose p = random_pose(sub, 0);  // rotation only: the layout places it
    if (!opt.random_pose) p = Pose{};
    apply(p, m);
    const auto [lo, hi] = extent(m);
    Pose shift;
    const double y = rng.uniform(-40, 40), z = rng.uniform(-40, 40);
    shift.t = Vec3(cursor - lo.x(), y - (lo.y() + hi.y()) / 2, z - (lo.z() + hi.z()) / 2);
    apply(shift, m);
    cursor = hi.x() + shift.t.x() + rng.uniform(20, 35);
    prefix("m" + std::to_string(k + 1) + "_", m);
    mechs.push_back(std::move(m));
  }
  // The row centred on the origin, then (posed only) shifted as a whole.
  Pose global;
  global.t = Vec3(-cursor / 2, 0, 0);
  for (int k = 0; k < 3; ++k) {
    const double u = rng.uniform(-200, 200);  // drawn either way: posed and unposed share dimensions
    if (opt.random_pose) global.t[k] += u;
  }
  for (Mechanism& m : mechs) apply(global, m);

  Scene s = start("scene");
  std::vector<std::pair<double, std::string>> roots;
  for (const Mechanism& m : mechs) roots.emplace_back(add(m, s), m.root);
  std::sort(roots.begin(), roots.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  for (const auto& r : roots) s.truth.roots.push_back(r.second);
  return s;
}


}  // namespace
}  // namespace detail

using namespace detail;

std::vector<std::string> kinds() {
  return {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance",
          "servo", "stop", "rest", "press", "chain", "lever", "hinge", "pocket", "endstop", "endstops",
          "loosepin", "tube", "bolted", "bolted_anon", "horn", "backmount", "coarse_revolute", "coarse_servo", "lying", "play", "enclosed", "arm", "arm_links", "pocket_links", "scene"};
}

Scene make(const std::string& kind, const Options& opt) {
  if (!std::isfinite(opt.resolution) || opt.resolution <= 0 || opt.resolution > 100)
    throw UsageError("synth: resolution must be in (0, 100], got " + std::to_string(opt.resolution));
  const Res res{opt.resolution};
  if (kind == "scene") return make_scene(opt, res);
  Rng rng(opt.seed);
  Mechanism m = kind.rfind("coarse_", 0) == 0 ? coarse(kind, rng, res, opt) : build(kind, rng, res);  // throws UsageError on an unknown kind
  Pose p = random_pose(rng, 200);
  if (!opt.random_pose) p = Pose{};
  apply(p, m);
  Scene s = start(kind);
  add(m, s);
  s.truth.roots.push_back(m.root);
  return s;
}

void write_scene(const Scene& s, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir + ": cannot create folder: " + ec.message());
  for (const Part& p : s.assembly.parts)
    write_stl((fs::path(dir) / (p.name + ".stl")).string(), p.V, p.F, "kinex synth " + s.truth.source);
  write_file_atomic((fs::path(dir) / "truth.json").string(), to_json(s.truth));
}

}  // namespace kx::synth