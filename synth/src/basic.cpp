// The basic kinds: a shouldered shaft in a bracket, a rod in a tube, a D-shaft, a bar in a channel, a
// captured peg (see kinds.h).
#include "kinds.h"

namespace kx::synth::detail {

Mechanism revolute(Rng& rng, const Res& res, double clearance, const Chordal& coarse) {
  const double r = rng.uniform(4, 7);        // bore radius
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40);
  const double t = rng.uniform(12, 18);      // bracket thickness along the axis
  const double R = r + rng.uniform(1.5, 3);  // shoulder radius
  const double ls = rng.uniform(3, 5);       // shoulder length
  const double e1 = rng.uniform(4, 10), e2 = rng.uniform(4, 10);  // shaft beyond the shoulders
  const double rs = r - clearance;
  // A coarse export: the bore and the shaft (its shoulders too) at the given chordal errors.
  const int ns = coarse.boss > 0 ? segments_for(rs, coarse.boss) : res.circle(64);
  const int nb = distinct(coarse.bore > 0 ? segments_for(r, coarse.bore) : res.circle(90), ns);
  const auto [ps, pb] = phases(rng, ns, nb);

  Mechanism m;
  m.parts.push_back({"bracket", prism_with_hole(rectangle(w, h, res.edge(w, 2.5), res.edge(h, 2.5)),
                                                 circle(r, nb, pb), -t / 2, t / 2, res.step(2.5))});
  const double a = t / 2, b = t / 2 + ls, c = t / 2 + ls + e2, d = -t / 2 - ls - e1;
  m.parts.push_back({"shaft", revolve({{0, d}, {rs, d}, {rs, -b}, {R, -b}, {R, -a}, {rs, -a}, {rs, a}, {R, a},
                                        {R, b}, {rs, b}, {rs, c}, {0, c}},
                                       ns, ps, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "bracket";
  const double area = kTwoPi * rs * t + 2 * kPi * (R * R - r * r);
  m.joints.push_back(joint("bracket", "shaft", JointType::Revolute, rs, "cylinder", area));
  set_limits(m.joints.back(), std::nullopt, std::nullopt, false, "", "");  // turns all the way round
  return m;
}

/// Plain rod sliding and turning in a round tube, sticking out at both ends. Tube outer radius >= 2 r + 2
/// keeps the tube the larger: (Ro^2 - r^2) L > 3 r^2 L > r^2 (L + E) as E < 2 L.
Mechanism cylindrical(Rng& rng, const Res& res) {
  const double r = rng.uniform(4, 7);
  const double ro = 2 * r + rng.uniform(2, 4);
  const double len = rng.uniform(35, 50);
  const double extra = rng.uniform(20, 40);
  const double e1 = extra * rng.uniform(0.25, 0.75), e2 = extra - e1;
  const int ns = res.circle(64), nb = distinct(res.circle(90), ns), no = res.circle(72);
  const auto [ps, pb] = phases(rng, ns, nb);
  const double po = rng.uniform(0, kTwoPi / no);

  Mechanism m;
  m.parts.push_back({"tube", prism_with_hole(circle(ro, no, po), circle(r, nb, pb), -len / 2, len / 2, res.step(2.5))});
  const double z0 = -len / 2 - e1, z1 = len / 2 + e2;
  m.parts.push_back({"rod", revolve({{0, z0}, {r, z0}, {r, z1}, {0, z1}}, ns, ps, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "tube";
  m.joints.push_back(joint("tube", "rod", JointType::Cylindrical, r, "cylinder", kTwoPi * r * len));
  // The rod slides until its end leaves the tube (the contact ends); it turns all the way round.
  set_limits(m.joints.back(), -(len + e2), len + e1, false, "contact ends", "contact ends");
  set_limits(m.joints.back(), std::nullopt, std::nullopt, true, "", "");
  return m;
}

/// D-shaft sliding in a D-hole through a block, longer than the block. The block is the larger:
/// t (900 - 2 pi r^2) > pi r^2 E holds for t >= 15, r <= 7, E <= 40.
Mechanism dshaft(Rng& rng, const Res& res) {
  const double r = rng.uniform(4, 7);
  const double d = r * rng.uniform(0.55, 0.75);  // distance of the flat from the axis
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40);
  const double t = rng.uniform(15, 25);
  const double extra = rng.uniform(20, 40);
  const double e1 = extra * rng.uniform(0.25, 0.75), e2 = extra - e1;
  const double flat = 2 * std::sqrt(r * r - d * d);
  const int ns = res.circle(64), nb = distinct(res.circle(90), ns);
  const int fs = res.edge(flat, 0.9), fb = distinct(res.edge(flat, 0.6), fs);

  Mechanism m;
  m.parts.push_back({"block", prism_with_hole(rectangle(w, h, res.edge(w, 2.5), res.edge(h, 2.5)),
                                               d_profile(r, d, nb, fb), -t / 2, t / 2, res.step(2.5))});
  m.parts.push_back({"dshaft", solid_prism(d_profile(r, d, ns, fs), -t / 2 - e1, t / 2 + e2, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "block";
  const double alpha = std::acos(d / r);
  m.joints.push_back(joint("block", "dshaft", JointType::Prismatic, r, "mixed", (r * (kTwoPi - 2 * alpha) + flat) * t));
  set_limits(m.joints.back(), -(t + e2), t + e1, false, "contact ends", "contact ends");
  return m;
}

/// Rectangular bar sliding in a closed rectangular tube whose inner faces are the bar's faces; the bar
/// is longer. The channel is the larger: walls >= 5 mm give (2 t (a + b) + 4 t^2) L > a b (L + E).
Mechanism channel(Rng& rng, const Res& res) {
  const double a = rng.uniform(10, 16), b = rng.uniform(6, 10);  // bar cross-section
  const double t = rng.uniform(5, 7);                            // wall
  const double len = rng.uniform(40, 60);
  const double extra = rng.uniform(20, 40);
  const double e1 = extra * rng.uniform(0.25, 0.75), e2 = extra - e1;
  const int bx = res.edge(a, 1.6), by = res.edge(b, 1.6);
  const int cx = distinct(res.edge(a, 1.1), bx), cy = distinct(res.edge(b, 1.1), by);

  Mechanism m;
  const double ow = a + 2 * t, oh = b + 2 * t;  // outer cross-section
  m.parts.push_back({"channel", prism_with_hole(rectangle(ow, oh, res.edge(ow, 1.4), res.edge(oh, 1.4)),
                                                 rectangle(a, b, cx, cy), -len / 2, len / 2, res.step(2.5))});
  m.parts.push_back({"bar", solid_prism(rectangle(a, b, bx, by), -len / 2 - e1, len / 2 + e2, res.step(3.0))});
  m.links = own_links(m.parts);
  m.root = "channel";
  m.joints.push_back(joint("channel", "bar", JointType::Prismatic, std::nullopt, "plane", 2 * (a + b) * len));
  set_limits(m.joints.back(), -(len + e2), len + e1, false, "contact ends", "contact ends");
  return m;
}

/// Square peg through a matching square hole in a plate, held by square flanges touching both plate
/// faces: nothing can move, so plate and peg are one link. The plate is the larger: 756 t > 144 t + 2592.
Mechanism captured(Rng& rng, const Res& res) {
  const double s = rng.uniform(8, 12);      // peg side = hole side
  const double f = s + rng.uniform(3, 6);   // flange side
  const double lf = rng.uniform(2.5, 4);    // flange thickness
  const double w = rng.uniform(30, 40), h = rng.uniform(30, 40);
  const double t = rng.uniform(6, 12);      // plate thickness
  const int kp = res.edge(s, 1.2), kh = distinct(res.edge(s, 0.8), kp), kf = res.edge(f, 1.2);

  Mechanism m;
  m.parts.push_back({"plate", prism_with_hole(rectangle(w, h, res.edge(w, 2.5), res.edge(h, 2.5)),
                                               rectangle(s, s, kh, kh), -t / 2, t / 2, res.step(2.5))});
  const Polygon body = rectangle(s, s, kp, kp), flange = rectangle(f, f, kf, kf);
  const double a = t / 2, b = t / 2 + lf;
  Builder peg(res.step(3.0));
  peg.chain({{{}, -b}, {flange, -b}, {flange, -a}, {body, -a}, {body, a}, {flange, a}, {flange, b}, {{}, b}}, false);
  m.parts.push_back({"peg", peg.take()});
  m.links = {{"plate", {"plate", "peg"}}};
  m.root = "plate";
  return m;
}


}  // namespace kx::synth::detail
