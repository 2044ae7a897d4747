// A mechanism in its own frame, with its truth, and the generator's kinds that build one (basic.cpp: shafts,
// rods and bars in bores, tubes and channels; servo.cpp: servo joints on flat rings, stops, rests, press
// fits, the chain, the lever between stop blocks, the hinge whose leaves meet; cad.cpp: the cases of CAD exports, a servo seated in a
// pocket, a carriage at its end stops, a link on a plain pin, a tube on a longer rod, bolted stacks, an arm
// lying on its base, a case with play in its seat, a block floating in a housing).
#pragma once

#include "mesher.h"

#include "kx/model/model.h"

namespace kx::synth::detail {

// ---- mechanisms ----------------------------------------------------------------------------------

/// A rigid motion x -> R x + t.
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
};


struct LocalPart {
  std::string name;
  Mesh mesh;
};

/// One mechanism in its own frame: parts (the root first), links, root link and joints.
struct Mechanism {
  std::vector<LocalPart> parts;
  std::vector<ModelLink> links;
  std::string root;
  std::vector<ModelJoint> joints;
  std::vector<Model::PartsReason> stops;
  std::vector<std::string> isolated;  // parts touching nothing by design (MODEL.md `isolated`)
};

/// Each part its own link.
inline std::vector<ModelLink> own_links(const std::vector<LocalPart>& parts) {
  std::vector<ModelLink> l;
  for (const LocalPart& p : parts) l.push_back({p.name, {p.name}});
  return l;
}

/// A joint about the local z axis through the origin.
inline ModelJoint joint(const std::string& parent, const std::string& child, JointType type,
                 std::optional<double> radius, const std::string& surface, double area) {
  ModelJoint j;
  j.name = parent + "__" + child;
  j.type = type;
  j.parent = parent;
  j.child = child;
  j.point = Vec3(0, 0, 0);
  j.direction = Vec3(0, 0, 1);
  j.contact_parts = {parent, child};
  j.contact_area = area;  // nominal area of the child's mating surfaces
  j.surface = surface;
  j.radius = radius;
  j.reason = "generator truth";
  return j;
}

/// Limits of the truth, with their reasons: a side given as nullopt is free.
inline void set_limits(ModelJoint& j, std::optional<double> lower, std::optional<double> upper, bool turn, const std::string& why_lower,
                const std::string& why_upper) {
  Limits l{lower, upper};
  LimitReasons r;
  if (lower) r.lower = why_lower;
  if (upper) r.upper = why_upper;
  (turn ? j.turn_limits : j.limits) = l;
  if (lower || upper) (turn ? j.turn_limit_reasons : j.limit_reasons) = r;
}

/// Phases for two coaxial circles of n1 and n2 segments such that no vertex of one lies at the angle of
/// a vertex of the other: angle differences between the two vertex sets form a lattice of spacing
/// 2 pi gcd / (n1 n2), and the second phase sits between 1/4 and 3/4 of the way between lattice points.
inline std::pair<double, double> phases(Rng& rng, int n1, int n2) {
  const double p1 = rng.uniform(0, kTwoPi / n1);
  const double lattice = kTwoPi * std::gcd(n1, n2) / (static_cast<double>(n1) * n2);
  return {p1, p1 + rng.uniform(0.25, 0.75) * lattice};
}

/// Shaft with two shoulders turning in the round bore of a block. `clearance`: radial gap between
/// shaft and bore (0 for `revolute`). Volumes: the block is the larger for every draw (worst case
/// 30 x 30 x 12 block with a 7 mm bore, 8950 mm^3, against a 7 mm shaft with 10 mm collars, 8070 mm^3).

inline void move(Mesh& m, const Pose& p) {
  for (Vec3& v : m.v) v = p.R * v + p.t;
}

/// Chordal errors (mm) of a coarse export: `bore` for the holes' polygons, `boss` for the shafts' and
/// bosses' polygons in them. Zero keeps a kind's own segment counts.
struct Chordal {
  double bore = 0, boss = 0;
};

/// Segments of a circle of radius r whose chords deviate from it by at most `sagitta` (at least 4).
inline int segments_for(double r, double sagitta) {
  return std::max(4, static_cast<int>(std::ceil(kPi / std::acos(1 - sagitta / r) - 1e-9)));
}

/// Chordal error of an n-gon inscribed in the circle of radius r.
inline double sagitta(double r, int n) { return r * (1 - std::cos(kPi / n)); }

// Polygons and plates shared by the kind files (servo.cpp).
Polygon shifted(Polygon p, const Vec2& d);
Polygon turned(Polygon p, double angle);
/// Closed polygon through the corners (counter-clockwise), each side cut into segments of about
/// `spacing` mm at resolution 1.
Polygon polyline(const std::vector<Vec2>& corners, const Res& res, double spacing);
/// Corners of the axis-aligned rectangle [x0, x1] x [y0, y1], counter-clockwise.
std::array<Vec2, 4> corners(double x0, double x1, double y0, double y1);
/// Depth of overlap of two convex quadrilaterals (separating axes; <= 0: apart or touching).
double overlap_depth(const std::array<Vec2, 4>& a, const std::array<Vec2, 4>& b);
/// Rectangle [x0, x1] x [y0, y1], corners exact.
Polygon box(double x0, double x1, double y0, double y1, const Res& res, double spacing);
/// Half disc of radius rho about the origin on the -y side and the rectangle |x| <= rho, 0 <= y <= len
/// (a tab |x| <= tab_w up to len + tab_len where tab_w > 0).
Polygon rounded_outline(double rho, double len, int n_half, const Res& res, double tab_w = 0, double tab_len = 0);
/// A plate between z0 and z1 of the outline with one through bore.
Mesh bored_plate(const Polygon& outline, const Polygon& bore, double z0, double z1, const Res& res);

Mechanism revolute(Rng& rng, const Res& res, double clearance, const Chordal& coarse = {});
Mechanism cylindrical(Rng& rng, const Res& res);
Mechanism dshaft(Rng& rng, const Res& res);
Mechanism channel(Rng& rng, const Res& res);
Mechanism captured(Rng& rng, const Res& res);
Mechanism servo_pair(Rng& rng, const Res& res, bool stop, const Chordal& coarse = {});
Mechanism rest(Rng& rng, const Res& res);
Mechanism press(Rng& rng, const Res& res);
Mechanism chain(Rng& rng, const Res& res);
Mechanism lever(Rng& rng, const Res& res);
/// Two leaves on a headed pin, each a thick knuckle plate through the axis in one half of the height and
/// a thin leaf in the other: turning either way, the leaves meet (revolute, both limits).
Mechanism hinge(Rng& rng, const Res& res);
Mechanism pocket(Rng& rng, const Res& res);
Mechanism backmount(Rng& rng, const Res& res);
Mechanism carriage(Rng& rng, const Res& res, bool both_ends);
Mechanism loose_pin(Rng& rng, const Res& res);
Mechanism tube_on_rod(Rng& rng, const Res& res);
Mechanism bolted(Rng& rng, const Res& res, bool neutral_names);
Mechanism horn(Rng& rng, const Res& res);
Mechanism lying(Rng& rng, const Res& res);
/// A case standing on its boss (a flat ring) between two walls of its bracket, clear of them by a few
/// tenths of a millimetre: it turns a degree or two each way and is stopped: play in a seat, one link.
Mechanism play(Rng& rng, const Res& res);
/// A block floating in a housing's cavity under an inward lip, touching nothing: it cannot leave, so it is
/// in the housing's link (isolated, merged).
Mechanism enclosed(Rng& rng, const Res& res);
Mechanism arm(Rng& rng, const Res& res);

}  // namespace kx::synth::detail
