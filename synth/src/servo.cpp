// The flat-ring kinds: servo joints as CAD exporters give them, stops, rests, press fits, the chain, and
// the lever between stop blocks (see kinds.h).
#include "kinds.h"

namespace kx::synth::detail {

// ---- servo-driven joints -------------------------------------------------------------------------
//
// The joints of servo-driven arms as CAD exporters give them. The servo's output horn is a flat ring (four
// blind screw holes and a slot in it) with a short boss at its centre; the idler side carries a second,
// smaller flat ring with a boss. A U bracket (the yoke) wraps the servo: the inner faces of its two cheeks
// lie flat on the two rings, and each boss sits in a non-round hole of its cheek that touches it over only
// part of its arc (a hexagon beyond the boss elsewhere). Frame of one joint: z is the axis, the origin the
// centre of the horn ring's face (z = 0), the idler ring's face at z = -D. The body lies between the two
// rings, its rounded end about the axis and its length along +y; the yoke's web lies beyond the rounded end,
// on the -y side, and its cheeks reach over the body along +y. The servo is the parent (the larger), the
// yoke the child; the joint's radius is the horn ring's.

struct Servo {
  double Rh, th, rb, hb;            // horn ring radius and thickness; boss radius and height (< 2 mm)
  double rp, rsh, rsc, psi;         // screw pitch radius; horn and cheek hole radii; angle of the first hole
  double slot_w, slot_r1, slot_r2;  // slot half width and the radii of its end centres (at psi + 45 deg)
  double hole_depth;                // of the blind holes and the slot in the horn
  double D;                         // horn ring face to idler ring face
  double Ri, ti, rbi, hbi;          // idler ring radius and thickness; idler boss radius and height
  double rho, L;                    // body half width (= radius of its rounded end); axis to the far end
  double gap, span_h, dir_h, span_i, dir_i;  // non-round holes: hexagon beyond the boss, touching arc
  double rho_w, tw, lip, cw2, yc, tc;  // yoke: web inner face, web thickness, cheek beyond the web, cheek
                                       // half width, cheek reach along +y, cheek thickness
  double inset;                     // chain links: the web's ends (at the cheeks) inset from its middle
  int n_horn, n_boss, n_idler, n_iboss, n_screw_h, n_screw_c, n_slot, n_arc_h, n_arc_i, n_half;
  double ph_horn, ph_boss, ph_idler, ph_iboss;
};

/// A phase for an n-gon that keeps its vertices away from the given angles: the best of 16 shifts of a
/// random phase (the smallest angle difference at least a quarter of the n-gon's step in practice).
double phase_away(Rng& rng, int n, const std::vector<double>& angles) {
  const double step = kTwoPi / n, base = rng.uniform(0, step);
  double best = base, best_gap = -1;
  for (int k = 0; k < 16; ++k) {
    const double p = base + step * k / 16;
    double gap = 1e300;
    for (const double a : angles) {
      const double d = std::remainder(a - p, step);
      gap = std::min(gap, std::abs(d));
    }
    if (gap > best_gap) {
      best_gap = gap;
      best = p;
    }
  }
  return best;
}

/// Vertex angles of an arc of n segments from a0 over `span`.
std::vector<double> arc_angles(double a0, double span, int n) {
  std::vector<double> a;
  for (int j = 0; j <= n; ++j) a.push_back(a0 + span * j / n);
  return a;
}

/// With `coarse`: the bosses at coarse.boss and the arcs of their holes at coarse.bore chordal error.
Servo draw_servo(Rng& rng, const Res& res, const Chordal& coarse = {}) {
  Servo s{};
  s.Rh = rng.uniform(6, 10);
  s.th = rng.uniform(2, 3);
  s.rb = 0.28 * s.Rh;
  s.hb = rng.uniform(1.0, 1.8);
  s.gap = rng.uniform(0.35, 0.6);
  s.rsc = 0.1 * s.Rh + rng.uniform(0.1, 0.2);
  s.rsh = s.rsc - rng.uniform(0.15, 0.25);
  const double hex = (s.rb + s.gap) / std::cos(kPi / 6);  // the horn-side hole's farthest point
  const double lo = hex + 0.5 + s.rsc, hi = s.Rh - 0.6 - s.rsc;
  s.rp = lo + rng.uniform(0.3, 0.7) * (hi - lo);
  s.psi = rng.uniform(0, kPi / 2);
  s.slot_w = rng.uniform(0.35, 0.5);
  s.slot_r1 = s.rb + 0.4 + s.slot_w;
  s.slot_r2 = s.Rh - 0.6 - s.slot_w;
  s.hole_depth = 0.7 * s.th;
  s.D = rng.uniform(30, 40);
  s.Ri = rng.uniform(4, 6);
  s.ti = rng.uniform(1, 2);
  s.rbi = 0.3 * s.Ri;
  s.hbi = rng.uniform(0.8, 1.5);
  s.rho = rng.uniform(16.5, 17.5);
  s.span_h = rng.uniform(60, 110) * kPi / 180;
  s.dir_h = rng.uniform(0, kTwoPi);
  s.span_i = rng.uniform(60, 110) * kPi / 180;
  s.dir_i = rng.uniform(0, kTwoPi);
  s.rho_w = s.rho + rng.uniform(0.8, 1.2);
  s.tw = rng.uniform(2.5, 3.5);
  s.lip = rng.uniform(1.2, 1.6);
  s.cw2 = s.Rh + rng.uniform(2, 2.5);
  s.yc = s.Rh + rng.uniform(3, 4.5);
  s.tc = rng.uniform(2.5, 3.5);
  s.inset = rng.uniform(0.5, 0.8);
  // Long enough for a foot or a pin beyond the cheeks' sweep, and for the housing of a chain's base.
  s.L = std::max(rng.uniform(30, 36), std::hypot(s.yc, s.cw2) + 9.5);
  s.n_horn = res.circle(72);
  s.n_boss = res.circle(40);
  s.n_idler = res.circle(56);
  s.n_iboss = res.circle(32);
  s.n_screw_h = res.circle(16);
  s.n_screw_c = distinct(res.circle(20), s.n_screw_h);
  s.n_slot = std::max(4, res.circle(16) / 2);
  s.n_arc_h = std::max(4, static_cast<int>(std::lround(res.circle(56) * s.span_h / kTwoPi)));
  s.n_arc_i = std::max(4, static_cast<int>(std::lround(res.circle(44) * s.span_i / kTwoPi)));
  s.n_half = std::max(6, res.circle(96) / 2);
  if (coarse.boss > 0) {
    s.n_boss = segments_for(s.rb, coarse.boss);
    s.n_iboss = segments_for(s.rbi, coarse.boss);
  }
  if (coarse.bore > 0) {  // an arc of n segments over `span` deviates by r (1 - cos(span / 2n))
    s.n_arc_h = std::max(2, static_cast<int>(std::ceil(s.span_h / (2 * std::acos(1 - coarse.bore / s.rb)) - 1e-9)));
    s.n_arc_i = std::max(2, static_cast<int>(std::ceil(s.span_i / (2 * std::acos(1 - coarse.bore / s.rbi)) - 1e-9)));
  }
  s.ph_horn = rng.uniform(0, kTwoPi / s.n_horn);
  s.ph_idler = rng.uniform(0, kTwoPi / s.n_idler);
  s.ph_boss = phase_away(rng, s.n_boss, arc_angles(s.dir_h - s.span_h / 2, s.span_h, s.n_arc_h));
  s.ph_iboss = phase_away(rng, s.n_iboss, arc_angles(s.dir_i - s.span_i / 2, s.span_i, s.n_arc_i));
  return s;
}

Polygon shifted(Polygon p, const Vec2& d) {
  for (Vec2& x : p) x += d;
  return p;
}

Polygon turned(Polygon p, double angle) {
  const Eigen::Rotation2Dd r(angle);
  for (Vec2& x : p) x = r * x;
  return p;
}

/// Appends a and the k - 1 points evenly between a and b (not b).
void segment(Polygon& p, const Vec2& a, const Vec2& b, int k) {
  p.push_back(a);
  for (int i = 1; i < k; ++i) p.push_back(a + (b - a) * (static_cast<double>(i) / k));
}

/// Closed polygon through the corners (counter-clockwise), each side cut into segments of about
/// `spacing` mm at resolution 1.
Polygon polyline(const std::vector<Vec2>& corners, const Res& res, double spacing) {
  Polygon p;
  for (std::size_t k = 0; k < corners.size(); ++k) {
    const Vec2& a = corners[k];
    const Vec2& b = corners[(k + 1) % corners.size()];
    segment(p, a, b, res.edge((b - a).norm(), spacing));
  }
  return p;
}

/// Rectangle [x0, x1] x [y0, y1], corners exact.
Polygon box(double x0, double x1, double y0, double y1, const Res& res, double spacing) {
  return polyline({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, res, spacing);
}

/// Outline about an axis at the origin: the half disc of radius rho on the -y side and the rectangle
/// |x| <= rho, 0 <= y <= len; with tab_w > 0 the far end carries the tab |x| <= tab_w up to len + tab_len.
Polygon rounded_outline(double rho, double len, int n_half, const Res& res, double tab_w, double tab_len) {
  std::vector<Vec2> c{{rho, 0}, {rho, len}};
  if (tab_w > 0) {
    for (const Vec2& t : {Vec2(tab_w, len), Vec2(tab_w, len + tab_len), Vec2(-tab_w, len + tab_len), Vec2(-tab_w, len)})
      c.push_back(t);
  }
  c.emplace_back(-rho, len);
  Polygon p;
  for (std::size_t k = 0; k + 1 < c.size(); ++k) segment(p, c[k], c[k + 1], res.edge((c[k + 1] - c[k]).norm(), 2.5));
  segment(p, c.back(), Vec2(-rho, 0), res.edge(len, 2.5));
  p.emplace_back(-rho, 0);
  for (int j = 1; j < n_half; ++j) {
    const double a = kPi + kPi * j / n_half;
    p.emplace_back(rho * std::cos(a), rho * std::sin(a));
  }
  return p;
}

/// Hole for a boss of radius r: an arc of radius r over `span` about the direction `dir` (where the boss
/// touches it), elsewhere a hexagon of inscribed radius r + gap with corners at dir + k 60 deg, joined to
/// the arc's ends by radial steps. span < 110 deg keeps the steps 5 deg or more from the nearest corners.
Polygon boss_hole(double r, double gap, double span, double dir, int n_arc, const Res& res) {
  Polygon p;
  for (const double a : arc_angles(dir - span / 2, span, n_arc)) p.emplace_back(r * std::cos(a), r * std::sin(a));
  p.pop_back();
  auto hex_at = [&](double a) -> Vec2 {  // the hexagon's boundary at angle a; its sides' normals at dir + 30 + k 60
    const double rel = std::remainder(a - dir - kPi / 6, kPi / 3);
    return Vec2(std::cos(a), std::sin(a)) * ((r + gap) / std::cos(rel));
  };
  const double a1 = dir + span / 2;
  std::vector<Vec2> c{Vec2(r * std::cos(a1), r * std::sin(a1)), hex_at(a1)};
  for (int k = 1; k <= 5; ++k) {
    const double a = dir + k * kPi / 3;
    c.push_back(Vec2(std::cos(a), std::sin(a)) * ((r + gap) / std::cos(kPi / 6)));
  }
  c.push_back(hex_at(dir - span / 2 + kTwoPi));
  for (std::size_t k = 0; k + 1 < c.size(); ++k) segment(p, c[k], c[k + 1], res.edge((c[k + 1] - c[k]).norm(), 0.8));
  p.push_back(c.back());
  return p;
}

/// Stadium of half width w whose end centres lie at radii r1 < r2 along the direction `dir`.
Polygon slot(double r1, double r2, double w, double dir, int n_end) {
  const Vec2 e(std::cos(dir), std::sin(dir));
  Polygon p;
  for (int j = 0; j <= n_end; ++j) {
    const double a = dir - kPi / 2 + kPi * j / n_end;
    p.push_back(r2 * e + w * Vec2(std::cos(a), std::sin(a)));
  }
  for (int j = 0; j <= n_end; ++j) {
    const double a = dir + kPi / 2 + kPi * j / n_end;
    p.push_back(r1 * e + w * Vec2(std::cos(a), std::sin(a)));
  }
  return p;
}

Vec2 screw_centre(const Servo& s, int k) {
  const double a = s.psi + k * kPi / 2;
  return s.rp * Vec2(std::cos(a), std::sin(a));
}

using Loop = Builder::Loop;

/// Adds a servo whose axis passes through q: the horn (ring, boss, blind screw holes and slot) on top, the
/// idler ring and boss below, the body of outline `outline` (absolute) between. `top` and `bottom`: loops of
/// other features standing on the body's top face (z = -th) or hanging from its bottom face (z = -D + ti).
void servo_body(Builder& b, const Servo& s, const Vec2& q, const Polygon& outline,
                const std::vector<const Loop*>& top, const std::vector<const Loop*>& bottom) {
  const Loop body_lo = b.loop(outline, -s.D + s.ti), body_hi = b.loop(outline, -s.th);
  b.wall(body_lo, body_hi);
  const Polygon horn = shifted(circle(s.Rh, s.n_horn, s.ph_horn), q);
  const Loop horn_lo = b.loop(horn, -s.th), horn_hi = b.loop(horn, 0);
  b.wall(horn_lo, horn_hi);
  std::vector<const Loop*> holes{&horn_lo};
  holes.insert(holes.end(), top.begin(), top.end());
  b.face(body_hi, holes, true);

  const Polygon boss = shifted(circle(s.rb, s.n_boss, s.ph_boss), q);
  const Loop boss_lo = b.loop(boss, 0), boss_hi = b.loop(boss, s.hb);
  b.wall(boss_lo, boss_hi);
  b.face(boss_hi, {}, true);
  std::vector<Polygon> pits;
  for (int k = 0; k < 4; ++k) pits.push_back(shifted(circle(s.rsh, s.n_screw_h, s.psi), q + screw_centre(s, k)));
  pits.push_back(shifted(slot(s.slot_r1, s.slot_r2, s.slot_w, s.psi + kPi / 4, s.n_slot), q));
  std::vector<Loop> pit_top;
  pit_top.reserve(pits.size());
  std::vector<const Loop*> ring_holes{&boss_lo};
  for (const Polygon& pit : pits) {
    pit_top.push_back(b.loop(pit, 0));
    const Loop floor = b.loop(pit, -s.hole_depth);
    b.wall(pit_top.back(), floor);
    b.face(floor, {}, true);
  }
  for (const Loop& l : pit_top) ring_holes.push_back(&l);
  b.face(horn_hi, ring_holes, true);

  const Polygon idler = shifted(circle(s.Ri, s.n_idler, s.ph_idler), q);
  const Loop idler_lo = b.loop(idler, -s.D), idler_hi = b.loop(idler, -s.D + s.ti);
  b.wall(idler_lo, idler_hi);
  holes = {&idler_hi};
  holes.insert(holes.end(), bottom.begin(), bottom.end());
  b.face(body_lo, holes, false);
  const Polygon iboss = shifted(circle(s.rbi, s.n_iboss, s.ph_iboss), q);
  const Loop iboss_hi = b.loop(iboss, -s.D), iboss_lo = b.loop(iboss, -s.D - s.hbi);
  b.wall(iboss_lo, iboss_hi);
  b.face(iboss_lo, {}, false);
  b.face(idler_lo, {&iboss_hi}, false);
}

/// The cheek outline (both cheeks) and the horn-side and idler-side holes of a yoke.
Polygon cheek_outline(const Servo& s, const Res& res) { return box(-s.cw2, s.cw2, -(s.rho_w + s.tw + s.lip), s.yc, res, 2.0); }
Polygon horn_hole(const Servo& s, const Res& res) { return boss_hole(s.rb, s.gap, s.span_h, s.dir_h, s.n_arc_h, res); }
Polygon idler_hole(const Servo& s, const Res& res) { return boss_hole(s.rbi, s.gap, s.span_i, s.dir_i, s.n_arc_i, res); }

/// Loops where a chain link's yoke meets its servo body: the web's ends at the body's bottom and top faces.
struct Necks {
  Loop bottom, top;
};

/// Adds a yoke about the axis at the origin: the top cheek over the horn ring (z in [0, tc]) with the
/// boss hole and four screw clearance holes, the bottom cheek under the idler ring (z in [-D - tc, -D])
/// with its boss hole, and the web between them beyond the servo's rounded end. Alone, the web is one
/// block from cheek to cheek. In a chain link (`necks`) the web's middle is the far end of the link's own
/// servo body (the tab of its outline) and its two ends, inset, join it to the cheeks: their loops at the
/// body's faces are returned.
std::optional<Necks> yoke(Builder& b, const Servo& s, const Res& res, bool necks) {
  const Polygon cheek = cheek_outline(s, res);
  const double wx = s.cw2 - s.lip;
  const Polygon web = necks ? box(-(wx - s.inset), wx - s.inset, -(s.rho_w + s.tw + s.inset), -(s.rho_w + s.inset), res, 2.0)
                            : box(-wx, wx, -(s.rho_w + s.tw), -s.rho_w, res, 2.0);
  std::optional<Necks> out;
  std::optional<Loop> web_lo, web_hi;
  if (necks) {
    const Loop a = b.loop(web, -s.D), a1 = b.loop(web, -s.D + s.ti);
    b.wall(a, a1);
    const Loop c0 = b.loop(web, -s.th), c = b.loop(web, 0);
    b.wall(c0, c);
    web_lo = a;
    web_hi = c;
    out = Necks{a1, c0};
  } else {
    web_lo = b.loop(web, -s.D);
    web_hi = b.loop(web, 0);
    b.wall(*web_lo, *web_hi);
  }
  // Top cheek.
  const Loop top_lo = b.loop(cheek, 0), top_hi = b.loop(cheek, s.tc);
  b.wall(top_lo, top_hi);
  std::vector<Polygon> holes{horn_hole(s, res)};
  for (int k = 0; k < 4; ++k) holes.push_back(shifted(circle(s.rsc, s.n_screw_c, s.psi + 0.5), screw_centre(s, k)));
  std::vector<Loop> hl, hh;
  hl.reserve(holes.size());
  hh.reserve(holes.size());
  for (const Polygon& h : holes) {
    hl.push_back(b.loop(h, 0));
    hh.push_back(b.loop(h, s.tc));
    b.wall(hh.back(), hl.back());
  }
  std::vector<const Loop*> down{&*web_hi}, up;
  for (std::size_t k = 0; k < holes.size(); ++k) {
    down.push_back(&hl[k]);
    up.push_back(&hh[k]);
  }
  b.face(top_lo, down, false);
  b.face(top_hi, up, true);
  // Bottom cheek.
  const Loop bot_lo = b.loop(cheek, -s.D - s.tc), bot_hi = b.loop(cheek, -s.D);
  b.wall(bot_lo, bot_hi);
  const Polygon ih = idler_hole(s, res);
  const Loop ih_lo = b.loop(ih, -s.D - s.tc), ih_hi = b.loop(ih, -s.D);
  b.wall(ih_hi, ih_lo);
  b.face(bot_lo, {&ih_lo}, false);
  b.face(bot_hi, {&ih_hi, &*web_lo}, true);
  return out;
}

/// Nominal area of a servo joint's contact on the yoke: the two rings less the holes over them, and the
/// arcs of the bosses' walls that the holes touch.
double servo_contact_area(const Servo& s, const Res& res) {
  const double slot_area = 2 * s.slot_w * (s.slot_r2 - s.slot_r1) + kPi * s.slot_w * s.slot_w;
  const double top = kPi * s.Rh * s.Rh - signed_area(horn_hole(s, res)) - 4 * kPi * s.rsc * s.rsc - slot_area;
  const double bottom = kPi * s.Ri * s.Ri - signed_area(idler_hole(s, res));
  return top + bottom + s.rb * s.span_h * s.hb + s.rbi * s.span_i * s.hbi;
}

/// Footprint of a stop block on a servo's body top face, against the edge x = cw2 of the top cheek of a
/// yoke turned by `angle` about the servo's axis at q: the rectangle [cw2, cw2 + w] x [y0, y1] in the
/// yoke's frame. Throws unless it lies 0.5 mm or more inside the body's (convex) outline.
Polygon stop_footprint(const Servo& s, const Res& res, double w, double y0, double y1, double angle, const Vec2& q) {
  const Polygon p = turned(box(s.cw2, s.cw2 + w, y0, y1, res, 1.0), angle);
  for (const Vec2& v : p)
    if ((v.y() >= 0 ? std::abs(v.x()) : v.norm()) > s.rho - 0.5 || v.y() > s.L - 0.5)
      throw RuntimeFailure("synth: stop block off the servo's top face");
  return shifted(p, q);
}

/// A stop block: its footprint extruded from the body's top face (z = -th) to z_top (within the
/// cheek's thickness); returns the bottom loop, a hole of the body's top face.
Loop stop_block(Builder& b, const Servo& s, const Polygon& footprint, double z_top) {
  const Loop lo = b.loop(footprint, -s.th), hi = b.loop(footprint, z_top);
  b.wall(lo, hi);
  b.face(hi, {}, true);
  return lo;
}

ModelJoint servo_joint(const std::string& parent, const std::string& child, const Servo& s, const Res& res) {
  return joint(parent, child, JointType::Revolute, s.Rh, "mixed", servo_contact_area(s, res));
}

/// Servo in its yoke (`servo`); with `stop`, a block on the servo's top face against the edge of the yoke's
/// top cheek: the yoke at its stop, turning it the negative way about the axis blocked (`stop`).
Mechanism servo_pair(Rng& rng, const Res& res, bool stop, const Chordal& coarse) {
  const Servo s = draw_servo(rng, res, coarse);
  Builder sb(res.step(2.5));
  std::vector<Loop> blocks;
  if (stop) {
    const double w = rng.uniform(1.2, 1.8), y0 = s.yc * rng.uniform(0.15, 0.25), y1 = s.yc * rng.uniform(0.4, 0.5);
    const double z_top = s.tc * rng.uniform(0.5, 0.8);
    blocks.push_back(stop_block(sb, s, stop_footprint(s, res, w, y0, y1, 0, Vec2::Zero()), z_top));
  }
  std::vector<const Loop*> top;
  for (const Loop& l : blocks) top.push_back(&l);
  servo_body(sb, s, Vec2::Zero(), rounded_outline(s.rho, s.L, s.n_half, res), top, {});
  Builder yb(res.step(2.5));
  yoke(yb, s, res, false);
  Mechanism m;
  m.parts.push_back({"servo", sb.take()});
  m.parts.push_back({"yoke", yb.take()});
  m.links = own_links(m.parts);
  m.root = "servo";
  m.joints.push_back(servo_joint("servo", "yoke", s, res));
  if (stop)
    m.stops.push_back({{"servo", "yoke"}, "yoke at its stop on servo: turning it the negative way about the joint axis is blocked, the other way free"});
  return m;
}

/// Servo in its yoke, and a lever turning on a shouldered pin that stands on the servo's top face beyond the
/// yoke: the lever lies with its bottom face on the yoke's top cheek, a part that is not its joint partner.
/// A plate between heights z0 and z1 of the given outline with a through bore (a lever on its pin).
Mesh bored_plate(const Polygon& outline, const Polygon& bore, double z0, double z1, const Res& res) {
  Builder b(res.step(2.5));
  const Loop o_lo = b.loop(outline, z0), o_hi = b.loop(outline, z1), b_lo = b.loop(bore, z0), b_hi = b.loop(bore, z1);
  b.wall(o_lo, o_hi);
  b.wall(b_hi, b_lo);
  b.face(o_hi, {&b_hi}, true);
  b.face(o_lo, {&b_lo}, false);
  return b.take();
}

/// Truth: two revolute joints from the servo, the lever-yoke contact a stop.
Mechanism rest(Rng& rng, const Res& res) {
  const Servo s = draw_servo(rng, res);
  const double Rc = rng.uniform(2.5, 3.2), rpin = rng.uniform(1.5, 1.9), head = rng.uniform(1.5, 2.0);
  const double tl = rng.uniform(4, 5);
  const double yp = s.yc + 0.8 + Rc + rng.uniform(0, 0.5);  // pin axis; the column clears the cheek's edge
  const double Rl = rng.uniform(5, 6), overlap = rng.uniform(2, 2.5), tail = rng.uniform(4, 7);
  const double tip = s.yc - overlap;  // the lever's end over the cheek
  if (yp + Rc > s.L - 1) throw RuntimeFailure("synth: pin off the servo's top face");
  const int n_col = res.circle(40), n_pin = res.circle(48), n_bore = distinct(res.circle(60), n_pin);
  const auto [p_pin, p_bore] = phases(rng, n_pin, n_bore);
  const Vec2 c(0, yp);
  const double z1 = s.tc, z2 = s.tc + tl;  // lever bottom (on the cheek) and top

  Builder sb(res.step(2.5));
  const Polygon col = shifted(circle(Rc, n_col, 0), c), pin = shifted(circle(rpin, n_pin, p_pin), c);
  const Loop col_lo = sb.loop(col, -s.th), col_hi = sb.loop(col, z1);
  sb.wall(col_lo, col_hi);
  const Loop pin_lo = sb.loop(pin, z1), pin_hi = sb.loop(pin, z2);
  sb.face(col_hi, {&pin_lo}, true);
  sb.wall(pin_lo, pin_hi);
  const Loop head_lo = sb.loop(col, z2), head_hi = sb.loop(col, z2 + head);
  sb.face(head_lo, {&pin_hi}, false);
  sb.wall(head_lo, head_hi);
  sb.face(head_hi, {}, true);
  servo_body(sb, s, Vec2::Zero(), rounded_outline(s.rho, s.L, s.n_half, res), {&col_lo}, {});

  Builder yb(res.step(2.5));
  yoke(yb, s, res, false);

  const Polygon outline = shifted(turned(rounded_outline(Rl, yp + tail - tip, res.circle(48) / 2, res), kPi), Vec2(0, yp + tail));
  Mesh lever_mesh = bored_plate(outline, shifted(circle(rpin, n_bore, p_bore), c), z1, z2, res);

  Mechanism m;
  m.parts.push_back({"servo", sb.take()});
  m.parts.push_back({"yoke", yb.take()});
  m.parts.push_back({"lever", std::move(lever_mesh)});
  m.links = own_links(m.parts);
  m.root = "servo";
  m.joints.push_back(servo_joint("servo", "yoke", s, res));
  ModelJoint lever = joint("servo", "lever", JointType::Revolute, rpin, "cylinder", kTwoPi * rpin * tl + 2 * kPi * (Rc * Rc - rpin * rpin));
  lever.point = Vec3(0, yp, (z1 + z2) / 2);
  m.joints.push_back(lever);
  m.stops.push_back({{"yoke", "lever"}, "lever rests on yoke, which is not its joint partner"});
  return m;
}

/// A box pressed into the rectangular pocket of a housing: 0.3 mm larger than the pocket on every side,
/// seated on the pocket's floor, standing out above. Truth: one link.
constexpr double kPressFit = 0.3;

Mechanism press(Rng& rng, const Res& res) {
  const double pw = rng.uniform(20, 28), pl = rng.uniform(30, 40), pd = rng.uniform(8, 14);
  const double wx = rng.uniform(5, 7), wy = rng.uniform(5, 7), floor = rng.uniform(4, 6), above = rng.uniform(10, 20);
  Builder hb(res.step(2.5));
  const Polygon outer = box(-(pw / 2 + wx), pw / 2 + wx, -(pl / 2 + wy), pl / 2 + wy, res, 2.5);
  const Polygon pocket = box(-pw / 2, pw / 2, -pl / 2, pl / 2, res, 1.5);
  const Loop o_lo = hb.loop(outer, -(pd + floor)), o_hi = hb.loop(outer, 0), p_hi = hb.loop(pocket, 0),
             p_lo = hb.loop(pocket, -pd);
  hb.wall(o_lo, o_hi);
  hb.wall(p_hi, p_lo);
  hb.face(o_hi, {&p_hi}, true);
  hb.face(p_lo, {}, true);
  hb.face(o_lo, {}, false);
  Builder bb(res.step(2.5));
  const double f = kPressFit;
  const Polygon body = box(-(pw / 2 + f), pw / 2 + f, -(pl / 2 + f), pl / 2 + f, res, 2.0);
  const Loop b_lo = bb.loop(body, -pd), b_hi = bb.loop(body, above);
  bb.wall(b_lo, b_hi);
  bb.face(b_hi, {}, true);
  bb.face(b_lo, {}, false);
  Mechanism m;
  m.parts.push_back({"housing", hb.take()});
  m.parts.push_back({"body", bb.take()});
  m.links = {{"housing", {"housing", "body"}}};
  m.root = "housing";
  return m;
}


/// Four servo joints in series, all axes parallel (z), each joint turned by a random angle. The base: a
/// plate with a housing on it into which the first servo's far end is pressed (0.3 mm into the housing's
/// four walls, its end face on the housing's end wall). arm1..arm3: each one part, a yoke on the previous
/// servo whose web is the far end of its own servo's body. hand: a yoke on arm3's servo, at its stop
/// against a block on arm3's body (turning it the negative way blocked). arm2 has a foot (a square pad)
/// resting on the plate, which is not its joint partner. Joint angles: +-25 deg (the hand +-8 deg), within
/// the web's clearance of the previous body's rounded end. Each joint's axis point is the centre of its
/// horn ring's face; the random angles are drawn before the pose, so --no-pose keeps them.
Mechanism chain(Rng& rng, const Res& res) {
  const Servo s = draw_servo(rng, res);
  const double S = s.L + s.rho_w + s.tw;  // joint to joint
  const double sweep = std::hypot(s.yc, s.cw2);
  std::array<double, 4> angle{};
  for (int k = 0; k < 3; ++k) angle[static_cast<std::size_t>(k)] = rng.uniform(-25, 25) * kPi / 180;
  angle[3] = rng.uniform(-8, 8) * kPi / 180;
  const double stop_w = rng.uniform(1.2, 1.8), stop_y0 = s.yc * rng.uniform(0.15, 0.25),
               stop_y1 = s.yc * rng.uniform(0.4, 0.5), stop_top = s.tc * rng.uniform(0.5, 0.8);
  // The foot: a square pad (a round one would have a circular rim, which MODEL.md reads as a bearing) of
  // half side rf, its centre df from arm2's servo axis, beyond the sweep of arm3's bottom cheek.
  const double rf = rng.uniform(2, 2.5), df = sweep + 1.5 + rf * std::sqrt(2.0);
  const double zp = -s.D - s.tc - rng.uniform(1.5, 2.5), tp = rng.uniform(4, 6);  // plate top, thickness
  const double grip = std::min(rng.uniform(6, 9), s.L - sweep - 1.5), arm = rng.uniform(2.5, 3.5),
               end = rng.uniform(2.5, 3.5), mh = rng.uniform(0.8, 1.2), cap = rng.uniform(3, 4);
  const double plate_y1 = s.L + end + mh + rng.uniform(5, 10);

  // Frames: F1 turns about the base's axis; F(k) = F(k-1), moved to the next axis (0, -S), turned.
  std::array<Pose, 5> F{};
  for (std::size_t k = 1; k <= 4; ++k) {
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(angle[k - 1], Vec3::UnitZ()).toRotationMatrix();
    F[k].t = k == 1 ? Vec3::Zero() : Vec3(F[k - 1].t + F[k - 1].R * Vec3(0, -S, 0));
    F[k].R = F[k - 1].R * turn;
  }
  const Vec2 q(0, -S);
  const Polygon link_body = shifted(rounded_outline(s.rho, s.L, s.n_half, res, s.cw2 - s.lip, s.tw), q);

  Mechanism m;
  {  // base: plate, and on it the housing of the first servo's far end
    Builder b(res.step(2.5));
    const double px = 1.6 * S + 10;
    const Polygon plate = box(-px, px, -(2 * S + 15), plate_y1, res, 8.0);
    const double hx = s.rho - kPressFit + arm + mh, y0 = s.L - grip, y1 = s.L + end + mh;
    const Polygon h = box(-hx, hx, y0, y1, res, 2.5);
    const double nx = s.rho - kPressFit, ix = hx - mh, iy0 = y0 + mh, iy1 = y1 - mh;
    const Polygon u = polyline({{ix, iy0}, {ix, iy1}, {-ix, iy1}, {-ix, iy0}, {-nx, iy0}, {-nx, s.L}, {nx, s.L}, {nx, iy0}}, res, 2.0);
    const double zn0 = -s.D + s.ti + kPressFit, zn1 = -s.th - kPressFit;  // the pocket's floor and ceiling
    const Loop pl_lo = b.loop(plate, zp - tp), pl_hi = b.loop(plate, zp), h0 = b.loop(h, zp), h1 = b.loop(h, zn0),
               u1 = b.loop(u, zn0), u2 = b.loop(u, zn1), h2 = b.loop(h, zn1), h3 = b.loop(h, zn1 + cap);
    b.wall(pl_lo, pl_hi);
    b.face(pl_lo, {}, false);
    b.face(pl_hi, {&h0}, true);
    b.wall(h0, h1);
    b.face(h1, {&u1}, true);
    b.wall(u1, u2);
    b.face(h2, {&u2}, false);
    b.wall(h2, h3);
    b.face(h3, {}, true);
    m.parts.push_back({"base", b.take()});
  }
  {
    Builder b(res.step(2.5));
    servo_body(b, s, Vec2::Zero(), rounded_outline(s.rho, s.L, s.n_half, res), {}, {});
    m.parts.push_back({"servo1", b.take()});
  }
  for (int k = 1; k <= 3; ++k) {
    Builder b(res.step(2.5));
    const std::optional<Necks> n = yoke(b, s, res, true);
    std::vector<Loop> extra;
    extra.reserve(1);
    std::vector<const Loop*> top{&n->top}, bottom{&n->bottom};
    if (k == 2) {  // the foot, from the body's bottom face down to the plate
      const Vec2 c = q + Vec2(0, df);
      const Polygon foot = box(c.x() - rf, c.x() + rf, c.y() - rf, c.y() + rf, res, 1.0);
      const Loop f_lo = b.loop(foot, zp), f_hi = b.loop(foot, -s.D + s.ti);
      b.wall(f_lo, f_hi);
      b.face(f_lo, {}, false);
      extra.push_back(f_hi);
      bottom.push_back(&extra.back());
    }
    if (k == 3) {
      extra.push_back(stop_block(b, s, stop_footprint(s, res, stop_w, stop_y0, stop_y1, angle[3], q), stop_top));
      top.push_back(&extra.back());
    }
    servo_body(b, s, q, link_body, top, bottom);
    Mesh mesh = b.take();
    move(mesh, F[static_cast<std::size_t>(k)]);
    m.parts.push_back({"arm" + std::to_string(k), std::move(mesh)});
  }
  {
    Builder b(res.step(2.5));
    yoke(b, s, res, false);
    Mesh mesh = b.take();
    move(mesh, F[4]);
    m.parts.push_back({"hand", std::move(mesh)});
  }
  m.links = {{"base", {"base", "servo1"}}, {"arm1", {"arm1"}}, {"arm2", {"arm2"}}, {"arm3", {"arm3"}}, {"hand", {"hand"}}};
  m.root = "base";
  const std::array<std::string, 5> link{"base", "arm1", "arm2", "arm3", "hand"};
  for (std::size_t k = 1; k <= 4; ++k) {
    ModelJoint j = servo_joint(link[k - 1], link[k], s, res);
    j.point = F[k].t;
    j.direction = F[k].R * Vec3::UnitZ();
    if (k == 1) j.contact_parts = {"servo1", "arm1"};
    m.joints.push_back(j);
  }
  m.stops.push_back({{"base", "arm2"}, "arm2 rests on base, which is not its joint partner"});
  m.stops.push_back({{"arm3", "hand"}, "hand at its stop on arm3: turning it the negative way about the joint axis is blocked, the other way free"});
  return m;
}

/// A lever on a headed pin standing on a base plate, turning between two stop blocks on the plate: the
/// lever's bottom face lies on the plate, the pin's head holds it from above, and its sides meet the blocks'
/// faces square on at `upper` (turning the positive way about +z) and `lower`. Truth: a revolute joint
/// with both limits, each blocked by the base.
Mechanism lever(Rng& rng, const Res& res) {
  const double rho = rng.uniform(5, 7);          // the arm's half width, the radius of its round end
  const double len = rng.uniform(25, 35);        // the arm's length from the pivot
  const double rpin = rng.uniform(2, 3), Rc = rpin + rng.uniform(1, 1.5);
  const double tl = rng.uniform(4, 6), head = rng.uniform(1.5, 2.5), tp = rng.uniform(4, 6);
  const double d = rng.uniform(3, 5);            // a block's depth across the arm's side
  const double y1 = rho + rng.uniform(2, 4), y2 = len - rng.uniform(1, 3);  // along the arm
  const double hb = tl * rng.uniform(0.4, 0.8);  // block height, below the lever's top
  const double upper = rng.uniform(30, 70) * kPi / 180, lower = -rng.uniform(20, 70) * kPi / 180;
  const double wp = len + rho + d + 2;           // half side of the plate
  const int n_pin = res.circle(48), n_bore = distinct(res.circle(60), n_pin), n_head = res.circle(40);
  const auto [p_pin, p_bore] = phases(rng, n_pin, n_bore);

  Builder bb(res.step(2.5));
  // The block met turning the positive way lies beyond the arm's -x side, the other beyond its +x side,
  // each turned to the angle where the arm's side lies on its face.
  const Loop k1_lo = bb.loop(turned(box(-rho - d, -rho, y1, y2, res, 1.0), upper), 0), k1_hi = bb.loop(k1_lo.poly, hb);
  const Loop k2_lo = bb.loop(turned(box(rho, rho + d, y1, y2, res, 1.0), lower), 0), k2_hi = bb.loop(k2_lo.poly, hb);
  for (const auto* k : {&k1_lo, &k2_lo}) {
    const Loop& hi = k == &k1_lo ? k1_hi : k2_hi;
    bb.wall(*k, hi);
    bb.face(hi, {}, true);
  }
  const Polygon pin = circle(rpin, n_pin, p_pin), cap = circle(Rc, n_head, 0);
  const Loop pin_lo = bb.loop(pin, 0), pin_hi = bb.loop(pin, tl);
  bb.wall(pin_lo, pin_hi);
  const Loop head_lo = bb.loop(cap, tl), head_hi = bb.loop(cap, tl + head);
  bb.face(head_lo, {&pin_hi}, false);
  bb.wall(head_lo, head_hi);
  bb.face(head_hi, {}, true);
  const Polygon plate = box(-wp, wp, -wp, wp, res, 2.5);
  const Loop p_lo = bb.loop(plate, -tp), p_hi = bb.loop(plate, 0);
  bb.wall(p_lo, p_hi);
  bb.face(p_lo, {}, false);
  bb.face(p_hi, {&pin_lo, &k1_lo, &k2_lo}, true);

  Mesh lever_mesh = bored_plate(rounded_outline(rho, len, res.circle(48) / 2, res), circle(rpin, n_bore, p_bore), 0, tl, res);

  Mechanism m;
  m.parts.push_back({"base", bb.take()});
  m.parts.push_back({"lever", std::move(lever_mesh)});
  m.links = own_links(m.parts);
  m.root = "base";
  m.joints.push_back(joint("base", "lever", JointType::Revolute, rpin, "mixed", kTwoPi * rpin * tl + kPi * (Rc * Rc - rpin * rpin)));
  m.joints.back().point = Vec3(0, 0, tl / 2);
  set_limits(m.joints.back(), lower, upper, false, "blocked by base", "blocked by base");
  return m;
}


namespace {

/// The quadrilateral q turned by `angle` about the origin.
std::array<Vec2, 4> turned(std::array<Vec2, 4> q, double angle) {
  const Eigen::Rotation2Dd r(angle);
  for (Vec2& x : q) x = r * x;
  return q;
}

/// Area of the intersection of two convex polygons (counter-clockwise), by clipping one with the other.
double convex_intersection_area(std::vector<Vec2> poly, const std::vector<Vec2>& clip) {
  for (std::size_t i = 0; i < clip.size() && !poly.empty(); ++i) {
    const Vec2 a = clip[i], b = clip[(i + 1) % clip.size()];
    auto side = [&](const Vec2& p) { return cross2(b - a, p - a); };
    std::vector<Vec2> out;
    for (std::size_t k = 0; k < poly.size(); ++k) {
      const Vec2 p = poly[k], q = poly[(k + 1) % poly.size()];
      const double sp = side(p), sq = side(q);
      if (sp >= 0) out.push_back(p);
      if ((sp >= 0) != (sq >= 0)) out.push_back(p + (q - p) * (sp / (sp - sq)));
    }
    poly = std::move(out);
  }
  double area = 0;
  for (std::size_t k = 0; k < poly.size(); ++k) area += cross2(poly[k], poly[(k + 1) % poly.size()]);
  return area / 2;
}

}  // namespace

Mechanism hinge(Rng& rng, const Res& res) {
  const double T = rng.uniform(6, 8);                       // a knuckle plate's thickness
  const double t = T * rng.uniform(0.35, 0.6);              // a leaf's
  const double w = T / 2 + rng.uniform(1, 2);               // a knuckle plate's end behind the axis
  const double rho0 = std::hypot(w, T / 2) + rng.uniform(1.5, 3);  // a leaf's inner edge, clear of the other knuckle's swing
  const double L = rho0 + rng.uniform(20, 30), shorter = rng.uniform(1, 2);
  const double h = rng.uniform(5, 8);                       // each half's height
  const double rpin = T / 2 * rng.uniform(0.45, 0.6), Rc = rpin + (T / 2 - rpin) * rng.uniform(0.4, 0.7);
  const double head = rng.uniform(1.2, 2);
  const double theta0 = rng.uniform(100, 260) * kPi / 180;  // the leaves' opening as given
  const int n_pin = res.circle(48), n_bore = distinct(res.circle(60), n_pin), n_head = res.circle(40);
  const auto [p_pin, p_bore] = phases(rng, n_pin, n_bore);

  // leaf_a: its knuckle plate (thick, through the axis) below, its leaf (thin, from rho0) above, the pin
  // standing on the plate through leaf_b's knuckle, and the pin's head.
  Builder ba(res.step(2.5));
  const Polygon a1 = box(-w, L, -T / 2, T / 2, res, 2.0), a2 = box(rho0, L - shorter, -t / 2, t / 2, res, 2.0);
  const Loop a1_lo = ba.loop(a1, 0), a1_hi = ba.loop(a1, h), a2_lo = ba.loop(a2, h), a2_hi = ba.loop(a2, 2 * h);
  const Polygon pin = circle(rpin, n_pin, p_pin), cap = circle(Rc, n_head, 0);
  const Loop pin_lo = ba.loop(pin, h), pin_hi = ba.loop(pin, 2 * h);
  const Loop head_lo = ba.loop(cap, 2 * h), head_hi = ba.loop(cap, 2 * h + head);
  ba.face(a1_lo, {}, false);
  ba.wall(a1_lo, a1_hi);
  ba.face(a1_hi, {&a2_lo, &pin_lo}, true);
  ba.wall(a2_lo, a2_hi);
  ba.face(a2_hi, {}, true);
  ba.wall(pin_lo, pin_hi);
  ba.face(head_lo, {&pin_hi}, false);
  ba.wall(head_lo, head_hi);
  ba.face(head_hi, {}, true);

  // leaf_b, turned by theta0: its leaf (thin) below, its knuckle plate (thick, bored for the pin) above.
  Builder bb(res.step(2.5));
  const Polygon b1 = turned(box(rho0, L - shorter, -t / 2, t / 2, res, 2.0), theta0), b2 = turned(box(-w, L, -T / 2, T / 2, res, 2.0), theta0);
  const Polygon bore = circle(rpin, n_bore, p_bore);
  const Loop b1_lo = bb.loop(b1, 0), b1_hi = bb.loop(b1, h), b2_lo = bb.loop(b2, h), b2_hi = bb.loop(b2, 2 * h);
  const Loop bore_lo = bb.loop(bore, h), bore_hi = bb.loop(bore, 2 * h);
  bb.face(b1_lo, {}, false);
  bb.wall(b1_lo, b1_hi);
  bb.face(b2_lo, {&b1_hi, &bore_lo}, false);
  bb.wall(b2_lo, b2_hi);
  bb.face(b2_hi, {&bore_hi}, true);
  bb.wall(bore_hi, bore_lo);

  // Where the leaves meet: in each half a thick plate and a thin leaf turn against each other (the two
  // halves meet at the same angles, mirror images of each other). Found on the exact rectangles, by
  // bisection between the closed pose (overlapping) and the given one (apart); the other side is the
  // mirror image, 2 pi - theta_c.
  const auto thick = corners(-w, L, -T / 2, T / 2), leaf = corners(rho0, L - shorter, -t / 2, t / 2);
  auto meet = [&](double a) { return overlap_depth(thick, turned(leaf, a)) > 0; };
  double lo = 0, hi = theta0 < kPi ? theta0 : 2 * kPi - theta0;
  if (!meet(lo) || meet(hi)) throw RuntimeFailure("synth: hinge leaves do not meet as drawn");
  for (int k = 0; k < 200 && hi - lo > 1e-15; ++k) (meet(0.5 * (lo + hi)) ? lo : hi) = 0.5 * (lo + hi);
  const double theta_c = 0.5 * (lo + hi);

  Mechanism m;
  m.parts.push_back({"leaf_a", ba.take()});
  m.parts.push_back({"leaf_b", bb.take()});
  m.links = own_links(m.parts);
  m.root = "leaf_a";
  // The child's mating surfaces: its bore, its knuckle plate's underside where it lies on leaf_a's plate
  // (the rectangles' overlap less the pin), its top under the pin's head.
  const auto b2_corners = turned(thick, theta0);
  const double lying = convex_intersection_area({b2_corners.begin(), b2_corners.end()}, {thick.begin(), thick.end()}) - kPi * rpin * rpin;
  m.joints.push_back(joint("leaf_a", "leaf_b", JointType::Revolute, rpin, "mixed", kTwoPi * rpin * h + kPi * (Rc * Rc - rpin * rpin) + lying));
  m.joints.back().point = Vec3(0, 0, 1.5 * h);
  set_limits(m.joints.back(), theta_c - theta0, 2 * kPi - theta_c - theta0, false, "blocked by leaf_a", "blocked by leaf_a");
  return m;
}


}  // namespace kx::synth::detail
