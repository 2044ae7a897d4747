// The cases of assemblies exported from CAD with one file per part (see kinds.h): a servo body seated in a
// five-sided pocket of its bracket with its horn ring under an arm, a carriage on a rail at its end stops,
// a link on a plain pin, a tube on a longer rod, brackets held by bolt, washer and nut stacks, an arm lying
// on its base far from its axis.
#include "kinds.h"

namespace kx::synth::detail {

using Loop = Builder::Loop;

namespace {

/// A plate between z0 and z1 of the outline with through holes (each strictly inside it, apart).
Mesh holed_plate(const Polygon& outline, const std::vector<Polygon>& holes, double z0, double z1, const Res& res) {
  Builder b(res.step(2.5));
  const Loop o_lo = b.loop(outline, z0), o_hi = b.loop(outline, z1);
  b.wall(o_lo, o_hi);
  std::vector<Loop> lo, hi;
  lo.reserve(holes.size());
  hi.reserve(holes.size());
  std::vector<const Loop*> down, up;
  for (const Polygon& h : holes) {
    lo.push_back(b.loop(h, z0));
    hi.push_back(b.loop(h, z1));
    b.wall(hi.back(), lo.back());
  }
  for (std::size_t k = 0; k < holes.size(); ++k) {
    down.push_back(&lo[k]);
    up.push_back(&hi[k]);
  }
  b.face(o_hi, up, true);
  b.face(o_lo, down, false);
  return b.take();
}

/// Regular hexagon (a nut's or a bolt head's outline) of width `af` across flats about c, one corner at
/// angle `turn`, each side cut into segments of about 1 mm at resolution 1.
Polygon hexagon(const Vec2& c, double af, double turn, const Res& res) {
  const double rc = af / std::sqrt(3.0);
  std::vector<Vec2> corners;
  for (int k = 0; k < 6; ++k) {
    const double a = turn + k * kPi / 3;
    corners.push_back(c + rc * Vec2(std::cos(a), std::sin(a)));
  }
  return polyline(corners, res, 1.0);
}

/// The phase of an nh-gon coaxial with an ns-gon of phase ps such that no vertex of one lies at the angle
/// of a vertex of the other (see phases()).
double phase_against(Rng& rng, double ps, int ns, int nh) {
  const double lattice = kTwoPi * std::gcd(ns, nh) / (static_cast<double>(ns) * nh);
  return ps + rng.uniform(0.25, 0.75) * lattice;
}

/// A rigid motion that maps the coordinate axes onto signed coordinate axes: columns of R are the images
/// of x, y, z (entries 0 and +-1 only, so vertices move exactly up to the translation's rounding).
Pose axes(const Vec3& ex, const Vec3& ey, const Vec3& ez, const Vec3& t) {
  Pose p;
  p.R.col(0) = ex;
  p.R.col(1) = ey;
  p.R.col(2) = ez;
  p.t = t;
  return p;
}

}  // namespace

// ---- a servo body and the arm on its horn ring, for the pocket and the back mount --------------------

namespace {

// The body's box from zb to zt, with the horn ring (radius Rh, from its top face up to z = 0) and its boss
// (radius rb, height hb) on top; returns the bottom loop, closed by a plain face with `flat_bottom`, else
// left for the caller to close.
Loop servo_top(Builder& sb, const Polygon& body, double zb, double zt, double Rh, int n_ring, double p_ring, double rb, int n_boss,
               double p_boss, double hb, bool flat_bottom) {
  Loop b_lo = sb.loop(body, zb);
  const Loop b_hi = sb.loop(body, zt);
  sb.wall(b_lo, b_hi);
  if (flat_bottom) sb.face(b_lo, {}, false);
  const Loop r_lo = sb.loop(circle(Rh, n_ring, p_ring), zt), r_hi = sb.loop(r_lo.poly, 0);
  sb.face(b_hi, {&r_lo}, true);
  sb.wall(r_lo, r_hi);
  const Loop k_lo = sb.loop(circle(rb, n_boss, p_boss), 0), k_hi = sb.loop(k_lo.poly, hb);
  sb.face(r_hi, {&k_lo}, true);
  sb.wall(k_lo, k_hi);
  sb.face(k_hi, {}, true);
  return b_lo;
}

// Bracket and servo one link; the arm (a rounded plate about the axis, Ra wide and La long towards
// arm_dir, ta thick) lying on the horn ring with the boss in its bore: one revolute joint, turning all the
// way round.
Mechanism servo_arm(Mesh bracket, Mesh servo, const Res& res, double Rh, double rb, double hb, double Ra, double La, double arm_dir,
                    double ta, int n_hole, double p_hole) {
  const Polygon arm_outline = turned(rounded_outline(Ra, La, res.circle(64) / 2, res), arm_dir);
  Mechanism m;
  m.parts.push_back({"bracket", std::move(bracket)});
  m.parts.push_back({"servo", std::move(servo)});
  m.parts.push_back({"arm", bored_plate(arm_outline, circle(rb, n_hole, p_hole), 0, ta, res)});
  m.links = {{"bracket", {"bracket", "servo"}}, {"arm", {"arm"}}};
  m.root = "bracket";
  ModelJoint j = joint("bracket", "arm", JointType::Revolute, Rh, "mixed", kPi * (Rh * Rh - rb * rb) + kTwoPi * rb * hb);
  j.contact_parts = {"servo", "arm"};
  set_limits(j, std::nullopt, std::nullopt, false, "", "");
  m.joints.push_back(j);
  return m;
}

}  // namespace

// ---- a servo body seated in a pocket ----------------------------------------------------------------
//
// Frame: z the horn axis, the horn ring's top face at z = 0. The body is the box |x| <= bx, -yb <= y <= yf,
// zb <= z <= -th; the horn ring (radius Rh, from the body's top face up to z = 0) and its boss (radius rb,
// height hb) stand on its top face about the axis. The bracket's pocket holds the body with five of its faces
// on the body's faces (coincident, tessellated independently), open on the sixth: on the horn side (+z), on
// the opposite side (-z: the bracket covers the top face around a clearance hole for the ring), or at the
// body's horn end (-y: the bracket covers the far end, the horn end sticks out). The arm lies on the ring with
// the boss in its through hole. Truth: bracket and body one link (seated), one revolute joint to the arm
// about the horn axis, turning all the way round.

Mechanism pocket(Rng& rng, const Res& res) {
  const double Rh = rng.uniform(6, 9), th = rng.uniform(3, 4.5);     // horn ring radius and height
  const double rb = Rh * rng.uniform(0.3, 0.4), hb = rng.uniform(1.0, 1.8);  // boss
  const double bx = Rh + rng.uniform(2.5, 4), yb = Rh + rng.uniform(2.5, 4), yf = rng.uniform(24, 32);
  const double hgt = rng.uniform(20, 30), zt = -th, zb = zt - hgt;      // the body's height, top and bottom
  const double t = rng.uniform(2, th - 0.8);                           // bracket walls
  const double out = rng.uniform(2, 6);                                 // body beyond the rim (open z sides)
  const double rim_y = Rh + rng.uniform(1.5, 4);                        // the rim's y (open at the horn end)
  const int open = static_cast<int>(rng.index(3));                      // 0: +z, 1: -z, 2: -y
  const double gap = rng.uniform(0.6, 1.2);                             // ring to clearance hole (open -z)
  const double Ra = Rh + rng.uniform(1, 3), La = rng.uniform(30, 45), ta = hb + rng.uniform(1.5, 3);
  const double arm_dir = rng.uniform(0, kTwoPi);
  const int n_ring = res.circle(72), n_boss = res.circle(40), n_hole = distinct(res.circle(52), n_boss);
  const auto [p_boss, p_hole] = phases(rng, n_boss, n_hole);
  const double p_ring = rng.uniform(0, kTwoPi / n_ring);

  // The body.
  Builder sb(res.step(2.5));
  servo_top(sb, box(-bx, bx, -yb, yf, res, 2.0), zb, zt, Rh, n_ring, p_ring, rb, n_boss, p_boss, hb, true);

  // The bracket, built in its own frame with the pocket open towards +z': the body's cross-section
  // [x0, x1] x [y0, y1] (walls t around it), floor at z' = 0, rim at z' = depth, the outside from z' = -t.
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0, depth = 0;
  Pose to_local;
  std::optional<Polygon> floor_hole;
  if (open == 0) {  // frame = local, shifted: z' = z - zb
    x0 = -bx, x1 = bx, y0 = -yb, y1 = yf, depth = hgt - out;
    to_local = axes(Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ(), Vec3(0, 0, zb));
  } else if (open == 1) {  // turned half a turn about x: (x', y', z') -> (x', -y', zt - z')
    x0 = -bx, x1 = bx, y0 = -yf, y1 = yb, depth = hgt - out;
    to_local = axes(Vec3::UnitX(), -Vec3::UnitY(), -Vec3::UnitZ(), Vec3(0, 0, zt));
    floor_hole = circle(Rh + gap, res.circle(60), 0);
  } else {  // (x', y', z') -> (x', yf - z', y'): the floor on the body's far end, the rim at y = rim_y
    x0 = -bx, x1 = bx, y0 = zb, y1 = zt, depth = yf - rim_y;
    to_local = axes(Vec3::UnitX(), Vec3::UnitZ(), -Vec3::UnitY(), Vec3(0, yf, 0));
  }
  Builder kb(res.step(2.0));
  const Polygon outer = box(x0 - t, x1 + t, y0 - t, y1 + t, res, 2.5), inner = box(x0, x1, y0, y1, res, 1.5);
  const Loop o_lo = kb.loop(outer, -t), o_hi = kb.loop(outer, depth), i_hi = kb.loop(inner, depth), i_lo = kb.loop(inner, 0);
  kb.wall(o_lo, o_hi);
  kb.wall(i_hi, i_lo);
  kb.face(o_hi, {&i_hi}, true);
  if (floor_hole) {
    const Loop h_hi = kb.loop(*floor_hole, 0), h_lo = kb.loop(*floor_hole, -t);
    kb.wall(h_hi, h_lo);
    kb.face(i_lo, {&h_hi}, true);
    kb.face(o_lo, {&h_lo}, false);
  } else {
    kb.face(i_lo, {}, true);
    kb.face(o_lo, {}, false);
  }
  Mesh bracket = kb.take();
  move(bracket, to_local);

  return servo_arm(std::move(bracket), sb.take(), res, Rh, rb, hb, Ra, La, arm_dir, ta, n_hole, p_hole);
}

// ---- a servo body mounted on a bracket by its back face ------------------------------------------
//
// As CAD exports a servo screwed to an angle connector, the screws left out. Frame as the pocket's: z the
// horn axis, the horn ring's top face at z = 0, the body the box |x| <= bx, -yb <= y <= yf, zb <= z <= zt
// with the horn ring and its boss on top. Its back face (z = zb) has, about the axis, a boss ring flush with
// it (radii ri to ro) inside a groove (ro to rg, gd deep) and a recess inside the ring (ri, rd deep), and two
// blind screw holes near the far end. The bracket is a plate under the whole back face with through holes
// over the screw holes. The arm lies on the horn ring, the boss in its bore. The flush ring is a circle on a
// face that lies on the bracket beside it, not a ring to turn on. Truth: bracket and body one link (held by
// the back face: fastened), one revolute joint to the arm about the horn axis, turning all the way round.

Mechanism backmount(Rng& rng, const Res& res) {
  const double Rh = rng.uniform(6, 9), th = rng.uniform(3, 4.5);            // horn ring radius and height
  const double rb = Rh * rng.uniform(0.3, 0.4), hb = rng.uniform(1.0, 1.8);  // boss
  const double bx = Rh + rng.uniform(2.5, 4), yb = Rh + rng.uniform(2.5, 4), yf = rng.uniform(24, 32);
  const double hgt = rng.uniform(20, 30), zt = -th, zb = zt - hgt;
  const double ri = rng.uniform(2.5, 3.5), ro = ri + rng.uniform(1.2, 2.0), rg = ro + rng.uniform(1.5, 2.5);  // back: ring, groove
  const double gd = rng.uniform(0.8, 1.5), rd = rng.uniform(1.0, 2.0);
  const double rcs = rng.uniform(1.0, 1.4), dh = rng.uniform(5, 8), clear = rng.uniform(0.1, 0.3);  // screw holes
  const double xs = bx - rcs - rng.uniform(1.0, 2.0), ys = yf - rcs - rng.uniform(1.5, 4);
  const double tp = rng.uniform(2.5, 4);
  const double mx0 = rng.uniform(1, 8), mx1 = rng.uniform(1, 8), my0 = rng.uniform(1, 8), my1 = rng.uniform(1, 8);  // plate margins
  const double Ra = Rh + rng.uniform(1, 3), La = rng.uniform(30, 45), ta = hb + rng.uniform(1.5, 3);
  const double arm_dir = rng.uniform(0, kTwoPi);
  const int n_ring = res.circle(72), n_boss = res.circle(40), n_hole = distinct(res.circle(52), n_boss);
  const auto [p_boss, p_hole] = phases(rng, n_boss, n_hole);
  const double p_ring = rng.uniform(0, kTwoPi / n_ring);
  const int n_ri = res.circle(36), n_ro = distinct(res.circle(44), n_ri), n_rg = distinct(res.circle(52), n_ro);
  const int n_sh = res.circle(24), n_ph = distinct(res.circle(28), n_sh);

  // The body: sides, top with the horn ring and boss, back with its ring, groove, recess and screw holes.
  Builder sb(res.step(2.5));
  const Loop b_lo = servo_top(sb, box(-bx, bx, -yb, yf, res, 2.0), zb, zt, Rh, n_ring, p_ring, rb, n_boss, p_boss, hb, false);
  const Loop g_lo = sb.loop(circle(rg, n_rg, rng.uniform(0, 1)), zb), g_hi = sb.loop(g_lo.poly, zb + gd);
  const Loop o_lo = sb.loop(circle(ro, n_ro, rng.uniform(0, 1)), zb), o_hi = sb.loop(o_lo.poly, zb + gd);
  const Loop i_lo = sb.loop(circle(ri, n_ri, rng.uniform(0, 1)), zb), i_hi = sb.loop(i_lo.poly, zb + rd);
  sb.wall(g_hi, g_lo);                 // the groove's outer wall (a hole's)
  sb.face(g_hi, {&o_hi}, false);       // its floor
  sb.wall(o_lo, o_hi);                 // the ring's outside
  sb.face(o_lo, {&i_lo}, false);       // the ring, flush with the back face
  sb.wall(i_hi, i_lo);                 // the recess
  sb.face(i_hi, {}, false);
  const std::array<Vec2, 2> at{Vec2(-xs, ys), Vec2(xs, ys)};
  std::vector<Loop> h_lo, h_hi;
  for (std::size_t k = 0; k < 2; ++k) {
    h_lo.push_back(sb.loop(shifted(circle(rcs, n_sh, rng.uniform(0, 1)), at[k]), zb));
    h_hi.push_back(sb.loop(h_lo.back().poly, zb + dh));
    sb.wall(h_hi.back(), h_lo.back());
    sb.face(h_hi.back(), {}, false);
  }
  sb.face(b_lo, {&g_lo, &h_lo[0], &h_lo[1]}, false);

  // The bracket: a plate under the back face, through holes under the screw holes.
  Builder kb(res.step(2.5));
  const Polygon plate = box(-bx - mx0, bx + mx1, -yb - my0, yf + my1, res, 4.0);
  const Loop p_lo = kb.loop(plate, zb - tp), p_hi = kb.loop(plate, zb);
  kb.wall(p_lo, p_hi);
  std::vector<Loop> t_lo, t_hi;
  for (std::size_t k = 0; k < 2; ++k) {
    t_lo.push_back(kb.loop(shifted(circle(rcs + clear, n_ph, rng.uniform(0, 1)), at[k]), zb - tp));
    t_hi.push_back(kb.loop(t_lo.back().poly, zb));
    kb.wall(t_hi.back(), t_lo.back());
  }
  kb.face(p_hi, {&t_hi[0], &t_hi[1]}, true);
  kb.face(p_lo, {&t_lo[0], &t_lo[1]}, false);

  return servo_arm(kb.take(), sb.take(), res, Rh, rb, hb, Ra, La, arm_dir, ta, n_hole, p_hole);
}

// ---- a carriage on a rail at its end stops ------------------------------------------------------
//
// Frame: z along the rail. The rail's cross-section is |x| <= W/2, -H <= y <= 0, from z = 0 to Lr, with an
// end flange (a larger cross-section, tf thick) beyond z = 0 and, with `both_ends`, a second one beyond Lr.
// The carriage wraps the rail (top and both sides, its skirts short of the rail's foot), Lc long. One end
// flange: the carriage's end face lies on the flange; prismatic along +z, 0 on the flange side (blocked by
// the rail) and Lr where the carriage leaves the rail (contact ends). Two: the carriage anywhere between
// (touching the low end, the high end, or neither, one in three each), both limits blocked by the rail.

Mechanism carriage(Rng& rng, const Res& res, bool both_ends) {
  const double W = rng.uniform(10, 16), H = rng.uniform(8, 12);
  const double Lc = rng.uniform(18, 28), Lr = Lc * rng.uniform(3, 4);
  const double s = rng.uniform(3, 5), tc = rng.uniform(3, 5), hs = H * rng.uniform(0.5, 0.8);  // carriage walls
  const double tf = rng.uniform(5, 8), fx = rng.uniform(2, 4), fy = rng.uniform(2, 4), fd = rng.uniform(2, 4);
  double z0 = 0;  // the carriage's low end
  int at = 0;     // 0 at the low end, 1 at the high end, 2 between
  if (both_ends) {
    at = static_cast<int>(rng.index(3));
    const double u = rng.uniform(0.2, 0.8);
    z0 = at == 0 ? 0 : at == 1 ? Lr - Lc : u * (Lr - Lc);
  }
  const Polygon rail = box(-W / 2, W / 2, -H, 0, res, 2.0);
  const Polygon flange = box(-W / 2 - s - fx, W / 2 + s + fx, -H - fd, tc + fy, res, 2.5);

  Builder rb(res.step(3.0));
  const Loop f_lo = rb.loop(flange, -tf), f_hi = rb.loop(flange, 0), r_lo = rb.loop(rail, 0), r_hi = rb.loop(rail, Lr);
  rb.wall(f_lo, f_hi);
  rb.face(f_lo, {}, false);
  rb.face(f_hi, {&r_lo}, true);
  rb.wall(r_lo, r_hi);
  if (both_ends) {
    const Loop g_lo = rb.loop(flange, Lr), g_hi = rb.loop(flange, Lr + tf);
    rb.face(g_lo, {&r_hi}, false);
    rb.wall(g_lo, g_hi);
    rb.face(g_hi, {}, true);
  } else {
    rb.face(r_hi, {}, true);
  }

  const double a = W / 2, b = W / 2 + s;
  const Polygon u = polyline({{-b, -hs}, {-a, -hs}, {-a, 0}, {a, 0}, {a, -hs}, {b, -hs}, {b, tc}, {-b, tc}}, res, 1.2);
  Builder cb(res.step(2.0));
  const Loop c_lo = cb.loop(u, z0), c_hi = cb.loop(u, z0 + Lc);
  cb.wall(c_lo, c_hi);
  cb.face(c_lo, {}, false);
  cb.face(c_hi, {}, true);

  Mechanism m;
  m.parts.push_back({"rail", rb.take()});
  m.parts.push_back({"carriage", cb.take()});
  m.links = own_links(m.parts);
  m.root = "rail";
  const double end_face = both_ends && at == 2 ? 0 : 2 * b * tc + 2 * s * hs;
  ModelJoint j = joint("rail", "carriage", JointType::Prismatic, std::nullopt, "plane", (W + 2 * hs) * Lc + end_face);
  j.point = Vec3(0, 0, z0 + Lc / 2);
  if (both_ends)
    set_limits(j, -z0, Lr - Lc - z0, false, "blocked by rail", "blocked by rail");
  else
    set_limits(j, 0.0, Lr, false, "blocked by rail", "contact ends");
  m.joints.push_back(j);
  if (!both_ends || at == 0)
    m.stops.push_back({{"rail", "carriage"}, "carriage at its end stop on rail: sliding it the negative way along the joint axis is blocked, the other way free"});
  else if (at == 1)
    m.stops.push_back({{"rail", "carriage"}, "carriage at its end stop on rail: sliding it the positive way along the joint axis is blocked, the other way free"});
  return m;
}

// ---- a link on a plain pin ------------------------------------------------------------------------
//
// Frame: z the pin's axis, the bracket's top face at z = 0. The pin (radius rp) is pressed 0.1 mm into a
// blind bore of the bracket, its end on the bore's floor; the link (a rounded plate, tl thick) lies on the
// bracket's top face with the pin through its bore, the pin's free end flush with the link's top face or
// below it. No shoulder, head or collar: pulling the link off the pin is its only slide. Truth: bracket and
// pin one link (press), a revolute joint to the link turning all the way round.

constexpr double kPinPress = 0.1;

Mechanism loose_pin(Rng& rng, const Res& res) {
  const double rp = rng.uniform(3, 5), dp = rng.uniform(9, 12), tl = rng.uniform(5, 8);
  const double inset = rng.unit() < 0.5 ? 0 : rng.uniform(0.5, 2);  // the pin's end below the link's top
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40), tb = dp + rng.uniform(4, 6);
  const double Rl = rp + rng.uniform(4, 6), len = rng.uniform(25, 40), dir = rng.uniform(0, kTwoPi);
  const int n_pin = res.circle(48), n_bore = distinct(res.circle(60), n_pin), n_link = distinct(res.circle(56), n_pin);
  const auto [p_pin, p_bore] = phases(rng, n_pin, n_bore);
  const double p_link = phase_against(rng, p_pin, n_pin, n_link);

  Builder bb(res.step(2.5));
  const Loop o_lo = bb.loop(box(-w / 2, w / 2, -h / 2, h / 2, res, 2.5), -tb), o_hi = bb.loop(o_lo.poly, 0);
  const Loop h_hi = bb.loop(circle(rp - kPinPress, n_bore, p_bore), 0), h_lo = bb.loop(h_hi.poly, -dp);
  bb.wall(o_lo, o_hi);
  bb.face(o_lo, {}, false);
  bb.face(o_hi, {&h_hi}, true);
  bb.wall(h_hi, h_lo);
  bb.face(h_lo, {}, true);

  Mechanism m;
  m.parts.push_back({"bracket", bb.take()});
  m.parts.push_back({"pin", revolve({{0, -dp}, {rp, -dp}, {rp, tl - inset}, {0, tl - inset}}, n_pin, p_pin, res.step(3.0))});
  m.parts.push_back({"link", bored_plate(turned(rounded_outline(Rl, len, res.circle(48) / 2, res), dir),
                                         circle(rp, n_link, p_link), 0, tl, res)});
  m.links = {{"bracket", {"bracket", "pin"}}, {"link", {"link"}}};
  m.root = "bracket";
  const double face = kPi * Rl * Rl / 2 + 2 * Rl * len - kPi * rp * rp;  // the link's bottom face
  ModelJoint j = joint("bracket", "link", JointType::Revolute, rp, "mixed", kTwoPi * rp * (tl - inset) + face);
  j.contact_parts = {"pin", "link"};
  j.point = Vec3(0, 0, (tl - inset) / 2);
  set_limits(j, std::nullopt, std::nullopt, false, "", "");
  m.joints.push_back(j);
  return m;
}

// ---- a tube on a longer rod -------------------------------------------------------------------------
//
// Frame: z the rod's axis, the tube from z = -Lt/2 to Lt/2 on the rod, which reaches e1 beyond its low end
// and e2 beyond its high end (together 3 to 5 times the tube's length). Truth: cylindrical, the slide limited
// where the tube leaves the rod (contact ends), turning free.

Mechanism tube_on_rod(Rng& rng, const Res& res) {
  const double r = rng.uniform(4, 7), ro = r + rng.uniform(1.5, 3);
  const double Lt = rng.uniform(15, 25), extra = Lt * rng.uniform(3, 5);
  const double e1 = extra * rng.uniform(0.15, 0.85), e2 = extra - e1;
  const int nr = res.circle(64), nt = distinct(res.circle(90), nr), no = res.circle(72);
  const auto [pr, pt] = phases(rng, nr, nt);
  const double po = rng.uniform(0, kTwoPi / no);

  Mechanism m;
  const double z0 = -Lt / 2 - e1, z1 = Lt / 2 + e2;
  m.parts.push_back({"rod", revolve({{0, z0}, {r, z0}, {r, z1}, {0, z1}}, nr, pr, res.step(3.0))});
  m.parts.push_back({"tube", prism_with_hole(circle(ro, no, po), circle(r, nt, pt), -Lt / 2, Lt / 2, res.step(2.5))});
  m.links = own_links(m.parts);
  m.root = "rod";
  m.joints.push_back(joint("rod", "tube", JointType::Cylindrical, r, "cylinder", kTwoPi * r * Lt));
  set_limits(m.joints.back(), -(Lt + e1), Lt + e2, false, "contact ends", "contact ends");
  set_limits(m.joints.back(), std::nullopt, std::nullopt, true, "", "");
  return m;
}

// ---- bolted brackets --------------------------------------------------------------------------------
//
// Frame: z up, the plate's top face at z = 0. bracket_1 (a block) stands on the plate, held by two bolts
// through it and the plate: each bolt's hexagon head on a washer on the bracket (or straight on it), a nut
// under the plate on a washer (or straight on it), the bolt's end standing out below the nut. bracket_2
// (a second block) stands on the plate held by a rod (threads not modelled) through it and the plate with
// a nut at each end, on a washer or straight on the part. Every hole is tight (the shaft's radius) or a
// clearance hole (0.2 to 0.5 mm larger), drawn per hole; washers' bores tight or 0.2 to 0.4 mm larger; nuts'
// bores are the shaft's radius, touching it all round. Truth: everything one link, no joint. With
// `neutral_names` the parts are p1, p2, ... in the same order (plate, bracket_1, bracket_2, then each stack
// from the top down), so that no rule can go by names.

Mechanism bolted(Rng& rng, const Res& res, bool neutral_names) {
  const double rs = rng.uniform(4, 5), rr = rng.uniform(4, 5);  // bolt and rod radii
  const double tp = rng.uniform(6, 10), hb1 = rng.uniform(8, 12), hb2 = rng.uniform(10, 16);
  const double af = 3.3 * std::max(rs, rr), Rw = 2.1 * std::max(rs, rr);  // nut width across flats, washer
  const double tw = rng.uniform(2.5, 3), hn = 1.6 * std::max(rs, rr), hh = 1.3 * rs;
  const double pitch = 2 * Rw + rng.uniform(3, 8);                  // bolt to bolt
  const double mx = Rw + rng.uniform(1.5, 3), my = Rw + rng.uniform(1.5, 3);  // bracket_1 beyond the washers
  const double w1 = pitch + 2 * mx, d1 = 2 * my;
  const double w2 = 2 * (Rw + rng.uniform(2, 4)), d2 = 2 * (Rw + rng.uniform(2, 4));
  const double gap12 = rng.uniform(8, 15), margin = rng.uniform(8, 12);
  const double e_bolt = rng.uniform(1, 3), e_rod = rng.uniform(1, 3);
  // Centres along x: bracket_1 at c1, bracket_2 at c2; the plate around both.
  const double c1 = -(w1 + gap12) / 2, c2 = (w2 + gap12) / 2;
  const double px0 = c1 - w1 / 2 - margin, px1 = c2 + w2 / 2 + margin, py = std::max(d1, d2) / 2 + margin;
  const int ns = res.circle(40), nr = distinct(res.circle(40), ns);
  const int n_hole = distinct(distinct(res.circle(52), ns), nr), n_nut = distinct(distinct(res.circle(48), ns), nr),
            n_wb = distinct(distinct(res.circle(44), ns), nr), n_bk = distinct(distinct(res.circle(36), ns), nr);
  const int n_wo = res.circle(56);

  struct Stack {
    Vec2 c;
    bool rod;
    double r, phase, hole_top, hole_plate;  // radius, polygon phase, the holes' radii
    bool washer_top, washer_bottom;
    double wb_top, wb_bottom;               // washer bores
    double ph_top, ph_plate, ph_nut1, ph_nut2, ph_w1, ph_w2, turn1, turn2;
  };
  auto clearance = [&]() { return rng.unit() < 0.5 ? 0.0 : rng.uniform(0.2, 0.5); };
  auto washer = [&]() { return rng.unit() < 0.5 ? 0.0 : rng.uniform(0.2, 0.4); };
  std::vector<Stack> stacks;
  for (int k = 0; k < 3; ++k) {
    Stack st{};
    st.rod = k == 2;
    st.c = st.rod ? Vec2(c2, 0) : Vec2(c1 + (k == 0 ? -pitch / 2 : pitch / 2), 0);
    st.r = st.rod ? rr : rs;
    const int n = st.rod ? nr : ns;
    st.phase = rng.uniform(0, kTwoPi / n);
    st.hole_top = st.r + clearance();
    st.hole_plate = st.r + clearance();
    st.washer_top = rng.unit() < 0.75;
    st.washer_bottom = rng.unit() < 0.75;
    st.wb_top = st.r + washer();
    st.wb_bottom = st.r + washer();
    st.ph_top = phase_against(rng, st.phase, n, n_bk);
    st.ph_plate = phase_against(rng, st.phase, n, n_hole);
    st.ph_nut1 = phase_against(rng, st.phase, n, n_nut);
    st.ph_nut2 = phase_against(rng, st.phase, n, n_nut);
    st.ph_w1 = phase_against(rng, st.phase, n, n_wb);
    st.ph_w2 = phase_against(rng, st.phase, n, n_wb);
    st.turn1 = rng.uniform(0, kPi / 3);
    st.turn2 = rng.uniform(0, kPi / 3);
    stacks.push_back(st);
  }

  Mechanism m;
  std::vector<Polygon> plate_holes, b1_holes, b2_holes;
  for (const Stack& st : stacks) {
    plate_holes.push_back(shifted(circle(st.hole_plate, n_hole, st.ph_plate), st.c));
    (st.rod ? b2_holes : b1_holes).push_back(shifted(circle(st.hole_top, n_bk, st.ph_top), st.c));
  }
  m.parts.push_back({"plate", holed_plate(box(px0, px1, -py, py, res, 5.0), plate_holes, -tp, 0, res)});
  m.parts.push_back({"bracket_1", holed_plate(box(c1 - w1 / 2, c1 + w1 / 2, -d1 / 2, d1 / 2, res, 2.0), b1_holes, 0, hb1, res)});
  m.parts.push_back({"bracket_2", holed_plate(box(c2 - w2 / 2, c2 + w2 / 2, -d2 / 2, d2 / 2, res, 2.0), b2_holes, 0, hb2, res)});
  int bolts = 0, nuts = 0, washers = 0;
  for (const Stack& st : stacks) {
    const int n = st.rod ? nr : ns;
    const double top = st.rod ? hb2 : hb1;
    const Polygon shaft = shifted(circle(st.r, n, st.phase), st.c);
    const double z_top = top + (st.washer_top ? tw : 0);          // the head's or the upper nut's bottom
    const double z_bot = -tp - (st.washer_bottom ? tw : 0);       // the lower nut's top
    const double z_end = z_bot - hn - (st.rod ? e_rod : e_bolt);  // the shaft's low end
    auto add_washer = [&](double z0, double bore, double ph) {
      m.parts.push_back({"washer_" + std::to_string(++washers),
                         bored_plate(shifted(circle(Rw, n_wo, 0), st.c), shifted(circle(bore, n_wb, ph), st.c), z0, z0 + tw, res)});
    };
    auto add_nut = [&](double z0, double ph, double turn) {
      m.parts.push_back({"nut_" + std::to_string(++nuts),
                         bored_plate(hexagon(st.c, af, turn, res), shifted(circle(st.r, n_nut, ph), st.c), z0, z0 + hn, res)});
    };
    Builder b(res.step(3.0));
    const Loop s_lo = b.loop(shaft, z_end);
    b.face(s_lo, {}, false);
    if (st.rod) {  // a plain rod standing out above its upper nut as below its lower one
      const Loop s_hi = b.loop(shaft, z_top + hn + e_rod);
      b.wall(s_lo, s_hi);
      b.face(s_hi, {}, true);
      m.parts.push_back({"rod", b.take()});
    } else {
      const Loop s_hi = b.loop(shaft, z_top), h_lo = b.loop(hexagon(st.c, 1.5 * 2 * rs, st.turn1, res), z_top),
                 h_hi = b.loop(h_lo.poly, z_top + hh);
      b.wall(s_lo, s_hi);
      b.face(h_lo, {&s_hi}, false);
      b.wall(h_lo, h_hi);
      b.face(h_hi, {}, true);
      m.parts.push_back({"bolt_" + std::to_string(++bolts), b.take()});
    }
    if (st.washer_top) add_washer(top, st.wb_top, st.ph_w1);
    if (st.rod) add_nut(z_top, st.ph_nut1, st.turn1);
    if (st.washer_bottom) add_washer(-tp - tw, st.wb_bottom, st.ph_w2);
    add_nut(z_bot - hn, st.ph_nut2, st.turn2);
  }
  if (neutral_names)
    for (std::size_t k = 0; k < m.parts.size(); ++k) m.parts[k].name = std::string(1, 'p').append(std::to_string(k + 1));
  ModelLink all{m.parts[0].name, {}};
  for (const LocalPart& p : m.parts) all.parts.push_back(p.name);
  m.links = {all};
  m.root = all.name;
  return m;
}

// ---- a servo with its horn and screws as separate parts ---------------------------------------------
//
// As CAD exports a servo sub-assembly. Frame: z the output axis, the case's top face at z = 0. The case is
// the box |x| <= bx, -yb <= y <= yf, -hgt <= z <= 0, with the output boss (radius rb, height hb) on its top
// face and two screws (`fixing_1`, `fixing_2`: a head on the top face, the shank in a blind hole of the
// case, touching nothing else) near its far end; it stands on a plate with a round hole under it. The horn is a disc (radius Rh, from z = 0 to th) on the
// case's top face, its bore from below on the boss (the boss's top face on the bore's ceiling) and a screw
// hole above. The arm lies on the horn. The horn's screw (`horn_fixing`) is in the horn's hole, its end
// short of the boss, and either (one draw in two) its head on the arm, the shank through the arm's hole
// (tight or 0.2 to 0.4 mm larger): it clamps the arm to the horn; or its head on the horn inside an opening
// of the arm larger than the head: it holds the horn only (the boss then has 0.15 to 0.3 mm of clearance in
// the horn's bore, so that the horn lies on the case and under the arm on flat rings alone). Truth: one
// revolute joint from the case to the arm about the axis, turning all the way round; the screws in the
// link of what they hold; the plate in the case's (a face held there around a hole, no ring to turn on). In the second case the horn (a part whose contacts are all coaxial, reaching two
// links) is merged into the case's link, the larger (MODEL.md, pins: both fit on coincident faces).

Mechanism horn(Rng& rng, const Res& res) {
  const double Rh = rng.uniform(6, 9), th = rng.uniform(5, 6.5);          // horn (with its hub)
  const double rb = rng.uniform(2, 2.8), hb = rng.uniform(1.0, 1.5);      // boss
  const double rsc = rng.uniform(0.8, 1.0), rhd = 1.7 * rsc, hh = rng.uniform(1.0, 1.4);  // horn screw
  const double bx = Rh + rng.uniform(3, 5), yb = Rh + rng.uniform(3, 5), yf = rng.uniform(22, 30), hgt = rng.uniform(18, 26);
  const double rcs = rng.uniform(1.0, 1.4), rch = 1.8 * rcs, hcs = rng.uniform(0.9, 1.3);  // case screws
  const double dh = rng.uniform(6, 9), ds = dh - rng.uniform(0.5, 1.0);   // their holes' depth, their shanks
  const double xs = bx - rch - rng.uniform(0.8, 1.5), ys = rng.uniform(std::max(Rh + 4, yf - 8), yf - rch - 1);
  const bool on_arm = rng.unit() < 0.5;
  const double boss_gap = on_arm ? 0.0 : rng.uniform(0.15, 0.3);
  const double ta = rng.uniform(3, 4), Ra = Rh + rng.uniform(1, 3), La = rng.uniform(30, 45), arm_dir = rng.uniform(0, kTwoPi);
  const double arm_hole = on_arm ? rsc + (rng.unit() < 0.5 ? 0.0 : rng.uniform(0.2, 0.4)) : rhd + rng.uniform(0.6, 1.5);
  const double z_end = hb + rng.uniform(0.3, 0.6);                       // the horn screw's end
  const double z_head = on_arm ? th + ta : th;                            // its head's underside
  const int n_boss = res.circle(40), n_bore = distinct(res.circle(44), n_boss);
  const int n_hole = res.circle(28), n_shank = distinct(res.circle(24), n_hole), n_arm = distinct(res.circle(30), n_shank);
  const int n_horn = res.circle(72), n_head = res.circle(28);
  const auto [p_boss, p_bore] = phases(rng, n_boss, n_bore);
  const auto [p_hole, p_shank] = phases(rng, n_hole, n_shank);
  const double p_arm = phase_against(rng, p_shank, n_shank, n_arm);

  // The case, its boss and the screws' blind holes.
  const std::array<Vec2, 2> at{Vec2(-xs, ys), Vec2(xs, ys)};
  const int n_ch = res.circle(28), n_cs = distinct(res.circle(24), n_ch);
  std::array<double, 2> ph_ch{}, ph_cs{};
  for (std::size_t k = 0; k < 2; ++k) std::tie(ph_ch[k], ph_cs[k]) = phases(rng, n_ch, n_cs);
  Builder cb(res.step(2.5));
  const Polygon body = box(-bx, bx, -yb, yf, res, 2.0);
  const Loop c_lo = cb.loop(body, -hgt), c_hi = cb.loop(body, 0);
  cb.wall(c_lo, c_hi);
  cb.face(c_lo, {}, false);
  const Loop k_lo = cb.loop(circle(rb, n_boss, p_boss), 0), k_hi = cb.loop(k_lo.poly, hb);
  cb.wall(k_lo, k_hi);
  cb.face(k_hi, {}, true);
  std::vector<Loop> h_top, h_bot;
  for (std::size_t k = 0; k < 2; ++k) {
    h_top.push_back(cb.loop(shifted(circle(rcs, n_ch, ph_ch[k]), at[k]), 0));
    h_bot.push_back(cb.loop(h_top.back().poly, -dh));
    cb.wall(h_top.back(), h_bot.back());
    cb.face(h_bot.back(), {}, true);
  }
  cb.face(c_hi, {&k_lo, &h_top[0], &h_top[1]}, true);

  // A headed screw: the shank of radius r from z0 to z1, the head of radius rh from z1 to z1 + h.
  auto screw = [&](const Vec2& c, double r, int n, double ph, double rh, double z0, double z1, double h) {
    Builder b(res.step(2.0));
    const Loop s_lo = b.loop(shifted(circle(r, n, ph), c), z0), s_hi = b.loop(s_lo.poly, z1);
    b.face(s_lo, {}, false);
    b.wall(s_lo, s_hi);
    const Loop e_lo = b.loop(shifted(circle(rh, n_head, 0), c), z1), e_hi = b.loop(e_lo.poly, z1 + h);
    b.face(e_lo, {&s_hi}, false);
    b.wall(e_lo, e_hi);
    b.face(e_hi, {}, true);
    return b.take();
  };

  // The horn: bottom face, bore, ceiling, screw hole, top face, rim.
  Builder hb_(res.step(2.0));
  const Loop o_lo = hb_.loop(circle(Rh, n_horn, rng.uniform(0, kTwoPi / n_horn)), 0), o_hi = hb_.loop(o_lo.poly, th);
  const Loop b_lo = hb_.loop(circle(rb + boss_gap, n_bore, p_bore), 0), b_hi = hb_.loop(b_lo.poly, hb);
  const Loop s_lo = hb_.loop(circle(rsc, n_hole, p_hole), hb), s_hi = hb_.loop(s_lo.poly, th);
  hb_.wall(o_lo, o_hi);
  hb_.face(o_lo, {&b_lo}, false);
  hb_.wall(b_hi, b_lo);
  hb_.face(b_hi, {&s_lo}, false);
  hb_.wall(s_hi, s_lo);
  hb_.face(o_hi, {&s_hi}, true);

  // The plate the case stands on, with a round hole under the case (for its cable): a face around a
  // circle, not a ring to turn on.
  const double tp = rng.uniform(2.5, 4), mp = rng.uniform(3, 8), rp = rng.uniform(2, 4);
  // Near a corner of the case's footprint, well off its centre (a hole centred under a face would be a
  // washer's bore).
  const Vec2 hp((rng.unit() < 0.5 ? -1 : 1) * (bx - rp - rng.uniform(1, 2)), rng.unit() < 0.5 ? -yb + rp + rng.uniform(1, 2) : yf - rp - rng.uniform(1, 2));
  Mesh plate = bored_plate(box(-bx - mp, bx + mp, -yb - mp, yf + mp, res, 4.0), shifted(circle(rp, res.circle(48), rng.uniform(0, 1)), hp), -hgt - tp, -hgt, res);

  const Polygon arm_outline = turned(rounded_outline(Ra, La, res.circle(64) / 2, res), arm_dir);
  Mechanism m;
  m.parts.push_back({"case", cb.take()});
  m.parts.push_back({"plate", std::move(plate)});
  for (std::size_t k = 0; k < 2; ++k)
    m.parts.push_back({"fixing_" + std::to_string(k + 1), screw(at[k], rcs, n_cs, ph_cs[k], rch, -ds, 0, hcs)});
  m.parts.push_back({"horn", hb_.take()});
  m.parts.push_back({"horn_fixing", screw(Vec2::Zero(), rsc, n_shank, p_shank, rhd, z_end, z_head, hh)});
  m.parts.push_back({"arm", bored_plate(arm_outline, circle(arm_hole, on_arm ? n_arm : res.circle(40), p_arm), th, th + ta, res)});
  if (on_arm)
    m.links = {{"case", {"case", "plate", "fixing_1", "fixing_2"}}, {"arm", {"arm", "horn", "horn_fixing"}}};
  else
    m.links = {{"case", {"case", "plate", "fixing_1", "fixing_2", "horn", "horn_fixing"}}, {"arm", {"arm"}}};
  m.root = "case";
  ModelJoint j = joint("case", "arm", JointType::Revolute, Rh, on_arm ? "mixed" : "plane",
                       on_arm ? kPi * (Rh * Rh - rb * rb) + kTwoPi * rb * hb : kPi * (Rh * Rh - arm_hole * arm_hole));
  j.contact_parts = on_arm ? decltype(j.contact_parts){"case", "horn"} : decltype(j.contact_parts){"horn", "arm"};
  set_limits(j, std::nullopt, std::nullopt, false, "", "");
  m.joints.push_back(j);
  return m;
}

// ---- an arm lying on its base -----------------------------------------------------------------------
//
// Frame: z the joint axis, the base's front face at z = 0. The base is one prism from z = -tz to 0: a floor
// (its top face the plane y = -h, h below the axis) and a tower about the axis with a blind bore. The arm: a
// shaft in the bore (its end short of the bore's floor), a plate lying on the base's front face, and at its
// far end a foot reaching back below z = 0 whose bottom face lies on the floor's top face, 50 to 100 mm from
// the axis. Truth: revolute, the arm resting on the base: turning it the negative way (down) blocked at 0,
// the positive way blocked where the foot, swung round, first meets the floor again (found on the exact
// outlines, to 1e-9 rad); the resting contact a stop.

/// Corners of the axis-aligned rectangle [x0, x1] x [y0, y1].
std::array<Vec2, 4> corners(double x0, double x1, double y0, double y1) {
  return {Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)};
}

/// Depth of overlap of two convex quadrilaterals (separating axes; <= 0: apart or touching).
double overlap_depth(const std::array<Vec2, 4>& a, const std::array<Vec2, 4>& b) {
  double depth = 1e300;
  for (const auto* poly : {&a, &b})
    for (std::size_t k = 0; k < 4; ++k) {
      const Vec2 e = (*poly)[(k + 1) % 4] - (*poly)[k];
      const Vec2 n(-e.y(), e.x());
      double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
      for (const Vec2& p : a) {
        a0 = std::min(a0, n.dot(p) / n.norm());
        a1 = std::max(a1, n.dot(p) / n.norm());
      }
      for (const Vec2& p : b) {
        b0 = std::min(b0, n.dot(p) / n.norm());
        b1 = std::max(b1, n.dot(p) / n.norm());
      }
      depth = std::min(depth, std::min(a1, b1) - std::max(a0, b0));
    }
  return depth;
}

Mechanism lying(Rng& rng, const Res& res) {
  const double rs = rng.uniform(3, 4.5), ds = rng.uniform(8, 12);        // shaft radius, bore depth
  const double tz = ds + rng.uniform(6, 10), ta = rng.uniform(3, 5);    // base depth, arm plate
  const double h = rs + rng.uniform(8, 12), tf = rng.uniform(8, 12);    // axis above the floor; floor
  const double wt = rs + rng.uniform(5, 8), yt = rs + rng.uniform(5, 8);  // tower half width, top
  const double D = rng.uniform(50, 100);                                 // foot centre from the axis
  const double a = rng.uniform(3, 5), hf = rng.uniform(3, 5), f = rng.uniform(3, tz - 2);  // foot
  const int n_shaft = res.circle(48), n_bore = distinct(res.circle(64), n_shaft);
  const auto [p_shaft, p_bore] = phases(rng, n_shaft, n_bore);
  const double xf = std::sqrt(D * D - (h - hf / 2) * (h - hf / 2));    // foot centre's x
  const double xa = wt + rng.uniform(3, 6), xb = xf + a + rng.uniform(5, 15);  // floor's ends

  // The base.
  Builder bb(res.step(2.5));
  const Polygon outline = polyline({{-xa, -h - tf}, {xb, -h - tf}, {xb, -h}, {wt, -h}, {wt, yt}, {-wt, yt}, {-wt, -h}, {-xa, -h}}, res, 2.5);
  const Loop o_lo = bb.loop(outline, -tz), o_hi = bb.loop(outline, 0);
  const Loop h_hi = bb.loop(circle(rs, n_bore, p_bore), 0), h_lo = bb.loop(h_hi.poly, -ds);
  bb.wall(o_lo, o_hi);
  bb.face(o_lo, {}, false);
  bb.face(o_hi, {&h_hi}, true);
  bb.wall(h_hi, h_lo);
  bb.face(h_lo, {}, true);

  // The arm: a bar from the axis to beyond the foot, wide enough to hold the foot's outline inside its own.
  const Vec2 fc(xf, -h + hf / 2);
  const double ang = std::atan2(fc.y(), fc.x());
  const Vec2 along(std::cos(ang), std::sin(ang)), across(-along.y(), along.x());
  const std::array<Vec2, 4> foot = corners(xf - a, xf + a, -h, -h + hf);
  double half = rs + rng.uniform(4, 6), reach = 0;
  for (const Vec2& c : foot) {
    half = std::max(half, std::abs(c.dot(across)) + 1.5);
    reach = std::max(reach, c.dot(along) + 2);
  }
  Builder ab(res.step(2.5));
  const Polygon bar = turned(rounded_outline(half, reach, res.circle(48) / 2, res), ang - kPi / 2);
  const Loop p_lo = ab.loop(bar, 0), p_hi = ab.loop(bar, ta);
  const Loop s_lo = ab.loop(circle(rs, n_shaft, p_shaft), -ds + 0.5), s_hi = ab.loop(s_lo.poly, 0);
  const Loop f_lo = ab.loop(box(xf - a, xf + a, -h, -h + hf, res, 1.0), -f), f_hi = ab.loop(f_lo.poly, 0);
  ab.wall(p_lo, p_hi);
  ab.face(p_hi, {}, true);
  ab.face(p_lo, {&s_hi, &f_hi}, false);
  ab.wall(s_lo, s_hi);
  ab.face(s_lo, {}, false);
  ab.wall(f_lo, f_hi);
  ab.face(f_lo, {}, false);

  // The upper limit: the first turn the positive way at which the foot overlaps the floor or the tower.
  const std::array<Vec2, 4> floor = corners(-xa, xb, -h - tf, -h), tower = corners(-wt, wt, -h, yt);
  auto hits = [&](double phi) {
    std::array<Vec2, 4> q = foot;
    const Eigen::Rotation2Dd r(phi);
    for (Vec2& c : q) c = r * c;
    return std::max(overlap_depth(q, floor), overlap_depth(q, tower)) > 1e-9;
  };
  double lo = 1e-6, hi = -1;
  for (double phi = 1e-3; phi < kTwoPi; phi += 1e-3) {
    if (hits(phi)) {
      hi = phi;
      break;
    }
    lo = phi;
  }
  if (hi < 0) throw RuntimeFailure("synth: the lying arm's foot never meets its base");
  while (hi - lo > 1e-10) {
    const double mid = (lo + hi) / 2;
    (hits(mid) ? hi : lo) = mid;
  }

  Mechanism m;
  m.parts.push_back({"base", bb.take()});
  m.parts.push_back({"arm", ab.take()});
  m.links = own_links(m.parts);
  m.root = "base";
  const double plate_area = kPi * half * half / 2 + 2 * half * reach;  // an upper bound of the face on the base
  ModelJoint j = joint("base", "arm", JointType::Revolute, rs, "mixed", kTwoPi * rs * (ds - 0.5) + plate_area + 2 * a * f);
  set_limits(j, 0.0, lo, false, "blocked by base", "blocked by base");
  m.joints.push_back(j);
  m.stops.push_back({{"base", "arm"}, "arm rests on base far from the axis: turning it the negative way about the joint axis is blocked, the other way free"});
  return m;
}


// ---- an arm of them ---------------------------------------------------------------------------------
//
// Four revolute joints, all axes parallel (z), each turned by a random angle (+-60 deg), the links stacked
// in height so that none sweeps into another. The base: a plate, and on it bracket_0, a pocket open on the
// horn side with a flange held to the plate by two bolts (hexagon heads on washers, nuts under the plate),
// with servo_1 seated in it. arm_1 lies on servo_1's horn ring (its boss in arm_1's bore) and carries
// servo_2 seated in a pocket standing on its top face, and a foot under its far end, 50 to 100 mm from its
// axis, lying on the plate (a stop). arm_2 lies on servo_2's horn and holds a plain pin pressed 0.1 mm into
// a blind bore at its far end; arm_3 lies on arm_2 with the pin through its bore, the pin's end flush with
// arm_3's top face or inside it, and carries servo_3 in a pocket; arm_4 lies on servo_3's horn. All the
// servos are one model. Truth: links base (plate, bracket_0, servo_1, the bolts, washers and nuts), arm_1
// (with servo_2), arm_2 (with the pin), arm_3 (with servo_3), arm_4; every joint turns all the way round.

namespace {

/// One servo model for the arm: a box body |x| <= bx, -yb <= y <= yf, from the horn face down by th + hgt,
/// a horn ring (Rh) and its boss (rb, hb) on top, in a pocket with walls t and `out` of the body above them.
struct BoxServo {
  double Rh, th, rb, hb, bx, yb, yf, hgt, t, out;
  int n_ring, n_boss, n_hole;
};

/// The body in its horn frame (the horn ring's face at z = 0).
Mesh box_servo(const BoxServo& s, double p_ring, double p_boss, const Res& res) {
  Builder sb(res.step(2.5));
  const double zt = -s.th, zb = zt - s.hgt;
  const Loop b_lo = sb.loop(box(-s.bx, s.bx, -s.yb, s.yf, res, 2.0), zb), b_hi = sb.loop(b_lo.poly, zt);
  sb.wall(b_lo, b_hi);
  sb.face(b_lo, {}, false);
  const Loop r_lo = sb.loop(circle(s.Rh, s.n_ring, p_ring), zt), r_hi = sb.loop(r_lo.poly, 0);
  sb.face(b_hi, {&r_lo}, true);
  sb.wall(r_lo, r_hi);
  const Loop k_lo = sb.loop(circle(s.rb, s.n_boss, p_boss), 0), k_hi = sb.loop(k_lo.poly, s.hb);
  sb.face(r_hi, {&k_lo}, true);
  sb.wall(k_lo, k_hi);
  sb.face(k_hi, {}, true);
  return sb.take();
}

/// Pocket walls standing on a face at height z0 of a part being built, about a servo whose horn axis is at
/// c (its body along +y): returns the walls' outer loop at z0 (a hole of that face); the pocket's floor is
/// the face's region inside the walls, built here.
Loop pocket_walls(Builder& b, const BoxServo& s, const Vec2& c, double z0, const Res& res) {
  const double depth = s.hgt - s.out;
  const Polygon outer = shifted(box(-s.bx - s.t, s.bx + s.t, -s.yb - s.t, s.yf + s.t, res, 2.5), c);
  const Polygon inner = shifted(box(-s.bx, s.bx, -s.yb, s.yf, res, 1.5), c);
  const Loop o_lo = b.loop(outer, z0), o_hi = b.loop(outer, z0 + depth), i_hi = b.loop(inner, z0 + depth), i_lo = b.loop(inner, z0);
  b.wall(o_lo, o_hi);
  b.wall(i_hi, i_lo);
  b.face(o_hi, {&i_hi}, true);
  b.face(i_lo, {}, true);
  return o_lo;
}

Pose frame(const Pose& f, const Vec3& at, double angle) {
  Pose p;
  p.t = f.t + f.R * at;
  p.R = f.R * Eigen::AngleAxisd(angle, Vec3::UnitZ()).toRotationMatrix();
  return p;
}

}  // namespace

Mechanism arm(Rng& rng, const Res& res) {
  BoxServo s{};
  s.Rh = rng.uniform(6, 8);
  s.th = rng.uniform(3, 4);
  s.rb = s.Rh * rng.uniform(0.3, 0.4);
  s.hb = rng.uniform(1.0, 1.8);
  s.bx = s.Rh + rng.uniform(2.5, 4);
  s.yb = s.Rh + rng.uniform(2.5, 4);
  s.yf = rng.uniform(22, 28);
  s.hgt = rng.uniform(20, 26);
  s.t = rng.uniform(2, 3);
  s.out = rng.uniform(3, 6);
  s.n_ring = res.circle(72);
  s.n_boss = res.circle(40);
  s.n_hole = distinct(res.circle(52), s.n_boss);
  const double ta = rng.uniform(8, 10);                     // arm plates
  const double Ra = s.bx + s.t + rng.uniform(2, 3);         // their half width
  const double tfl = rng.uniform(5, 7), tp = rng.uniform(6, 8);  // bracket_0's flange, the plate
  const double rs = 4, Rw = 2.1 * rs, tw = rng.uniform(2.5, 3), hn = 1.6 * rs, hh = 1.3 * rs, af = 3.3 * rs;
  const double ear = 2 * Rw + rng.uniform(2, 4);            // the flange beyond the pocket's walls, each side
  const double rp = rng.uniform(3, 4), dp = ta - rng.uniform(2, 3), inset = rng.unit() < 0.5 ? 0 : rng.uniform(0.5, 1.5);
  const double S2 = rng.uniform(40, 55), S3 = rng.uniform(30, 40);  // J2 to J3, J3 to J4
  const double S1 = s.yb + s.t + Ra + rng.uniform(20, 30);  // J1 to J2 (beyond bracket_0's sweep at arm_1's level)
  const double rf = rng.uniform(3, 4);                      // the foot's half side
  std::array<double, 4> angle{};
  for (double& a : angle) a = rng.uniform(-60, 60) * kPi / 180;
  std::array<double, 9> ph{};
  for (double& p : ph) p = rng.uniform(0, 1);

  // Heights: the plate's top at z = 0, servo_1's horn face (J1) at z1.
  const double z1 = tfl + s.hgt + s.th, lift = ta + s.hgt + s.th;  // J1's height; J(k) to the next servo's horn
  // The base's reach from J1 (bracket_0's flange corners, the bolt stacks): the foot lies beyond it.
  const double fx = s.bx + s.t + ear, fy0 = -s.yb - s.t - 3, fy1 = s.yf + s.t + 3;
  const double reach = std::max(std::hypot(fx, fy0), std::hypot(fx, fy1));
  const double D1 = std::max(rng.uniform(50, 100), reach + rf * std::sqrt(2.0) + 3);
  if (D1 > 100) throw RuntimeFailure("synth: the arm's foot beyond 100 mm");
  const double L1 = std::max(D1, S1 + s.yf + s.t) + rf + 2;
  const double half_plate = D1 + rf * std::sqrt(2.0) + rng.uniform(8, 15);

  Mechanism m;
  const Vec2 o(0, 0);
  // The base: the plate with two bolt holes, bracket_0, servo_1, the bolt stacks.
  const std::array<Vec2, 2> bolt_at{Vec2(-(s.bx + s.t + ear / 2), (fy0 + fy1) / 2), Vec2(s.bx + s.t + ear / 2, (fy0 + fy1) / 2)};
  const int n_shaft = res.circle(40), n_ph = distinct(res.circle(52), n_shaft), n_fh = distinct(res.circle(36), n_shaft),
            n_nut = distinct(res.circle(48), n_shaft), n_wb = distinct(res.circle(44), n_shaft);
  std::vector<Polygon> plate_holes, flange_holes;
  std::array<double, 2> p_shaft{};
  for (std::size_t k = 0; k < 2; ++k) {
    p_shaft[k] = ph[k] * kTwoPi / n_shaft;
    plate_holes.push_back(shifted(circle(rs, n_ph, phase_against(rng, p_shaft[k], n_shaft, n_ph)), bolt_at[k]));
    flange_holes.push_back(shifted(circle(rs + rng.uniform(0.2, 0.4), n_fh, 0), bolt_at[k]));
  }
  m.parts.push_back({"plate", holed_plate(box(-half_plate, half_plate, -half_plate, half_plate, res, 8.0), plate_holes, -tp, 0, res)});
  {
    Builder b(res.step(2.5));
    const Polygon flange = box(-fx, fx, fy0, fy1, res, 2.5);
    const Loop f_lo = b.loop(flange, 0), f_hi = b.loop(flange, tfl);
    b.wall(f_lo, f_hi);
    std::vector<Loop> hl, hh2;
    hl.reserve(2);
    hh2.reserve(2);
    for (const Polygon& h : flange_holes) {
      hl.push_back(b.loop(h, 0));
      hh2.push_back(b.loop(h, tfl));
      b.wall(hh2.back(), hl.back());
    }
    const Loop walls = pocket_walls(b, s, o, tfl, res);
    b.face(f_hi, {&walls, &hh2[0], &hh2[1]}, true);
    b.face(f_lo, {&hl[0], &hl[1]}, false);
    m.parts.push_back({"bracket_0", b.take()});
  }
  const Pose J1 = frame(Pose{}, Vec3(0, 0, z1), 0);
  auto servo_part = [&](const std::string& name, const Pose& horn, double p1, double p2) {
    Mesh mesh = box_servo(s, p1 * kTwoPi / s.n_ring, p2 * kTwoPi / s.n_boss, res);
    move(mesh, horn);
    m.parts.push_back({name, std::move(mesh)});
  };
  servo_part("servo_1", J1, ph[2], ph[3]);
  for (std::size_t k = 0; k < 2; ++k) {
    const Vec2& c = bolt_at[k];
    const double ztop = tfl + tw;
    Builder b(res.step(3.0));
    const Polygon shaft = shifted(circle(rs, n_shaft, p_shaft[k]), c);
    const Loop s_lo = b.loop(shaft, -tp - hn - 2), s_hi = b.loop(shaft, ztop);
    const Loop h_lo = b.loop(hexagon(c, 3 * rs, 0.3 * static_cast<double>(k), res), ztop), h_hi = b.loop(h_lo.poly, ztop + hh);
    b.face(s_lo, {}, false);
    b.wall(s_lo, s_hi);
    b.face(h_lo, {&s_hi}, false);
    b.wall(h_lo, h_hi);
    b.face(h_hi, {}, true);
    m.parts.push_back({"bolt_" + std::to_string(k + 1), b.take()});
    m.parts.push_back({"washer_" + std::to_string(k + 1),
                       bored_plate(shifted(circle(Rw, res.circle(56), 0), c),
                                   shifted(circle(rs + 0.3, n_wb, phase_against(rng, p_shaft[k], n_shaft, n_wb)), c), tfl, ztop, res)});
    m.parts.push_back({"nut_" + std::to_string(k + 1),
                       bored_plate(hexagon(c, af, 0.2, res), shifted(circle(rs, n_nut, phase_against(rng, p_shaft[k], n_shaft, n_nut)), c),
                                   -tp - hn, -tp, res)});
  }

  // arm_1: the bore for servo_1's boss, servo_2's pocket on its top face, the foot under its far end.
  const Pose F1 = frame(J1, Vec3::Zero(), angle[0]);
  const Pose F2 = frame(F1, Vec3(0, S1, lift), angle[1]);
  const Pose F3 = frame(F2, Vec3(0, S2, ta), angle[2]);
  const Pose F4 = frame(F3, Vec3(0, S3, lift), angle[3]);
  auto hole = [&](double p) { return circle(s.rb, s.n_hole, p * kTwoPi / s.n_hole); };
  {
    Builder b(res.step(2.5));
    const Polygon outline = rounded_outline(Ra, L1, res.circle(64) / 2, res);
    const Loop p_lo = b.loop(outline, 0), p_hi = b.loop(outline, ta), h_lo = b.loop(hole(ph[4]), 0), h_hi = b.loop(h_lo.poly, ta);
    b.wall(p_lo, p_hi);
    b.wall(h_hi, h_lo);
    const Loop walls = pocket_walls(b, s, Vec2(0, S1), ta, res);
    b.face(p_hi, {&h_hi, &walls}, true);
    const Loop f_hi = b.loop(box(-rf, rf, D1 - rf, D1 + rf, res, 1.0), 0), f_lo = b.loop(f_hi.poly, -z1);
    b.wall(f_lo, f_hi);
    b.face(f_lo, {}, false);
    b.face(p_lo, {&h_lo, &f_hi}, false);
    Mesh mesh = b.take();
    move(mesh, F1);
    m.parts.push_back({"arm_1", std::move(mesh)});
  }
  servo_part("servo_2", frame(F1, Vec3(0, S1, lift), 0), ph[5], ph[6]);  // in arm_1's pocket
  // arm_2: the bore for servo_2's boss, the pin's blind bore at its far end; the pin.
  const int n_pin = res.circle(48), n_pb = distinct(res.circle(60), n_pin), n_lb = distinct(res.circle(56), n_pin);
  const double p_pin = ph[7] * kTwoPi / n_pin;
  {
    Builder b(res.step(2.5));
    const Polygon outline = rounded_outline(Ra, S2 + rp + 4, res.circle(64) / 2, res);
    const Loop p_lo = b.loop(outline, 0), p_hi = b.loop(outline, ta), h_lo = b.loop(hole(ph[8]), 0), h_hi = b.loop(h_lo.poly, ta);
    const Loop q_hi = b.loop(shifted(circle(rp - kPinPress, n_pb, phase_against(rng, p_pin, n_pin, n_pb)), Vec2(0, S2)), ta),
               q_lo = b.loop(q_hi.poly, ta - dp);
    b.wall(p_lo, p_hi);
    b.wall(h_hi, h_lo);
    b.wall(q_hi, q_lo);
    b.face(q_lo, {}, true);
    b.face(p_hi, {&h_hi, &q_hi}, true);
    b.face(p_lo, {&h_lo}, false);
    Mesh mesh = b.take();
    move(mesh, F2);
    m.parts.push_back({"arm_2", std::move(mesh)});
    Mesh pin = revolve({{0, -dp}, {rp, -dp}, {rp, ta - inset}, {0, ta - inset}}, n_pin, p_pin, res.step(3.0));
    move(pin, frame(F2, Vec3(0, S2, ta), 0));  // arm_2's, in its frame
    m.parts.push_back({"pin", std::move(pin)});
  }
  // arm_3: on the pin, servo_3's pocket on its top face.
  {
    Builder b(res.step(2.5));
    const Polygon outline = rounded_outline(Ra, S3 + s.yf + s.t + 2, res.circle(64) / 2, res);
    const Loop p_lo = b.loop(outline, 0), p_hi = b.loop(outline, ta);
    // The bore's phase against the pin's, in arm_3's frame (turned by its joint's angle from arm_2's).
    const Loop h_lo = b.loop(circle(rp, n_lb, phase_against(rng, p_pin, n_pin, n_lb) - angle[2]), 0), h_hi = b.loop(h_lo.poly, ta);
    b.wall(p_lo, p_hi);
    b.wall(h_hi, h_lo);
    const Loop walls = pocket_walls(b, s, Vec2(0, S3), ta, res);
    b.face(p_hi, {&h_hi, &walls}, true);
    b.face(p_lo, {&h_lo}, false);
    Mesh mesh = b.take();
    move(mesh, F3);
    m.parts.push_back({"arm_3", std::move(mesh)});
  }
  servo_part("servo_3", frame(F3, Vec3(0, S3, lift), 0), ph[0], ph[1]);  // in arm_3's pocket
  {
    Mesh mesh = bored_plate(rounded_outline(Ra, rng.uniform(30, 45), res.circle(64) / 2, res), hole(ph[3]), 0, ta, res);
    move(mesh, F4);
    m.parts.push_back({"arm_4", std::move(mesh)});
  }

  std::vector<std::string> base;
  for (const LocalPart& p : m.parts)
    if (p.name.rfind("arm_", 0) != 0 && p.name != "servo_2" && p.name != "servo_3" && p.name != "pin") base.push_back(p.name);
  m.links = {{"base", base}, {"arm_1", {"arm_1", "servo_2"}}, {"arm_2", {"arm_2", "pin"}}, {"arm_3", {"arm_3", "servo_3"}}, {"arm_4", {"arm_4"}}};
  m.root = "base";
  const double horn_area = kPi * (s.Rh * s.Rh - s.rb * s.rb) + kTwoPi * s.rb * s.hb;
  const std::array<Pose, 4> F{F1, F2, F3, F4};
  const std::array<std::array<std::string, 4>, 4> jl{{{"base", "arm_1", "servo_1", "arm_1"},
                                                      {"arm_1", "arm_2", "servo_2", "arm_2"},
                                                      {"arm_2", "arm_3", "pin", "arm_3"},
                                                      {"arm_3", "arm_4", "servo_3", "arm_4"}}};
  for (std::size_t k = 0; k < 4; ++k) {
    const bool pin = k == 2;
    ModelJoint j = joint(jl[k][0], jl[k][1], JointType::Revolute, pin ? rp : s.Rh, "mixed",
                         pin ? kTwoPi * rp * (ta - inset) : horn_area);
    j.contact_parts = {jl[k][2], jl[k][3]};
    j.point = F[k].t;
    j.direction = F[k].R * Vec3::UnitZ();
    set_limits(j, std::nullopt, std::nullopt, false, "", "");
    m.joints.push_back(j);
  }
  m.stops.push_back({{"plate", "arm_1"}, "arm_1 rests on plate at its foot, which is not its joint partner"});
  return m;
}

Mechanism play(Rng& rng, const Res& res) {
  const double l = rng.uniform(12, 18), w = rng.uniform(7, 10), hc = rng.uniform(10, 16);  // the case's half length, half width, height
  const double rb = rng.uniform(4, std::min(6.0, w - 1.5)), hb = rng.uniform(1, 2);        // its boss
  const double c1 = rng.uniform(0.1, 0.3), c2 = rng.uniform(0.1, 0.3);                     // clearance to each wall
  const double tw = rng.uniform(3, 5), hw = hb + hc * rng.uniform(0.5, 0.9);               // walls: thickness, height
  const double tp = rng.uniform(3, 5), wp = l + rng.uniform(4, 8);                         // plate: thickness, half side
  const double a = 0;  // the case square to its walls (the pose turns the whole)
  const int n_boss = res.circle(48);

  // The bracket: a plate and two walls along the case's long sides, at w + c1 and w + c2 from its axis.
  Builder bb(res.step(2.5));
  const Polygon plate = box(-wp, wp, -wp, wp, res, 2.5);
  const Loop p_lo = bb.loop(plate, -tp), p_hi = bb.loop(plate, 0);
  const Loop w1_lo = bb.loop(turned(box(-l - 2, l + 2, w + c1, w + c1 + tw, res, 1.5), a), 0), w1_hi = bb.loop(w1_lo.poly, hw);
  const Loop w2_lo = bb.loop(turned(box(-l - 2, l + 2, -w - c2 - tw, -w - c2, res, 1.5), a), 0), w2_hi = bb.loop(w2_lo.poly, hw);
  bb.wall(p_lo, p_hi);
  bb.face(p_lo, {}, false);
  bb.face(p_hi, {&w1_lo, &w2_lo}, true);
  for (const auto* k : {&w1_lo, &w2_lo}) {
    const Loop& hi = k == &w1_lo ? w1_hi : w2_hi;
    bb.wall(*k, hi);
    bb.face(hi, {}, true);
  }

  // The case: a box on a round boss, the boss standing on the plate (a flat ring: read as a bearing).
  Builder cb(res.step(2.5));
  const Loop b_lo = cb.loop(circle(rb, n_boss, rng.uniform(0, kTwoPi)), 0), b_hi = cb.loop(b_lo.poly, hb);
  const Polygon body = turned(box(-l, l, -w, w, res, 1.5), a);
  const Loop c_lo = cb.loop(body, hb), c_hi = cb.loop(body, hb + hc);
  cb.face(b_lo, {}, false);
  cb.wall(b_lo, b_hi);
  cb.face(c_lo, {&b_hi}, false);
  cb.wall(c_lo, c_hi);
  cb.face(c_hi, {}, true);

  Mechanism m;
  m.parts.push_back({"bracket", bb.take()});
  m.parts.push_back({"case", cb.take()});
  m.links = {{"bracket", {"bracket", "case"}}};
  m.root = "bracket";
  return m;
}

Mechanism enclosed(Rng& rng, const Res& res) {
  const double lx = rng.uniform(4, 8), ly = rng.uniform(3, 6), lz = rng.uniform(2, 4);  // the block's half sides
  const double g = rng.uniform(0.1, 0.3);                                               // its clearance all round
  const double t = rng.uniform(2, 3);                                                   // the housing's walls
  const double lip = rng.uniform(1, std::min(lx, ly) - 0.5);                            // the lip's overhang
  const double a = 0;
  // The cavity: the block grown by the clearance; the housing: the cavity grown by the walls; the lip over
  // the cavity leaves an opening smaller than the block.
  const double cx = lx + g, cy = ly + g, z0 = -lz - g, z1 = lz + g;
  Builder hb(res.step(1.0));
  const Polygon outer = turned(box(-cx - t, cx + t, -cy - t, cy + t, res, 0.8), a);
  const Polygon cavity = turned(box(-cx, cx, -cy, cy, res, 0.8), a);
  const Polygon opening = turned(box(-cx + lip, cx - lip, -cy + lip, cy - lip, res, 0.8), a);
  const Loop o_lo = hb.loop(outer, z0 - t), o_hi = hb.loop(outer, z1 + t);
  const Loop cav_lo = hb.loop(cavity, z0), cav_hi = hb.loop(cavity, z1);
  const Loop op_lo = hb.loop(opening, z1), op_hi = hb.loop(opening, z1 + t);
  hb.wall(o_lo, o_hi);
  hb.face(o_lo, {}, false);
  hb.face(o_hi, {&op_hi}, true);
  hb.face(cav_lo, {}, true);      // the cavity's floor, facing up into it
  hb.wall(cav_hi, cav_lo);        // its walls, facing in
  hb.face(cav_hi, {&op_lo}, false);  // the lip's underside
  hb.wall(op_hi, op_lo);          // the opening's walls

  Builder kb(res.step(1.0));
  const Polygon block = turned(box(-lx, lx, -ly, ly, res, 0.8), a);
  const Loop k_lo = kb.loop(block, -lz), k_hi = kb.loop(block, lz);
  kb.wall(k_lo, k_hi);
  kb.face(k_lo, {}, false);
  kb.face(k_hi, {}, true);

  Mechanism m;
  m.parts.push_back({"housing", hb.take()});
  m.parts.push_back({"block", kb.take()});
  m.links = {{"housing", {"housing", "block"}}};
  m.isolated = {"housing", "block"};
  m.root = "housing";
  return m;
}

}  // namespace kx::synth::detail
