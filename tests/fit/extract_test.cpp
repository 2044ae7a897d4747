// Joint extraction end to end: generated mechanisms against their truth, real assemblies against theirs.
#include "kx/fit/extract.h"
#include "kx/gpu/geometry.h"
#include "kx/mesh/io.h"
#include "kx/synth/synth.h"
#include "real_truth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cstdio>
#include <tuple>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>

namespace {

// The angle between two lines (either sense), resolved down to rounding (acos is not, near 0).
double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d u = a.normalized(), v = b.normalized();
  return std::atan2(u.cross(v).norm(), std::abs(u.dot(v))) * 180.0 / std::numbers::pi;
}
double line_offset(const kx::ModelJoint& j, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = j.direction.normalized(), v = p - j.point;
  return (v - v.dot(d) * d).norm();
}
std::set<std::string> link_parts(const kx::Model& m, const std::string& link) {
  for (const auto& l : m.links)
    if (l.name == link) return {l.parts.begin(), l.parts.end()};
  return {};
}
// The reported joint whose two sides hold exactly the true joint's two sides' parts (either way round).
const kx::ModelJoint* matching(const kx::Model& got, const kx::Model& truth, const kx::ModelJoint& tj) {
  const auto tp = link_parts(truth, tj.parent), tc = link_parts(truth, tj.child);
  for (const auto& j : got.joints) {
    const auto p = link_parts(got, j.parent), c = link_parts(got, j.child);
    if ((p == tp && c == tc) || (p == tc && c == tp)) return &j;
  }
  return nullptr;
}

// The truth's limits against the extracted ones, in the extracted joint's sense (a reversed axis swaps and
// negates the sides); the largest difference, or a failure where one side is free and the other not.
double limit_error(const std::optional<kx::Limits>& got, const std::optional<kx::Limits>& want, bool reversed, const std::string& what) {
  if (!want) return 0;  // the truth does not say
  EXPECT_TRUE(got.has_value()) << what << ": not swept";
  if (!got) return INFINITY;
  std::optional<double> lo = want->lower, hi = want->upper;
  if (reversed) {
    lo = want->upper ? std::optional<double>(-*want->upper) : std::nullopt;
    hi = want->lower ? std::optional<double>(-*want->lower) : std::nullopt;
  }
  double e = 0;
  for (const auto& [g, w, side] : {std::tuple{got->lower, lo, "lower"}, std::tuple{got->upper, hi, "upper"}}) {
    EXPECT_EQ(g.has_value(), w.has_value()) << what << " " << side;
    if (g && w) e = std::max(e, std::abs(*g - *w));
  }
  return e;
}

// Measured here (gcc 12, Release): worst axis angle 7.7e-13 degrees, worst offset 1.2e-14 mm, rounding
// level. The bounds are about a hundred times that, room for another compiler's rounding, and eight orders
// of magnitude inside the promise.
constexpr double kGeneratedDeg = 1e-10;
constexpr double kGeneratedOffset = 1e-12;
// Slide limits where the contact ends: measured 2.6e-13 mm; MODEL.md promises 0.01 mm.
constexpr double kGeneratedLimit = 1e-10;
// Turn limits at the lever's stop blocks (radians): measured 1.8e-5 degrees; MODEL.md promises 0.01.
constexpr double kGeneratedTurnLimit = 1e-4 * std::numbers::pi / 180;
// Turn limits where the hinge's leaves meet (a leaf's edge on the other's face, whose depth curves over the
// tolerance's turn that the touching pose is extrapolated across): measured 1.5e-4 degrees.
constexpr double kHingeTurnLimit = 5e-4 * std::numbers::pi / 180;
// The real-CAD kinds, coarse ones included: measured worst 2.8e-13 degrees, 2.6e-14 mm, slide limits 1.1e-13 mm,
// turn limits 1.7e-5 degrees; the bounds are those of the generated mechanisms above.
constexpr double kRealCadDeg = kGeneratedDeg;
constexpr double kRealCadOffset = kGeneratedOffset;
constexpr double kRealCadSlideLimit = kGeneratedLimit;
constexpr double kRealCadTurnLimit = kGeneratedTurnLimit;

}  // namespace

// Clean generated meshes, exact polygons of the true surfaces in double precision: the product promises
// 0.01 degrees and 0.01 mm; the bounds here are a few times what the code reaches (worst axis angle and
// offset printed at the end), so that a regression far inside the promise still fails.
TEST(Extract, GeneratedMechanismsMatchTheirTruth) {
  double worst_deg = 0, worst_offset = 0, worst_limit = 0, worst_turn = 0;
  for (const std::string kind : {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance", "lever", "hinge"})
    for (std::uint64_t seed : {1, 2, 3}) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      kx::synth::Options o;
      o.seed = seed;
      const auto s = kx::synth::make(kind, o);
      kx::fit::ExtractOptions opt;
      const auto r = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
      ASSERT_EQ(r.model.joints.size(), s.truth.joints.size()) << kx::joint_table(r.model);
      EXPECT_EQ(r.model.links.size(), s.truth.links.size());
      EXPECT_EQ(r.model.roots, s.truth.roots);
      for (const auto& tj : s.truth.joints) {
        const kx::ModelJoint* j = matching(r.model, s.truth, tj);
        ASSERT_NE(j, nullptr) << kx::joint_table(r.model);
        EXPECT_EQ(j->type, tj.type) << j->reason;
        const bool reversed = j->direction.dot(tj.direction) < 0;
        const double le = limit_error(j->limits, tj.limits, reversed, "limits");
        const double te = limit_error(j->turn_limits, tj.turn_limits, reversed, "turn limits");
        if (tj.type == kx::JointType::Revolute) {
          worst_turn = std::max(worst_turn, le);
          EXPECT_LT(le, kind == "hinge" ? kHingeTurnLimit : kGeneratedTurnLimit) << "limits";
        } else {
          worst_limit = std::max(worst_limit, le);
          EXPECT_LT(le, kGeneratedLimit) << "limits";
        }
        EXPECT_LT(te, kGeneratedTurnLimit) << "turn limits";
        worst_deg = std::max(worst_deg, angle_deg(j->direction, tj.direction));
        EXPECT_LT(angle_deg(j->direction, tj.direction), kGeneratedDeg);
        if (tj.type != kx::JointType::Prismatic) {
          worst_offset = std::max(worst_offset, line_offset(*j, tj.point));
          EXPECT_LT(line_offset(*j, tj.point), kGeneratedOffset);
          ASSERT_TRUE(j->radius.has_value());
          EXPECT_NEAR(*j->radius, *tj.radius, 0.011);  // the clearance kind's two sides differ by 0.01 mm
        }
      }
    }
  std::printf("generated mechanisms: worst axis angle %.3g degrees, worst axis offset %.3g mm, worst slide limit %.3g mm, worst turn limit %.3g "
              "degrees\n",
              worst_deg, worst_offset, worst_limit, worst_turn * 180 / std::numbers::pi);
}

// Real-CAD-like mechanisms (servo horns on flat rings with short bosses in non-round holes, a stop, a link
// resting on a non-neighbour, a press fit, and a four-joint chain of all of them in random poses): the
// issue's bounds, 0.05 degrees and 0.05 mm, every type right, no extra joint, the links as the truth.
TEST(Extract, FlatRingMechanismsMatchTheirTruth) {
  for (const std::string kind : {"servo", "stop", "rest", "press", "chain"})
    for (std::uint64_t seed : {1, 2, 3}) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      kx::synth::Options o;
      o.seed = seed;
      const auto s = kx::synth::make(kind, o);
      kx::fit::ExtractOptions opt;
      const auto r = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
      ASSERT_EQ(r.model.joints.size(), s.truth.joints.size()) << kx::joint_table(r.model);
      ASSERT_EQ(r.model.links.size(), s.truth.links.size()) << kx::joint_table(r.model);
      for (const auto& tl : s.truth.links) {
        bool same = false;
        for (const auto& l : r.model.links) same |= std::set<std::string>(l.parts.begin(), l.parts.end()) == std::set<std::string>(tl.parts.begin(), tl.parts.end());
        EXPECT_TRUE(same) << "link " << tl.name << "\n" << kx::joint_table(r.model);
      }
      for (const auto& tj : s.truth.joints) {
        const kx::ModelJoint* j = matching(r.model, s.truth, tj);
        ASSERT_NE(j, nullptr) << kx::joint_table(r.model);
        EXPECT_EQ(j->type, tj.type) << j->reason;
        EXPECT_LT(angle_deg(j->direction, tj.direction), 0.05);
        EXPECT_LT(line_offset(*j, tj.point), 0.05);
      }
      EXPECT_TRUE(r.model.unresolved.empty()) << kx::joint_table(r.model);
    }
}

// The cases of CAD exports with one file per part (MODEL.md, "Reading the geometry"): a servo body seated
// in a five-sided pocket, a carriage at its end stops, a link on a pin without shoulders, a tube on a
// longer rod, bolted brackets (named as fasteners, and not), coarse bores and bosses, an arm lying on its
// base far from the axis, a case with play between its bracket's walls, a block floating in a housing, a
// servo mounted by its back face round a boss ring, and an
// arm of four joints combining them; the pocket and the arm also one file per link (several bodies a part). Every link as the truth, every joint's
// type, axis and (where the truth knows them) limits; every rigid pair with the kind that made it rigid.
TEST(Extract, RealCadKindsMatchTheirTruth) {
  double worst_deg = 0, worst_offset = 0, worst_slide = 0, worst_turn = 0;
  // A few seeds each here (kx_bench_extract runs 20 of every kind).
  const std::vector<std::pair<std::string, std::vector<std::uint64_t>>> cases = {
      {"pocket", {1, 2}},  {"endstop", {1}},         {"endstops", {1, 2, 3}},     {"loosepin", {1, 2}},
      {"tube", {1}},       {"bolted", {1}},          {"bolted_anon", {2}},        {"coarse_revolute", {1, 2}},
      {"coarse_servo", {1}}, {"lying", {1, 2}},      {"arm", {1}},                {"horn", {1, 2}},
      {"play", {1, 2}},    {"enclosed", {1, 2}},     {"backmount", {1, 2}},       {"pocket_links", {1}},
      {"arm_links", {1}}};
  for (const auto& [kind, seeds] : cases)
    for (std::uint64_t seed : seeds) {
      SCOPED_TRACE(kind + " seed " + std::to_string(seed));
      kx::synth::Options o;
      o.seed = seed;
      const auto s = kx::synth::make(kind, o);
      kx::fit::ExtractOptions opt;
      const auto r = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
      ASSERT_EQ(r.model.links.size(), s.truth.links.size()) << kx::joint_table(r.model);
      for (const auto& tl : s.truth.links) {
        bool same = false;
        for (const auto& l : r.model.links) same |= std::set<std::string>(l.parts.begin(), l.parts.end()) == std::set<std::string>(tl.parts.begin(), tl.parts.end());
        EXPECT_TRUE(same) << "link " << tl.name << "\n" << kx::joint_table(r.model);
      }
      ASSERT_EQ(r.model.joints.size(), s.truth.joints.size()) << kx::joint_table(r.model);
      for (const auto& tj : s.truth.joints) {
        const kx::ModelJoint* j = matching(r.model, s.truth, tj);
        ASSERT_NE(j, nullptr) << kx::joint_table(r.model);
        EXPECT_EQ(j->type, tj.type) << j->reason;
        worst_deg = std::max(worst_deg, angle_deg(j->direction, tj.direction));
        EXPECT_LT(angle_deg(j->direction, tj.direction), kRealCadDeg) << j->reason;
        if (tj.type != kx::JointType::Prismatic) {
          worst_offset = std::max(worst_offset, line_offset(*j, tj.point));
          EXPECT_LT(line_offset(*j, tj.point), kRealCadOffset);
        }
        const bool reversed = j->direction.dot(tj.direction) < 0;
        const double le = limit_error(j->limits, tj.limits, reversed, "limits");
        const double te = limit_error(j->turn_limits, tj.turn_limits, reversed, "turn limits");
        if (tj.type == kx::JointType::Revolute) {
          worst_turn = std::max(worst_turn, le);
          EXPECT_LT(le, kRealCadTurnLimit) << "limits";
        } else {
          worst_slide = std::max(worst_slide, le);
          EXPECT_LT(le, kRealCadSlideLimit) << "limits";
        }
        worst_turn = std::max(worst_turn, te);
        EXPECT_LT(te, kRealCadTurnLimit) << "turn limits";
      }
      EXPECT_TRUE(r.model.unresolved.empty()) << kx::joint_table(r.model);
      // Every touching pair in one link says why, and the kind fits the kind of mechanism.
      std::set<std::string> kinds_seen;
      for (const auto& e : r.model.rigid) {
        EXPECT_FALSE(e.reason.empty());
        kinds_seen.insert(e.kind);
      }
      if (kind == "pocket") {
        EXPECT_TRUE(kinds_seen.count("seated")) << "the servo body in its pocket";
      }
      if (kind == "play") {
        // Read as a bearing on its boss, swept, found turning a degree or two between the walls: rigid.
        ASSERT_EQ(r.model.rigid.size(), 1u);
        EXPECT_EQ(r.model.rigid[0].kind, "blocked");
        EXPECT_NE(r.model.rigid[0].reason.find("play in its seat"), std::string::npos) << r.model.rigid[0].reason;
      }
      if (kind == "backmount") {
        // Its back face lies on the bracket round a flush boss ring (read as a bearing), its horn under the
        // arm: two joints about one line through the servo. The servo is held by its back face.
        ASSERT_EQ(r.model.rigid.size(), 1u);
        EXPECT_EQ(r.model.rigid[0].kind, "fastened_face");
        EXPECT_NE(r.model.rigid[0].reason.find("turn about one line"), std::string::npos) << r.model.rigid[0].reason;
        ASSERT_EQ(r.model.merged.size(), 1u);
        EXPECT_EQ(r.model.merged[0].part, "servo");
        EXPECT_EQ(r.model.merged[0].into, "bracket");
      }
      if (kind == "enclosed") {
        // Touching nothing, yet unable to leave: isolated (both), and in the housing's link.
        EXPECT_EQ(r.model.isolated, (std::vector<std::string>{"housing", "block"}));
        ASSERT_EQ(r.model.merged.size(), 1u);
        EXPECT_EQ(r.model.merged[0].part, "block");
        EXPECT_EQ(r.model.merged[0].into, "housing");
        EXPECT_NE(r.model.merged[0].reason.find("enclosed by housing"), std::string::npos) << r.model.merged[0].reason;
      }
      if (kind == "horn") {
        // The case's screws, and the horn's: screws into one part, held by a thread the geometry lacks.
        EXPECT_TRUE(kinds_seen.count("fastener"));
        std::size_t fastened = 0;
        for (const auto& e : r.model.rigid)
          if (e.kind == "fastener") fastened += std::count_if(e.parts.begin(), e.parts.end(), [](const std::string& p) { return p.find("fixing") != std::string::npos; });
        EXPECT_GE(fastened, 3u);
      }
      if (kind == "bolted" || kind == "bolted_anon") {
        EXPECT_TRUE(kinds_seen.count("fastener"));
        // --keep-fasteners reads the stacks as the geometry says: the nuts turn on their bolts.
        opt.keep_fasteners = true;
        const auto kept = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
        EXPECT_GT(kept.model.links.size(), 1u);
        EXPECT_FALSE(kept.model.joints.empty());
        for (const auto& e : kept.model.rigid) EXPECT_NE(e.kind, "fastener");
      }
    }
  std::printf("real-CAD kinds: worst axis angle %.3g degrees, worst offset %.3g mm, worst slide limit %.3g mm, worst turn limit %.3g degrees\n",
              worst_deg, worst_offset, worst_slide, worst_turn * 180 / std::numbers::pi);
}

// A pin pressed into one part and fitting another with no clearance (synth kind `loosepin`: pressed 0.1 mm
// into the bracket, the link's bore its own radius), read at a tolerance above the press (0.15 mm), where
// the press rule does not see it and the pin rule decides: the pin fits tightest where it interferes, by
// the signed surface gap (-0.1), and goes into the bracket's link as in the truth. By the unsigned gap the
// link's fit (about 0) looked tighter than the press (0.1), the pin went into the link, and the link's
// slide off the pin became a joint motion: cylindrical, on all three seeds. (At 1 % noise a cloud's
// tolerance passes the press as well: the same case, loosepin seed 1 through bench/cloud_kinds.sh -n 0.01.)
TEST(Extract, PinGoesWhereItInterferes) {
  for (std::uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE("loosepin seed " + std::to_string(seed));
    kx::synth::Options o;
    o.seed = seed;
    const auto s = kx::synth::make("loosepin", o);
    kx::fit::ExtractOptions opt;
    opt.tolerance = 0.15;
    const auto r = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
    ASSERT_EQ(r.model.joints.size(), 1u) << kx::joint_table(r.model);
    EXPECT_EQ(r.model.joints[0].type, kx::JointType::Revolute) << r.model.joints[0].reason;
    ASSERT_EQ(r.model.merged.size(), 1u);
    EXPECT_EQ(r.model.merged[0].part, "pin");
    EXPECT_EQ(r.model.merged[0].into, "bracket") << r.model.merged[0].reason;
    EXPECT_NE(r.model.merged[0].reason.find("gap -0.09"), std::string::npos) << r.model.merged[0].reason;
  }
}

// The rules' thresholds are options: with no circle long enough to be a rim, the servo's flat horn ring
// gives no ring cue.
TEST(Extract, ReadingRulesAreOptions) {
  kx::synth::Options o;
  o.seed = 1;
  const auto s = kx::synth::make("servo", o);
  kx::fit::ExtractOptions opt;
  opt.limits = false;
  auto ring_cues = [](const kx::Model& m) {
    int n = 0;
    for (const auto& j : m.joints) n += j.axis_cue == "ring" || j.axis_cue == "two_rings";
    return n;
  };
  const auto given = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
  EXPECT_EQ(ring_cues(given.model), 1) << kx::joint_table(given.model);
  opt.rules.rim_arc_deg = 361;
  const auto none = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
  EXPECT_EQ(ring_cues(none.model), 0) << kx::joint_table(none.model);
}

// A link at its stop turns one way only: the joint stays revolute, with its limit at 0 on the blocked side.
TEST(Extract, LinkAtItsStopHasAOneSidedLimit) {
  kx::synth::Options o;
  o.seed = 2;
  const auto s = kx::synth::make("stop", o);
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
  ASSERT_EQ(r.model.joints.size(), 1u) << kx::joint_table(r.model);
  const auto& j = r.model.joints[0];
  EXPECT_EQ(j.type, kx::JointType::Revolute);
  ASSERT_TRUE(j.limits.has_value()) << j.reason;
  ASSERT_TRUE(j.limit_reasons.has_value());
  // The generator's stop blocks the negative turn about its axis; the sign follows the reported direction.
  const bool same_sense = j.direction.dot(s.truth.joints.at(0).direction) > 0;
  const std::optional<double>& at_stop = same_sense ? j.limits->lower : j.limits->upper;
  const std::optional<double>& away = same_sense ? j.limits->upper : j.limits->lower;
  ASSERT_TRUE(at_stop.has_value());
  EXPECT_EQ(*at_stop, 0.0);
  EXPECT_EQ((same_sense ? j.limit_reasons->lower : j.limit_reasons->upper).value_or(""), "blocked by servo");
  // Turned away from its stop it goes a long way before anything else is in the way.
  if (away) {
    EXPECT_GT(std::abs(*away), 0.1);
  }
}

TEST(Extract, SceneOfSeveralMechanisms) {
  kx::synth::Options o;
  o.seed = 4;
  const auto s = kx::synth::make("scene", o);
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(s.assembly, opt, kx::gpu::Backend::Cpu);
  EXPECT_EQ(r.model.roots, s.truth.roots);
  ASSERT_EQ(r.model.joints.size(), s.truth.joints.size()) << kx::joint_table(r.model);
  for (const auto& tj : s.truth.joints) {
    const kx::ModelJoint* j = matching(r.model, s.truth, tj);
    ASSERT_NE(j, nullptr) << tj.name;
    EXPECT_EQ(j->type, tj.type) << tj.name << ": " << j->reason;
  }
  EXPECT_TRUE(r.model.isolated.empty());
}

TEST(Extract, IsolatedAndBaseErrors) {
  kx::Assembly a;
  a.source = "two cubes";
  a.parts.push_back(kxt::cube("a"));
  a.parts.push_back(kxt::cube("b", 1.0, {5, 0, 0}));
  a.reports.resize(2);
  const auto r = kx::gpu::extract(a, {});
  EXPECT_EQ(r.model.isolated, (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(r.model.joints.empty());
  EXPECT_EQ(r.model.links.size(), 2u);
  kx::fit::ExtractOptions bad;
  bad.base = {"nosuch"};
  EXPECT_THROW(kx::gpu::extract(a, bad), kx::InputError);
}

// ---- real assemblies in ../shared/data/real (skipped where absent) -----------------------------------

namespace {
std::string real(const std::string& rel) {
  const std::string d = kxt::shared_dir();
  return d.empty() ? std::string() : d + "/data/real/" + rel;
}
}  // namespace

TEST(ExtractReal, FlatHingeZeroClearance) {
  const std::string dir = real("nop_flat_hinge/clearance_0mm");
  if (dir.empty()) GTEST_SKIP() << "../shared absent";
  const auto a = kx::read_assembly(dir);
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  ASSERT_EQ(r.model.joints.size(), 1u) << kx::joint_table(r.model);
  const auto& j = r.model.joints[0];
  EXPECT_EQ(j.type, kx::JointType::Revolute) << j.reason;
  const std::set<std::string> sides{*link_parts(r.model, j.parent).begin(), *link_parts(r.model, j.child).begin()};
  EXPECT_TRUE(link_parts(r.model, j.parent).count("hinge_male") || link_parts(r.model, j.child).count("hinge_male"));
  EXPECT_TRUE(link_parts(r.model, j.parent).count("hinge_female") || link_parts(r.model, j.child).count("hinge_female"));
  // Truth: (1,0,0) through (0,-3.5,3.5); the bound is 0.05 degrees and 0.05 mm.
  EXPECT_LT(angle_deg(j.direction, {1, 0, 0}), 0.05);
  EXPECT_LT(line_offset(j, {0, -3.5, 3.5}), 0.05);
  // The pin sits closer in the male knuckles (median gap 0.003 mm against 0.018 mm): it joins the male leaf.
  ASSERT_EQ(r.model.merged.size(), 1u);
  EXPECT_EQ(r.model.merged[0].part, "hinge_pin");
  EXPECT_EQ(r.model.merged[0].into, "hinge_male");
}

TEST(ExtractReal, FlatHingeWithClearanceReportsIsolatedLeaf) {
  const std::string dir = real("nop_flat_hinge/clearance_0p2mm");
  if (dir.empty()) GTEST_SKIP() << "../shared absent";
  const auto a = kx::read_assembly(dir);
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  EXPECT_EQ(r.model.isolated, (std::vector<std::string>{"hinge_female"}));
  // The pin touches only the male leaf: never merged. The bare geometry lets it turn, and slide until it
  // leaves the knuckles after its own length: that slide only pulls it out (MODEL.md, "Pulling off is no
  // joint motion"), so the pin is revolute in the leaf.
  ASSERT_EQ(r.model.joints.size(), 1u) << kx::joint_table(r.model);
  EXPECT_EQ(r.model.joints[0].type, kx::JointType::Revolute) << r.model.joints[0].reason;
  EXPECT_NE(r.model.joints[0].reason.find("only pulls it off"), std::string::npos) << r.model.joints[0].reason;
  // Past the 0.2 mm clearance the female leaf joins: one revolute joint between the leaves.
  opt.tolerance = 0.25;
  const auto wide = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  ASSERT_EQ(wide.model.joints.size(), 1u) << kx::joint_table(wide.model);
  EXPECT_EQ(wide.model.joints[0].type, kx::JointType::Revolute);
  EXPECT_LT(angle_deg(wide.model.joints[0].direction, {1, 0, 0}), 0.05);
  EXPECT_LT(line_offset(wide.model.joints[0], {0, -3.5, 3.5}), 0.05);
}

TEST(ExtractReal, LinearBearingIsCylindricalOnTheRod) {
  const std::string dir = real("nop_lm8uu_rod_sk8");
  if (dir.empty()) GTEST_SKIP() << "../shared absent";
  const auto a = kx::read_assembly(dir);
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  const kx::ModelJoint* bearing = nullptr;
  for (const auto& j : r.model.joints)
    if (link_parts(r.model, j.child).count("lm8uu_bearing") || link_parts(r.model, j.parent).count("lm8uu_bearing")) bearing = &j;
  ASSERT_NE(bearing, nullptr) << kx::joint_table(r.model);
  EXPECT_EQ(bearing->type, kx::JointType::Cylindrical) << bearing->reason;
  EXPECT_LT(angle_deg(bearing->direction, {0, 0, 1}), 0.05);
  EXPECT_LT(line_offset(*bearing, {0, 0, 0}), 0.05);
  EXPECT_FALSE(bearing->needs_check);  // 0.008 mm bearing gap against 0.003 mm in the supports
  ASSERT_EQ(r.model.merged.size(), 1u);
  EXPECT_EQ(r.model.merged[0].part, "rod_8x120");
  // The other support reads as cylindrical on the rod: right for the bare geometry, flagged (a clamp).
  ASSERT_EQ(r.model.joints.size(), 2u);
  for (const auto& j : r.model.joints)
    if (&j != bearing) {
      EXPECT_EQ(j.type, kx::JointType::Cylindrical);
      EXPECT_TRUE(j.needs_check);
    }
  // Both supports as base: the rod is fixed to them and only the bearing moves.
  opt.base = {"sk8_bracket_zminus", "sk8_bracket_zplus"};
  const auto based = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  ASSERT_EQ(based.model.joints.size(), 1u) << kx::joint_table(based.model);
  EXPECT_EQ(based.model.joints[0].type, kx::JointType::Cylindrical);
  EXPECT_EQ(link_parts(based.model, based.model.roots[0]),
            (std::set<std::string>{"rod_8x120", "sk8_bracket_zminus", "sk8_bracket_zplus"}));
}

TEST(ExtractReal, RailAndCarriageDoNotTouch) {
  const std::string dir = real("nop_mgn12_rail_carriage");
  if (dir.empty()) GTEST_SKIP() << "../shared absent";
  const auto a = kx::read_assembly(dir);
  const auto r = kx::gpu::extract(a, {});
  EXPECT_EQ(r.model.isolated, (std::vector<std::string>{"carriage", "rail"}));
  EXPECT_TRUE(r.model.joints.empty());
  // Past the 0.2 mm clearance the carriage slides along the rail until it leaves either end: its centre at
  // x = 20, 34.7 mm long, on a rail from -75 to 75. The carriage's mesh has non-manifold edges; each sheet
  // meeting on them keeps its own orientation, so the rail's samples under it are not read as inside it.
  kx::fit::ExtractOptions opt;
  opt.tolerance = 0.25;
  const auto at = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  ASSERT_EQ(at.model.joints.size(), 1u) << kx::joint_table(at.model);
  const auto& j = at.model.joints[0];
  EXPECT_EQ(j.type, kx::JointType::Prismatic) << j.reason;
  EXPECT_LT(angle_deg(j.direction, Eigen::Vector3d::UnitX()), 1e-6);
  ASSERT_TRUE(j.limits && j.limits->lower && j.limits->upper) << j.reason;
  const double s = j.direction.x() > 0 ? 1 : -1;
  EXPECT_NEAR(s > 0 ? *j.limits->upper : -*j.limits->lower, 75 - 2.65, 0.01);
  EXPECT_NEAR(s > 0 ? *j.limits->lower : -*j.limits->upper, -75 - 37.35, 0.01);
}

TEST(ExtractReal, ArmJointsMatchTheUrdf) {
  // The WidowX-250 arm (metres), the acceptance: every revolute joint (the gripper horn's
  // `continuous` counts) and both sliding fingers with the right type, axes within 0.1 degrees and 0.1 mm
  // of the URDF's (ground_truth_joints.json: axis_world, point_world; a prismatic joint by its direction
  // only), the gripper and its bar one link, no other joints.
  const std::string dir = real("interbotix_wx250s/assembled_zero_pose");
  if (dir.empty()) GTEST_SKIP() << "../shared absent";
  const auto a = kx::read_assembly(dir, {"m"});
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  struct Truth { const char* parent; const char* child; const char* type; Eigen::Vector3d axis, point; };
  const Truth truth[] = {
      {"base_link__wx250s_1_base", "shoulder_link__wx250s_2_shoulder", "revolute", {0, 0, 1}, {0, 0, 0.072}},
      {"shoulder_link__wx250s_2_shoulder", "upper_arm_link__wx250s_3_upper_arm", "revolute", {0, 1, 0}, {0, 0, 0.11065}},
      {"upper_arm_link__wx250s_3_upper_arm", "upper_forearm_link__wx250s_4_upper_forearm", "revolute", {0, 1, 0}, {0.04975, 0, 0.36065}},
      {"upper_forearm_link__wx250s_4_upper_forearm", "lower_forearm_link__wx250s_5_lower_forearm", "revolute", {1, 0, 0}, {0.22475, 0, 0.36065}},
      {"lower_forearm_link__wx250s_5_lower_forearm", "wrist_link__wx250s_6_wrist", "revolute", {0, 1, 0}, {0.29975, 0, 0.36065}},
      {"wrist_link__wx250s_6_wrist", "gripper_link__wx250s_7_gripper", "revolute", {1, 0, 0}, {0.36475, 0, 0.36065}},
      {"gripper_link__wx250s_7_gripper", "gripper_prop_link__wx250s_8_gripper_prop", "revolute", {1, 0, 0}, {0.41325, 0, 0.36065}},
      {"gripper_bar_link__wx250s_9_gripper_bar", "left_finger_link__wx250s_10_gripper_finger", "prismatic", {0, 1, 0}, {0, 0, 0}},
      {"gripper_bar_link__wx250s_9_gripper_bar", "right_finger_link__wx250s_10_gripper_finger", "prismatic", {0, 1, 0}, {0, 0, 0}},
  };
  EXPECT_EQ(r.model.joints.size(), std::size(truth)) << kx::joint_table(r.model);
  for (const auto& t : truth) {
    SCOPED_TRACE(t.child);
    const kx::ModelJoint* found = nullptr;
    for (const auto& j : r.model.joints)
      if (link_parts(r.model, j.parent).count(t.parent) && link_parts(r.model, j.child).count(t.child)) found = &j;
    ASSERT_NE(found, nullptr) << kx::joint_table(r.model);
    EXPECT_STREQ(kx::to_string(found->type), t.type) << found->reason;
    EXPECT_LT(angle_deg(found->direction, t.axis), 0.1);
    if (std::string(t.type) != "prismatic") {
      EXPECT_LT(line_offset(*found, t.point), 1e-4);
    }
  }
  bool bar_with_gripper = false;
  for (const auto& l : r.model.links) {
    const std::set<std::string> ps(l.parts.begin(), l.parts.end());
    bar_with_gripper |= ps.count("gripper_link__wx250s_7_gripper") && ps.count("gripper_bar_link__wx250s_9_gripper_bar");
  }
  EXPECT_TRUE(bar_with_gripper) << kx::joint_table(r.model);
  EXPECT_EQ(r.model.links.size(), 10u);
}

// The real assemblies judged through their truth files (tests/util/real_truth.h, shared with
// kx_bench_real): joints matched by the parts on each side, each of the truth's joints of its type with
// the axis within the 0.1 degrees and 0.1 mm (the Koch axes are known to about 0.05 mm), no other
// joint, and every truth link's parts in one link.
namespace {
// The outcome for one input under ../shared/data/real; `absent` when the data or the input is not there.
std::optional<kxr::Outcome> real_outcome(const std::string& name, std::string& absent) {
  const std::string root = real("");
  if (root.empty()) {
    absent = "../shared absent";
    return std::nullopt;
  }
  for (const auto& in : kxr::find_inputs(root))
    if (in.name == name) return kxr::run(in);
  absent = name + " not found under " + root;
  return std::nullopt;
}

void expect_truth(const kxr::Outcome& o) {
  ASSERT_TRUE(o.error.empty()) << o.error;
  const kx::Model& m = o.result.model;
  for (const auto& n : o.notes) std::printf("note: %s\n", n.c_str());
  for (const auto& js : o.score.joints) {
    SCOPED_TRACE(js.truth->name);
    EXPECT_NE(js.got, nullptr) << "no joint between " << js.truth->parent << " and " << js.truth->child << "\n" << kx::joint_table(m);
    if (!js.got) continue;
    EXPECT_STREQ(kx::to_string(js.got->type), js.truth->type.c_str()) << js.got->reason;
    EXPECT_LE(js.angle_deg, kxr::kMaxAngleDeg);
    if (js.truth->type != "prismatic") {
      EXPECT_LE(js.offset_mm, kxr::kMaxOffsetMm);
    }
  }
  for (const auto* j : o.score.extra)
    ADD_FAILURE() << "extra joint " << kx::to_string(j->type) << " " << j->child << " on " << j->parent << ": " << j->reason;
  EXPECT_TRUE(o.score.split.empty()) << "truth links split: " << kxr::join(kxr::PartSet(o.score.split.begin(), o.score.split.end()))
                                     << "\n" << kx::joint_table(m);
  EXPECT_TRUE(o.score.not_isolated.empty());
}
}  // namespace

TEST(ExtractReal, KochLinkMeshesMatchTheUrdf) {
  // Six link meshes with the servos inside, five continuous (revolute) joints on flat horn rings.
  std::string absent;
  const auto o = real_outcome("koch_low_cost_arm/urdf_assembled_zero_pose", absent);
  if (!o) GTEST_SKIP() << absent;
  ASSERT_EQ(o->score.joints.size(), 5u);
  expect_truth(*o);
}

TEST(ExtractReal, KochStepReadsEverySolidNamedAndPlaced) {
  // The same arm as one STEP assembly of 117 solids (servo cases, horns, screws, spacers, brackets). Read:
  // every solid a part in the file's own unit, named by its instance path, and the truth's instances found
  // among them for every link.
  const std::string file = real("koch_low_cost_arm/step/arm.step");
  if (file.empty() || !std::filesystem::exists(file)) GTEST_SKIP() << "../shared absent";
  const kx::Assembly a = kx::read_assembly(file);
  EXPECT_EQ(a.units, "mm");
  ASSERT_EQ(a.parts.size(), 117u);
  std::set<std::string> names;
  for (const auto& p : a.parts) {
    names.insert(p.name);
    EXPECT_EQ(p.name.find_first_of("/\\ :,"), std::string::npos) << p.name;
    EXPECT_GT(p.F.rows(), 0) << p.name;
  }
  EXPECT_EQ(names.size(), a.parts.size()) << "names are unique";
  const auto t = kxr::read_truth(real("koch_low_cost_arm/step/ground_truth_joints.json"), a);
  EXPECT_EQ(t.layout, "step");
  EXPECT_EQ(t.joints.size(), 6u);
  EXPECT_EQ(t.links.size(), 7u);
  for (const auto& [link, parts] : t.links) EXPECT_FALSE(parts.empty()) << link;
}

TEST(ExtractReal, KochStepAssemblyMatchesItsTruth) {
  // The 117 solids read as MODEL.md says: servo cases, covers and connector sockets in their brackets'
  // links (seated, fastened, enclosed), screws with what they hold, the second XL-430's play in its
  // connector rigid, the wrist XL-330 (on its angle connector round a boss ring, its horn under the
  // gripper) held by its back face; six revolute joints on their axes. About 25 s in a Release build on
  // 2 cores; a sanitized build would take ten times that, and runs the same code on the generator's kinds.
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "left to the Release build (minutes under the sanitizers)";
#endif
  std::string absent;
  const auto o = real_outcome("koch_low_cost_arm/step/arm.step", absent);
  if (!o) GTEST_SKIP() << absent;
  ASSERT_EQ(o->score.joints.size(), 6u);
  expect_truth(*o);
  EXPECT_EQ(o->result.model.joints.size(), 6u) << kx::joint_table(o->result.model);
}

// The STEP layout's truth read for solids named as CLI.md names them (instance paths made file-safe): a
// solid goes to the link one of whose instances its path holds as whole tokens (v1:1 is not v1:10), a horn
// may be in either link of its own link's joint that passes nearest it, and a model is matched by parts.
TEST(RealTruth, StepInstancesPlaceSolidsAndHorns) {
  const std::string file = real("koch_low_cost_arm/step/ground_truth_joints.json");
  if (file.empty() || !std::filesystem::exists(file)) GTEST_SKIP() << "../shared absent";
  const Eigen::Vector3d j1(5.452, 116.606, -100.114), j2(22.427, 116.606, -46.636), half(0.5, 0.5, 0.5);
  kx::Assembly a;
  a.parts.push_back(kxt::cube("arm_Simple_Base_v9_1_body", 1.0, {0, 0, -120}));
  a.parts.push_back(kxt::cube("arm_XL-430_new_v1_1_case", 1.0, {0, 0, -110}));
  a.parts.push_back(kxt::cube("arm_XL-430_new_v1_1_HORN", 1.0, j1 - half));
  a.parts.push_back(kxt::cube("arm_rotation_connector_1_body", 1.0, {0, 0, -90}));
  a.parts.push_back(kxt::cube("arm_XL-430_new_v1_2_case", 1.0, {0, 0, -60}));
  a.parts.push_back(kxt::cube("arm_XL-430_new_v1_2_HORN", 1.0, j2 - half));
  a.parts.push_back(kxt::cube("arm_XL430_to_XL330_new_connector_v6_1_body", 1.0, {0, 0, 0}));
  a.parts.push_back(kxt::cube("arm_XL_XC-330_v1_10_case", 1.0, {0, 0, 50}));
  a.parts.push_back(kxt::cube("arm_gripper_v9_1_XL_XC-330_v1_1_case", 1.0, {0, 0, 80}));
  const auto t = kxr::read_truth(file, a);
  EXPECT_EQ(t.layout, "step");
  ASSERT_EQ(t.joints.size(), 6u);
  EXPECT_EQ(t.links.at("base"), (kxr::PartSet{"arm_Simple_Base_v9_1_body", "arm_XL-430_new_v1_1_case"}));
  EXPECT_EQ(t.links.at("link1"), (kxr::PartSet{"arm_XL-430_new_v1_2_case", "arm_rotation_connector_1_body"}));
  EXPECT_EQ(t.links.at("gripper_static"), (kxr::PartSet{"arm_gripper_v9_1_XL_XC-330_v1_1_case"}));
  EXPECT_EQ(t.either.at("arm_XL-430_new_v1_1_HORN"), (kxr::PartSet{"base", "link1"}));
  EXPECT_EQ(t.either.at("arm_XL-430_new_v1_2_HORN"), (kxr::PartSet{"link1", "link2"}));
  EXPECT_EQ(t.unassigned, (kxr::PartSet{"arm_XL_XC-330_v1_10_case"}));

  // A model with J1 and J2 right, each horn on the next link.
  kx::Model m;
  m.links = {{"L0", {"arm_Simple_Base_v9_1_body", "arm_XL-430_new_v1_1_case"}},
             {"L1", {"arm_rotation_connector_1_body", "arm_XL-430_new_v1_1_HORN", "arm_XL-430_new_v1_2_case"}},
             {"L2", {"arm_XL430_to_XL330_new_connector_v6_1_body", "arm_XL-430_new_v1_2_HORN", "arm_XL_XC-330_v1_10_case"}},
             {"L3", {"arm_gripper_v9_1_XL_XC-330_v1_1_case"}}};
  kx::ModelJoint a1, a2;
  a1.parent = "L0", a1.child = "L1", a1.point = j1 + Eigen::Vector3d(0, 0, 3), a1.direction = {0, 0, -1};
  a2.parent = "L1", a2.child = "L2", a2.point = j2 + Eigen::Vector3d(0.05, 0, 0), a2.direction = {1, 0, 0};
  m.joints = {a1, a2};
  auto s = kxr::score(m, t);
  ASSERT_EQ(s.joints.size(), 6u);
  ASSERT_EQ(s.joints[0].got, &m.joints[0]);
  ASSERT_EQ(s.joints[1].got, &m.joints[1]);
  EXPECT_EQ(s.right, 2);
  EXPECT_EQ(s.missed, 4);
  EXPECT_NEAR(s.joints[1].offset_mm, 0.0, 1e-9);
  EXPECT_TRUE(s.extra.empty());
  // The horns swapped: the J2 horn may be in link1, so J1 still matches; the J1 horn may not be in link2.
  std::swap(m.links[1].parts[1], m.links[2].parts[1]);
  s = kxr::score(m, t);
  EXPECT_EQ(s.joints[0].got, &m.joints[0]);
  EXPECT_EQ(s.joints[1].got, nullptr);
  EXPECT_EQ(s.right, 1);
  EXPECT_EQ(s.extra.size(), 1u);
}

// A part sunk deep into another, with no contact that faces (a link 14 mm inside its neighbour): no
// guess; the model says why, and does not call it isolated. A part apart is isolated.
TEST(Extract, SunkPartIsReportedNotGuessed) {
  kx::Assembly a;
  a.parts.push_back(kxt::cube("block", 40.0));
  a.parts.push_back(kxt::cube("sunk", 10.0, {14.0, 14.0, 14.0}));
  a.parts.push_back(kxt::cube("apart", 10.0, {100.0, 0.0, 0.0}));
  a.reports.resize(3);
  kx::fit::ExtractOptions opt;
  const auto r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
  EXPECT_TRUE(r.model.joints.empty());
  EXPECT_EQ(r.model.isolated, std::vector<std::string>{"apart"});
  ASSERT_EQ(r.model.unresolved.size(), 1u) << kx::joint_table(r.model);
  EXPECT_EQ(r.model.unresolved[0].parts, (std::vector<std::string>{"sunk", "block"}));
  EXPECT_NE(r.model.unresolved[0].reason.find("lies inside block (100 %"), std::string::npos) << r.model.unresolved[0].reason;
}
