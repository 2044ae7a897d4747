// Extraction from point clouds end to end: the generator's mechanisms sampled, with noise and with
// normals estimated as for a scan, through the same fitting and trial motions as meshes.
#include "kx/cloud/cloud.h"
#include "kx/cloud/geometry.h"
#include "kx/model/compare.h"
#include "kx/model/model.h"
#include "kx/fit/extract.h"
#include "kx/synth/synth.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace {

// Samples a mechanism at `points` a part with Gaussian noise `sigma`, estimates the normals again (a scan
// has none) and extracts.
kx::fit::ExtractResult from_cloud_at(const kx::synth::Scene& s, long points, double sigma, kx::cloud::CloudStats* stats,
                                     std::uint64_t sample_seed) {
  kx::cloud::SampleOptions so;
  so.points = points;
  so.noise = sigma;
  so.seed = sample_seed;
  kx::cloud::CloudAssembly c = kx::cloud::sample(s.assembly, so);
  for (auto& p : c.parts) kx::cloud::estimate_normals(p);
  const auto g = kx::cloud::cloud_geometry(c, stats);
  return kx::fit::extract(*g, {});
}

// The same with noise `rel` times the mechanism's (last) joint radius.
kx::fit::ExtractResult from_cloud(const kx::synth::Scene& s, long points, double rel, kx::cloud::CloudStats* stats,
                                  std::uint64_t sample_seed = 7) {
  double radius = 5;
  for (const auto& j : s.truth.joints)
    if (j.radius) radius = *j.radius;
  return from_cloud_at(s, points, rel * radius, stats, sample_seed);
}

// The noise `bench/cloud_kinds.sh` samples a mechanism at: 0.5 % of its smallest true joint radius (5.5
// where none has one).
double cloud_kinds_sigma(const kx::Model& truth) {
  double radius = INFINITY;
  for (const auto& j : truth.joints)
    if (j.radius) radius = std::min(radius, *j.radius);
  return 0.005 * (std::isfinite(radius) ? radius : 5.5);
}

// As `bench/cloud_kinds.sh` samples a kind: 50 000 points a part, that noise, the generator's seed for the
// sampler too.
kx::fit::ExtractResult as_cloud_kinds(const std::string& kind, std::uint64_t seed, kx::synth::Scene* scene) {
  kx::synth::Options o;
  o.seed = seed;
  *scene = kx::synth::make(kind, o);
  return from_cloud_at(*scene, 50000, cloud_kinds_sigma(scene->truth), nullptr, seed);
}

// The one true joint read with its type, the axis within deg.
void expect_the_one_joint(const kx::synth::Scene& s, const kx::fit::ExtractResult& r, double deg) {
  ASSERT_EQ(r.model.joints.size(), 1u) << kx::joint_table(r.model);
  const auto c = kx::compare(s.truth, r.model, deg, 1e9);
  ASSERT_EQ(c.joints.size(), 1u);
  EXPECT_TRUE(c.joints[0].types_agree);
  ASSERT_TRUE(c.joints[0].angle_deg.has_value());
  EXPECT_LT(*c.joints[0].angle_deg, deg);
}

// The bounds at noise 0.5 % of the radius: type right, axis within 0.1 degrees and 0.05 of the
// radius. 30 000 points a part (the benchmark's 50 000 take longer), normals estimated.
TEST(CloudExtract, GeneratedMechanismsAtHalfAPercentNoise) {
  for (const std::string kind : {"revolute", "cylindrical", "dshaft", "channel", "captured", "clearance"}) {
    SCOPED_TRACE(kind);
    kx::synth::Options o;
    o.seed = 1;
    const auto s = kx::synth::make(kind, o);
    kx::cloud::CloudStats st;
    const auto r = from_cloud(s, 30000, 0.005, &st);
    ASSERT_EQ(r.model.joints.size(), s.truth.joints.size()) << kx::joint_table(r.model);
    EXPECT_EQ(r.model.links.size(), s.truth.links.size());
    const auto c = kx::compare(s.truth, r.model, 0.1, 1e9);
    for (const auto& row : c.joints) {
      EXPECT_TRUE(row.types_agree) << (row.type_a ? kx::to_string(*row.type_a) : "-") << " read as " << (row.type_b ? kx::to_string(*row.type_b) : "-");
      ASSERT_TRUE(row.angle_deg.has_value());
      EXPECT_LT(*row.angle_deg, 0.1);
    }
    for (const auto& tj : s.truth.joints)
      if (tj.type != kx::JointType::Prismatic)
        for (const auto& row : c.joints) {
          ASSERT_TRUE(row.offset.has_value());
          EXPECT_LT(*row.offset, 0.05 * *tj.radius);
        }
    // The cloud parts are reported with their point counts; contacts count points, not triangles.
    EXPECT_EQ(r.model.parts[0].points, 30000);
    EXPECT_EQ(r.model.parts[0].triangles, -1);
    for (const auto& j : r.model.joints) EXPECT_TRUE(j.contact_points);
  }
}

// At 1 % noise the estimated normals are about 6 degrees off the surface's (k = 16): region growing walks
// across the edges between a shaft and its collar, or a channel's floor and walls, and the Gauss map's
// tests need that spread allowed for. Each case here was missed before (no joint: the shaft's contact one
// mixed patch; the channel's walls one cylinder), measured with the benchmark's 50 000 points a part.
TEST(CloudExtract, RoundJointsAndChannelAtOnePercentNoise) {
  for (const auto& [kind, seed] : {std::pair{"revolute", 2}, std::pair{"clearance", 4}, std::pair{"channel", 1}}) {
    SCOPED_TRACE(std::string(kind) + " seed " + std::to_string(seed));
    kx::synth::Options o;
    o.seed = static_cast<std::uint64_t>(seed);
    const auto s = kx::synth::make(kind, o);
    expect_the_one_joint(s, from_cloud(s, 50000, 0.01, nullptr), 0.1);
  }
}

// MODEL.md's flat-ring and stop rules from clouds: a yoke held on a servo's flat horn ring and resting
// on a stop block (synth kind `stop`) reads as a revolute joint at 0.5 % noise with normals estimated.
// Measured at 30 000 points a part: 0.166 degrees from the true axis (the ring's plane normal and centres
// from noisy outline points), 0.18 mm offset; before the cloud outline and adjacency were density-aware
// the yoke was read as fastened to the servo by its face.
TEST(CloudExtract, FlatRingAtItsStopAtHalfAPercentNoise) {
  kx::synth::Options o;
  o.seed = 1;
  const auto s = kx::synth::make("stop", o);
  const auto r = from_cloud(s, 30000, 0.005, nullptr);
  expect_the_one_joint(s, r, 0.3);
  const auto c = kx::compare(s.truth, r.model, 0.3, 1e9);
  ASSERT_EQ(c.joints.size(), 1u);
  ASSERT_TRUE(c.joints[0].offset.has_value());
  EXPECT_LT(*c.joints[0].offset, 0.4);
}

// A servo horn's ring whose outline loop runs into the screw holes beside its rim: the rim's circle (radius
// 6.07, 333 degrees of arc) holds 54 of the loop's 194 points, under the 30 % a loop share needs, but lies
// along 14 of its 18 sectors of 20 degrees. Before the sector count the yoke was read as fastened by its
// face. As `bench/cloud_kinds.sh` samples it: 50 000 points a part, noise 0.5 % of the horn's radius,
// the generator's seed (11) for the sampler too.
TEST(CloudExtract, FlatRingWhoseOutlineRunsIntoItsScrewHoles) {
  kx::synth::Options o;
  o.seed = 11;
  const auto s = kx::synth::make("servo", o);
  expect_the_one_joint(s, from_cloud(s, 50000, 0.005, nullptr, 11), 0.1);
}

// A link exported as one mesh of several bodies (synth kind `pocket_links`: the servo case seated in its
// bracket's pocket, both one part): its estimated normals, oriented over the neighbour graph alone, entered
// the case through the faces it shares with the pocket and pointed into it over the horn ring, which then
// touched nothing. The outside votes turn the case over. As `bench/cloud_kinds.sh` samples it: 50 000
// points a part, noise 0.5 % of the horn's radius, the generator's seed (2) for the sampler too; before the
// votes no joint was read on seeds 1 to 5, now on all five.
TEST(CloudExtract, LinkOfSeveralBodiesFacesTheOutside) {
  kx::synth::Options o;
  o.seed = 2;
  const auto s = kx::synth::make("pocket_links", o);
  expect_the_one_joint(s, from_cloud(s, 50000, 0.005, nullptr, 2), 0.1);
}

// Where a link's only contact towards its root reads as no joint (arm_links seed 3 from clouds at 0.5 %
// noise, sampled with seed 2: the base's contact to arm_1, whose horn ring gets too few of the base's
// points to give a line), the joints beyond it are written all the same, from that link, which is
// reported as not reached from the root; before, the three joints beyond were decided but none written.
TEST(CloudExtract, JointsBeyondAnUnreadContactAreWritten) {
  kx::synth::Options o;
  o.seed = 3;
  const auto s = kx::synth::make("arm_links", o);
  const auto r = from_cloud(s, 50000, 0.005, nullptr, 2);
  std::string cut;
  for (const auto& u : r.model.unresolved)
    if (u.parts.size() == 1 && u.reason.find("no joint reaches this link") != std::string::npos) cut = u.parts[0];
  ASSERT_FALSE(cut.empty()) << "every link was reached: the case shows nothing\n" << kx::joint_table(r.model);
  const auto c = kx::compare(s.truth, r.model, 0.5, 1e9);
  int written = 0;
  for (const auto& tj : s.truth.joints) {
    if (tj.child == cut) continue;  // the contact that reads as no joint
    SCOPED_TRACE(tj.parent + " -> " + tj.child);
    const auto row = std::find_if(c.joints.begin(), c.joints.end(), [&](const kx::JointComparison& x) { return x.name_a == tj.name; });
    ASSERT_NE(row, c.joints.end());
    ASSERT_TRUE(row->matched) << kx::joint_table(r.model);
    EXPECT_TRUE(row->types_agree);
    ASSERT_TRUE(row->angle_deg.has_value());
    EXPECT_LT(*row->angle_deg, 0.5);
    const auto got = std::find_if(r.model.joints.begin(), r.model.joints.end(), [&](const kx::ModelJoint& j) { return j.name == row->name_b; });
    ASSERT_NE(got, r.model.joints.end());
    EXPECT_EQ(got->parent, tj.parent);  // the parent nearer the root, on both sides of the cut
    EXPECT_EQ(got->child, tj.child);
    ++written;
  }
  EXPECT_EQ(written + 1, static_cast<int>(s.truth.joints.size()));
  EXPECT_EQ(r.model.joints.size(), s.truth.joints.size() - 1);
  EXPECT_EQ(r.model.roots, std::vector<std::string>{"base"});
}

// Faces in several directions from measured points: the line they meet along is the direction square to
// the planes of their points (weighed by how well each patch's points fix its tilt towards the line), not
// the cross product of the face groups' mean estimated normals, which blend the faces at the edges and tilt
// narrow walls. The channel's slider, seeds 1 to 3 as `bench/cloud_kinds.sh` samples them: 0.0014, 0.0009
// and 0.0022 degrees off; from the mean normals (the rest of the code as it is) 0.044, 0.035 and 0.043.
TEST(CloudExtract, FacesLineFromTheirPointsPositions) {
  for (std::uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE("channel seed " + std::to_string(seed));
    kx::synth::Scene s;
    const auto r = as_cloud_kinds("channel", seed, &s);
    expect_the_one_joint(s, r, 0.01);
  }
}

// A screw into the case beside a servo horn (synth kind `horn`, seed 1): its shank's estimated normals
// scatter by 9 degrees (noise 0.03 mm against a 1 mm radius), and only 69 % of them lie within the 20
// degrees that make a sample radial, where a shaft needs 80 %. The shares asked for are now of those that
// such noise leaves there (90 % at this scatter): both screws hold the case as the mesh's do, and the one
// joint left is the arm's. Before, each screw read as a revolute joint in its hole.
TEST(CloudExtract, ScrewsHoldDespiteTheirNormalsScatter) {
  kx::synth::Scene s;
  const auto r = as_cloud_kinds("horn", 1, &s);
  expect_the_one_joint(s, r, 0.1);
  for (const char* screw : {"fixing_1", "fixing_2"}) {
    const auto it = std::find_if(r.model.links.begin(), r.model.links.end(), [&](const kx::ModelLink& l) {
      return std::find(l.parts.begin(), l.parts.end(), screw) != l.parts.end();
    });
    ASSERT_NE(it, r.model.links.end()) << screw;
    EXPECT_TRUE(std::find(it->parts.begin(), it->parts.end(), "case") != it->parts.end()) << screw << " is not in the case's link";
  }
}

// A cylinder contact's two sides are two measurements of one axis, from points with noise of their own;
// where they agree each counts by its inverse variance, and a prismatic joint's line also counts the planes
// along it (a D-shaft's flat). Sampled as `bench/cloud_kinds.sh` does (0.5 % noise), seeds 1 to 5, the D-shaft's
// mean axis error, measured: 0.0054 degrees (0.0072 with the more certain side's fit alone and no flat; by
// seed 0.0058, 0.0040, 0.0040, 0.0044, 0.0088 against 0.0057, 0.0040, 0.0057, 0.0073, 0.0133).
TEST(CloudExtract, AxisFromBothSidesAndTheFlatAlongIt) {
  double sum = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    SCOPED_TRACE("dshaft seed " + std::to_string(seed));
    kx::synth::Scene s;
    const auto r = as_cloud_kinds("dshaft", seed, &s);
    expect_the_one_joint(s, r, 0.02);
    const auto c = kx::compare(s.truth, r.model, 0.1, 1e9);
    ASSERT_TRUE(c.joints.size() == 1 && c.joints[0].angle_deg.has_value());
    sum += *c.joints[0].angle_deg;
  }
  EXPECT_LT(sum / 5, 0.0063);
}

// A flat ring's outer rim read from a loop that runs on into a hole's rim (synth kind `chain`, seed 2: the
// hand's ring, radius 9.6): the rim's circle holds 30 % of the loop's points less one, so it is admitted by
// its sectors only, and those counted only where no loop gave a rim by its share; a smaller ring 37 mm
// along the axis (radius 5.1) did, and its axis was taken, 0.56 mm off the true one. Rims that bear by their
// sectors now compete with the rest: 0.098 mm.
// Through the command line as `bench/cloud_kinds.sh` runs it (the clouds written to PCD files in single
// precision and read back).
TEST(CloudExtract, RimBySectorsCompetesWithRimsByShare) {
  kxt::TempDir tmp;
  ASSERT_EQ(kxt::run_kinex({"synth", "chain", "--seed", "2", "-o", tmp.file("mesh")}).code, 0);
  const kx::Model truth = kx::model_from_json(kxt::read_text(tmp.file("mesh/truth.json")), "truth.json");
  char sigma[32];
  std::snprintf(sigma, sizeof sigma, "%.6g", cloud_kinds_sigma(truth));
  ASSERT_EQ(kxt::run_kinex({"sample", tmp.file("mesh"), "-o", tmp.file("cloud"), "--noise", sigma, "--seed", "2"}).code, 0);
  const auto ex = kxt::run_kinex({"extract", tmp.file("cloud"), "-o", tmp.file("cloud.json")});
  ASSERT_EQ(ex.code, 0) << ex.err;
  const kx::Model got = kx::model_from_json(kxt::read_text(tmp.file("cloud.json")), "cloud.json");
  const auto c = kx::compare(truth, got, 0.1, 1e9);
  const auto row = std::find_if(c.joints.begin(), c.joints.end(), [](const kx::JointComparison& x) { return x.name_a == "arm3__hand"; });
  ASSERT_NE(row, c.joints.end());
  ASSERT_TRUE(row->matched) << kx::joint_table(got);
  EXPECT_TRUE(row->types_agree);
  ASSERT_TRUE(row->angle_deg && row->offset);
  EXPECT_LT(*row->angle_deg, 0.1);
  EXPECT_LT(*row->offset, 0.2);
}

// Real assemblies sampled to clouds as bench/README.md's table does (50 000 points a part, noise 0.5 % of
// the smallest joint radius the mesh reads, seed 1, normals estimated on reading): every joint the mesh
// reads is read from the clouds with its type, within 0.2 degrees and twice the larger tolerance
// (`kinex compare` exit 0). The Koch arm's five horn rings (before: two of them on a screw hole's rim, 6.1
// and 0.54 mm off the axis), and the MGN12 carriage at `--tolerance 0.25` (before: the rail's sides, sparse
// strips of points, fell out of the reading, and a mounting hole's rim read as a flat ring whose turns are
// blocked, so the carriage came out rigid).
TEST(CloudExtractReal, ArmAndRailCloudsMatchTheirMeshes) {
  const std::string shared = kxt::shared_dir();
  if (shared.empty()) GTEST_SKIP() << "../shared absent";
  struct Case {
    const char* dir;
    const char* noise;
    std::vector<std::string> options;
  };
  for (const Case& k : {Case{"koch_low_cost_arm/urdf_assembled_zero_pose", "0.0303", {}},
                        Case{"nop_mgn12_rail_carriage", "0.0275", {"--tolerance", "0.25"}}}) {
    SCOPED_TRACE(k.dir);
    kxt::TempDir tmp;
    const std::string in = shared + "/data/real/" + k.dir;
    auto with = [&](std::vector<std::string> a) {
      a.insert(a.end(), k.options.begin(), k.options.end());
      return a;
    };
    ASSERT_EQ(kxt::run_kinex(with({"extract", in, "-o", tmp.file("mesh.json")})).code, 0);
    ASSERT_EQ(kxt::run_kinex({"sample", in, "-o", tmp.file("clouds"), "--noise", k.noise, "--seed", "1"}).code, 0);
    const auto ex = kxt::run_kinex(with({"extract", tmp.file("clouds"), "-o", tmp.file("cloud.json")}));
    ASSERT_EQ(ex.code, 0) << ex.err;
    const auto cmp = kxt::run_kinex({"compare", tmp.file("mesh.json"), tmp.file("cloud.json"), "--deg", "0.2"});
    EXPECT_EQ(cmp.code, 0) << cmp.out;
  }
}

// The measured noise comes back close to the sampler's (sigma per coordinate; the estimate is of the
// distance from the local plane, one coordinate's worth), and sets the tolerance. Without noise what is
// left is the surfaces' sag over a neighbourhood (about 0.01 mm at this spacing on a 5.6 mm tube).
TEST(CloudExtract, ToleranceFollowsSpacingAndNoise) {
  kx::synth::Options o;
  o.seed = 2;
  const auto s = kx::synth::make("cylindrical", o);
  kx::cloud::CloudStats clean, noisy;
  from_cloud(s, 20000, 0, &clean);
  const auto r = from_cloud(s, 20000, 0.01, &noisy);
  const double sigma = 0.01 * *s.truth.joints[0].radius;
  EXPECT_LT(clean.noise, 0.25 * sigma);
  EXPECT_NEAR(noisy.noise, sigma, 0.2 * sigma);
  EXPECT_GT(noisy.spacing, 0);
  EXPECT_DOUBLE_EQ(r.model.tolerance, kx::cloud::default_tolerance(noisy));
  EXPECT_DOUBLE_EQ(kx::cloud::default_tolerance(noisy), std::max(0.5 * noisy.spacing, 4 * noisy.noise));
}

// From the command line: sample, extract both, compare.
TEST(CloudExtract, SampleExtractCompareFromTheCli) {
  kxt::TempDir tmp;
  ASSERT_EQ(kxt::run_kinex({"synth", "revolute", "-o", tmp.file("mesh"), "--seed", "3"}).code, 0);
  ASSERT_EQ(kxt::run_kinex({"extract", tmp.file("mesh"), "-o", tmp.file("mesh.json"), "--backend", "cpu"}).code, 0);
  const auto sampled = kxt::run_kinex({"sample", tmp.file("mesh"), "-o", tmp.file("cloud"), "--points", "30000", "--noise", "0.01"});
  ASSERT_EQ(sampled.code, 0) << sampled.err;
  const auto ex = kxt::run_kinex({"extract", tmp.file("cloud"), "-o", tmp.file("cloud.json")});
  ASSERT_EQ(ex.code, 0) << ex.err;
  EXPECT_NE(ex.err.find("point spacing"), std::string::npos) << ex.err;
  const auto cmp = kxt::run_kinex({"compare", tmp.file("mesh.json"), tmp.file("cloud.json")});
  EXPECT_EQ(cmp.code, 0) << cmp.out << cmp.err;
  EXPECT_NE(cmp.out.find("revolute"), std::string::npos);
  EXPECT_NE(cmp.out.find("match:"), std::string::npos);
  // A 0-degree limit cannot be met by two independent readings: exit 5.
  EXPECT_EQ(kxt::run_kinex({"compare", tmp.file("mesh.json"), tmp.file("cloud.json"), "--deg", "0"}).code, 5);
  // URDF needs meshes.
  EXPECT_EQ(kxt::run_kinex({"extract", tmp.file("cloud"), "-o", tmp.file("x.urdf")}).code, 2);
  // A missing model is bad input.
  EXPECT_EQ(kxt::run_kinex({"compare", tmp.file("mesh.json"), tmp.file("none.json")}).code, 1);
}

}  // namespace

namespace {

// Bad input to the new commands: a clear message naming the file or flag, the documented exit code, and
// nothing written.
TEST(CloudExtract, SampleAndCompareRefuseBadInput) {
  kxt::TempDir tmp;
  ASSERT_EQ(kxt::run_kinex({"synth", "revolute", "-o", tmp.file("m")}).code, 0);
  auto r = kxt::run_kinex({"sample", tmp.file("none"), "-o", tmp.file("o")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(tmp.file("none") + ": no such file or folder"), std::string::npos) << r.err;
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--points", "0"}, {"--noise", "-1"}, {"--noise", "nan"}}) {
    std::vector<std::string> a{"sample", tmp.file("m"), "-o", tmp.file("o")};
    a.insert(a.end(), bad.begin(), bad.end());
    r = kxt::run_kinex(a);
    EXPECT_EQ(r.code, 2) << bad[0] << " " << bad[1];
    EXPECT_NE(r.err.find(bad[0]), std::string::npos) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "o"));
  kxt::write_text(tmp.file("empty.json"), "");
  kxt::write_text(tmp.file("trunc.json"), "{\"format\": \"kinex-model/1\", \"joints\": [");
  for (const char* f : {"empty.json", "trunc.json"}) {
    r = kxt::run_kinex({"compare", tmp.file(f), tmp.file(f)});
    EXPECT_EQ(r.code, 1) << f;
    EXPECT_NE(r.err.find(tmp.file(f) + ": not a valid kinex model"), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty());
  }
}

}  // namespace
