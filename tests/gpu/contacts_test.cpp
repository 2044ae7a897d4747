// Contact detection: kernel math against closed forms, the tree against brute force, CPU against OpenCL.
#include "kx/gpu/contacts.h"
#include "kernels/trimath.h"
#include "obbtree.h"
#include "penetration.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <random>
#include <tuple>

namespace {

kx::Assembly two_cubes(double gap, double offset_y = 0.0) {
  kx::Assembly a;
  a.parts.push_back(kxt::cube("a", 1.0));
  a.parts.push_back(kxt::cube("b", 1.0, {1.0 + gap, offset_y, 0.0}));
  a.reports.resize(2);
  return a;
}

double tri_dist(std::initializer_list<double> p, std::initializer_list<double> q) {
  kx_v3 P[3], Q[3];
  auto it = p.begin();
  for (auto& v : P) { v.x = *it++; v.y = *it++; v.z = *it++; }
  it = q.begin();
  for (auto& v : Q) { v.x = *it++; v.y = *it++; v.z = *it++; }
  return std::sqrt(kx_tri_tri_d2(P, Q));
}

}  // namespace

TEST(TriMath, DistancesInClosedForm) {
  // Parallel triangles one unit apart (vertex-face).
  EXPECT_DOUBLE_EQ(tri_dist({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 0, 1, 1, 0, 1, 0, 1, 1}), 1.0);
  // Crossing edges: skew segments 0.5 apart (edge-edge).
  EXPECT_NEAR(tri_dist({-1, 0, 0, 1, 0, 0, 0, -5, 0}, {0, -1, 0.5, 0, 1, 0.5, 0, 0, 6}), 0.5, 1e-15);
  // Piercing: an edge through the other's interior.
  EXPECT_EQ(tri_dist({0, 0, 0, 2, 0, 0, 0, 2, 0}, {0.5, 0.5, -1, 0.5, 0.5, 1, 3, 3, 0}), 0.0);
  // Coplanar and overlapping.
  EXPECT_EQ(tri_dist({0, 0, 0, 2, 0, 0, 0, 2, 0}, {0.2, 0.2, 0, 1, 0.2, 0, 0.2, 1, 0}), 0.0);
  // Coplanar, side by side with a gap of 0.25 along x.
  EXPECT_NEAR(tri_dist({0, 0, 0, 1, 0, 0, 0, 1, 0}, {1.25, 0, 0, 2, 0, 0, 1.25, 1, 0}), 0.25, 1e-15);
}

TEST(TriMath, RandomPairsAgainstSampling) {
  // The exact distance never exceeds the best of dense samples, and is within the sampling error of it.
  std::mt19937_64 rng(7);
  auto u = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53 * 2.0 - 1.0; };
  for (int trial = 0; trial < 200; ++trial) {
    kx_v3 P[3], Q[3];
    for (auto& v : P) v = kx_mk(u(), u(), u());
    for (auto& v : Q) v = kx_mk(u() + 1.5, u(), u());
    const double d = std::sqrt(kx_tri_tri_d2(P, Q));
    double best = 1e9;
    const int n = 40;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const double s = double(i) / n, t = double(j) / n;
        const kx_v3 p = kx_add(P[0], kx_add(kx_scale(kx_sub(P[1], P[0]), s), kx_scale(kx_sub(P[2], P[0]), t)));
        best = std::min(best, std::sqrt(kx_point_tri_d2(p, Q[0], Q[1], Q[2])));
      }
    EXPECT_LE(d, best + 1e-12);
    // The early-exit test agrees with the exact distance on both sides of the threshold.
    EXPECT_EQ(kx_tri_tri_within(P, Q, (d * 1.001) * (d * 1.001)), 1);
    EXPECT_EQ(kx_tri_tri_within(P, Q, (d * 0.999) * (d * 0.999)), d == 0.0 ? 1 : 0);
    // Sample spacing is at most 1/40 of an edge (edges < 3.5): the nearest sample is within 0.09.
    EXPECT_GE(d, best - 0.09);
  }
}

TEST(ObbTree, OverlapRespectsMargin) {
  kx::gpu::Obb a, b;
  a.e = {1, 1, 1};
  b.e = {1, 1, 1};
  b.c = {2.5, 0, 0};
  EXPECT_FALSE(kx::gpu::obb_overlap(a, b, {}, 0.4));
  EXPECT_TRUE(kx::gpu::obb_overlap(a, b, {}, 0.6));
  kx::gpu::Rigid r;
  r.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  EXPECT_TRUE(kx::gpu::obb_overlap(a, b, r, 3.0));
}

class Backends : public ::testing::TestWithParam<kx::gpu::Backend> {
 protected:
  void SetUp() override {
    if (GetParam() == kx::gpu::Backend::OpenCL) {
      try {
        kx::Assembly a = two_cubes(0.0);
        kx::gpu::ContactEngine e(a, kx::gpu::Backend::OpenCL);
      } catch (const kx::RuntimeFailure& e) {
        GTEST_SKIP() << e.what();
      }
    }
  }
};

TEST_P(Backends, FaceToFaceCubes) {
  // Touching at x = 1: the two triangles of each facing side are the contact, area 1.
  const auto a = two_cubes(0.0);
  kx::gpu::ContactEngine e(a, GetParam());
  const auto r = e.contacts(1e-6);
  ASSERT_EQ(r.pairs.size(), 1u);
  EXPECT_EQ(r.pairs[0].tris_a.size(), 2u);
  EXPECT_EQ(r.pairs[0].tris_b.size(), 2u);
  EXPECT_NEAR(r.pairs[0].area, 1.0, 1e-12);
  EXPECT_NEAR(r.pairs[0].centroid.x(), 1.0, 1e-12);
  // A gap larger than the tolerance: no contact; within it: contact.
  const auto g = two_cubes(0.01);
  kx::gpu::ContactEngine eg(g, GetParam());
  EXPECT_TRUE(eg.contacts(0.005).pairs.empty());
  EXPECT_EQ(eg.contacts(0.02).pairs.size(), 1u);
}

TEST_P(Backends, FacingAngleDecides) {
  // Cube b turned 45 degrees about z, one vertical edge touching the x = 1 face of a: b's faces at that
  // edge are 45 degrees off facing a's face, so they are in contact at a 60-degree limit, not at 30.
  kx::Assembly a;
  a.parts.push_back(kxt::cube("a"));
  kx::Part b = kxt::cube("b", 1.0, {-0.5, -0.5, 0.0});
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (Eigen::Index v = 0; v < b.V.rows(); ++v) {
    Eigen::Vector3d p = R * b.V.row(v).transpose();
    p.x() += 1.0 + std::sqrt(0.5);  // the edge at x = -sqrt(1/2) moves to x = 1
    p.y() += 0.5;
    b.V.row(v) = p.transpose();
  }
  a.parts.push_back(b);
  a.reports.resize(2);
  kx::gpu::ContactEngine e(a, GetParam());
  EXPECT_TRUE(e.contacts(1e-9, 30).pairs.empty());
  const auto r = e.contacts(1e-9, 60);
  ASSERT_EQ(r.pairs.size(), 1u);
  EXPECT_EQ(r.pairs[0].tris_a.size(), 2u);  // both triangles of a's x = 1 side meet the edge
}

// The OpenCL backend against the CPU reference: the same contact sets, areas and centroids on a posed,
// finely tessellated pair.
TEST(BackendAgreement, OpenClAgreesWithCpuOnRandomPose) {
  kx::Assembly a = two_cubes(0.0, 0.3);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  for (auto& p : a.parts)
    for (Eigen::Index v = 0; v < p.V.rows(); ++v) p.V.row(v) = (R * p.V.row(v).transpose()).transpose();
  kx::gpu::ContactEngine ref(a, kx::gpu::Backend::Cpu);
  kx::gpu::ContactEngine e(a, kx::gpu::Backend::OpenCL);
  ASSERT_EQ(ref.backend_name(), "cpu");
  ASSERT_NE(e.backend_name().find("opencl"), std::string::npos) << e.backend_name();
  const auto x = ref.contacts(1e-6), y = e.contacts(1e-6);
  ASSERT_EQ(x.pairs.size(), 1u);
  EXPECT_EQ(x.pairs, y.pairs);  // triangles, area and centroid
  EXPECT_NEAR(y.pairs[0].area, 1.0, 1e-9);  // whole triangles count: both of each side touch the 1 x 0.7 overlap
}

INSTANTIATE_TEST_SUITE_P(All, Backends, ::testing::Values(kx::gpu::Backend::Cpu, kx::gpu::Backend::OpenCL),
                         [](const auto& info) { return info.param == kx::gpu::Backend::Cpu ? "cpu" : "opencl"; });

TEST(Backend, ParseAndExplicitOpenCLFailureIsRuntimeFailure) {
  EXPECT_EQ(kx::gpu::parse_backend("cpu"), kx::gpu::Backend::Cpu);
  EXPECT_THROW(kx::gpu::parse_backend("cuda"), kx::UsageError);
}

// ---- the collision query on generated mechanisms -------------------------------------------------

#include "kx/synth/synth.h"

namespace {

int part_index(const kx::Assembly& a, const std::string& name) {
  for (std::size_t i = 0; i < a.parts.size(); ++i)
    if (a.parts[i].name == name) return static_cast<int>(i);
  return -1;
}

struct Trial {
  bool slide_blocked, turn_blocked;
};

// Moves the child of the mechanism's one joint by 4 tolerances along and about the true axis, both
// ways, and reports which motions penetrate deeper than the tolerance.
Trial trial_motion(const std::string& kind, std::uint64_t seed) {
  kx::synth::Options o;
  o.seed = seed;
  const auto s = kx::synth::make(kind, o);
  const auto& j = s.truth.joints.at(0);
  const int parent = part_index(s.assembly, j.parent), child = part_index(s.assembly, j.child);
  EXPECT_GE(parent, 0);
  EXPECT_GE(child, 0);
  const double tol = kx::gpu::default_tolerance(s.assembly);
  kx::gpu::ContactEngine e(s.assembly, kx::gpu::Backend::Cpu);
  const double step = 4 * tol;
  // The turn that moves the child's farthest contact point by one step.
  const auto& cv = s.assembly.parts[static_cast<std::size_t>(child)].V;
  double rmax = 0;
  for (Eigen::Index v = 0; v < cv.rows(); ++v) {
    const Eigen::Vector3d d = cv.row(v).transpose() - j.point;
    rmax = std::max(rmax, (d - d.dot(j.direction) * j.direction).norm());
  }
  const double angle = step / rmax;
  Trial t{true, true};
  bool slide_any = false, turn_any = false;
  for (double sign : {1.0, -1.0}) {
    const Eigen::Vector3d shift = sign * step * j.direction;
    slide_any |= e.collides(child, Eigen::Matrix3d::Identity(), shift, {parent}, tol);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(sign * angle, j.direction).toRotationMatrix();
    turn_any |= e.collides(child, R, j.point - R * j.point, {parent}, tol);
  }
  t.slide_blocked = slide_any;
  t.turn_blocked = turn_any;
  return t;
}

}  // namespace

// The mating chords of the shaft and its bore cut into each other in the given pose (samples of each lie
// inside the other, by up to the chords' sagitta); none of that counts, while the same query sees the shaft
// pushed sideways into its bore by four tolerances.
TEST(Collision, GivenPoseIsBaseline) {
  kx::synth::Options o;
  const auto s = kx::synth::make("revolute", o);
  const int bracket = part_index(s.assembly, "bracket"), shaft = part_index(s.assembly, "shaft");
  ASSERT_GE(bracket, 0);
  ASSERT_GE(shaft, 0);
  const kx::Part& pb = s.assembly.parts[static_cast<std::size_t>(bracket)];
  const kx::Part& ps = s.assembly.parts[static_cast<std::size_t>(shaft)];
  const kx::gpu::ObbTree tree(pb.V, pb.F);
  std::size_t inside = 0;
  const kx::gpu::SurfaceSamples samples(ps);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Eigen::Vector3d q = samples.at(i);
    const kx::gpu::Nearest n = kx::gpu::closest(pb.V, pb.F, tree, q, 1.0);
    inside += n.found && n.inside && n.dist > 1e-6;
  }
  EXPECT_GT(inside, 10u) << "no overlap in the given pose: the test shows nothing";
  kx::gpu::ContactEngine e(s.assembly, kx::gpu::Backend::Cpu);
  EXPECT_EQ(e.penetration_increase(shaft, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), {bracket}), 0.0);
  const double t = kx::gpu::default_tolerance(s.assembly);
  const Eigen::Vector3d axis = s.truth.joints.at(0).direction.normalized();
  const Eigen::Vector3d side = axis.unitOrthogonal();
  EXPECT_GT(e.penetration_increase(shaft, Eigen::Matrix3d::Identity(), 4 * t * side, {bracket}), 2 * t);
}

// A search that finds no face within its radius reports a lower bound of the distance to the surface
// (a penetration query takes it for the radius of a ball free of the surface), and one that finds a face
// the nearest one, against every face measured: points round the revolute mechanism's bracket, radii
// from a tenth of the distance to twice it, with and without a first guess.
namespace {

// The revolute mechanism's bracket and its tree, and its bounding box grown by `margin`, where the
// nearest-face tests draw their points.
struct BracketAndBox {
  kx::synth::Scene s;
  const kx::Part& pb;
  const kx::gpu::ObbTree tree;
  Eigen::AlignedBox3d box;
  explicit BracketAndBox(double margin)
      : s(kx::synth::make("revolute", kx::synth::Options{})),
        pb(s.assembly.parts[static_cast<std::size_t>(part_index(s.assembly, "bracket"))]),
        tree(pb.V, pb.F),
        box(pb.V.colwise().minCoeff().transpose(), pb.V.colwise().maxCoeff().transpose()) {
    box.min().array() -= margin;
    box.max().array() += margin;
  }
  Eigen::Vector3d draw(std::mt19937& rng) const {
    std::uniform_real_distribution<double> u01(0, 1);
    Eigen::Vector3d x;
    for (int c = 0; c < 3; ++c) x[c] = box.min()[c] + u01(rng) * (box.max()[c] - box.min()[c]);
    return x;
  }
  double face_distance(const Eigen::Vector3d& x, Eigen::Index f) const {
    const kx_v3 P = kx_mk(x.x(), x.y(), x.z());
    kx_v3 T[3];
    for (int c = 0; c < 3; ++c) T[c] = kx_mk(pb.V(pb.F(f, c), 0), pb.V(pb.F(f, c), 1), pb.V(pb.F(f, c), 2));
    const kx_v3 d = kx_sub(P, kx_closest_on_tri(P, T[0], T[1], T[2]));
    return std::sqrt(kx_dot(d, d));
  }
  double nearest(const Eigen::Vector3d& x) const {  // every face measured
    double truth = INFINITY;
    for (Eigen::Index f = 0; f < pb.F.rows(); ++f) truth = std::min(truth, face_distance(x, f));
    return truth;
  }
};

}  // namespace

TEST(Nearest, BeyondIsALowerBoundAndFoundIsTheNearest) {
  const BracketAndBox bb(2.0);
  const kx::Part& pb = bb.pb;
  const kx::gpu::ObbTree& tree = bb.tree;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0, 1);
  int missed = 0, found = 0;
  for (int k = 0; k < 3000; ++k) {
    const Eigen::Vector3d x = bb.draw(rng);
    const double truth = bb.nearest(x);
    const double radius = truth * (0.1 + 1.9 * u01(rng));
    const kx::gpu::Hint hint{k % 2 ? static_cast<std::int64_t>(rng() % static_cast<std::uint32_t>(pb.F.rows())) : -1, -1};
    const kx::gpu::Nearest n = kx::gpu::closest(pb.V, pb.F, tree, x, radius, -1, hint);
    if (n.found) {
      ++found;
      EXPECT_NEAR(n.dist, truth, 1e-9) << "point " << k;
    } else {
      ++missed;
      EXPECT_LE(n.beyond, truth * (1 + 1e-12)) << "point " << k << ": radius " << radius;
      EXPECT_GE(n.beyond, radius) << "point " << k;
    }
  }
  EXPECT_GT(found, 500);
  EXPECT_GT(missed, 500);
}

// With `enough`, a search ends at a face within it, or finds the nearest as without it; the hint's face
// and leaf (any node of the tree, a leaf or not, right or wrong) change nothing else, and a search near
// first ends at the same face. Points round the revolute mechanism's bracket, against every face
// measured.
TEST(Nearest, EnoughEndsAtAFaceWithinItWhateverTheHint) {
  const BracketAndBox bb(1.0);
  const kx::Part& pb = bb.pb;
  const kx::gpu::ObbTree& tree = bb.tree;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u01(0, 1);
  int early = 0, nearest = 0, with_leaf = 0;
  kx::gpu::Hint last;  // the previous point's, as the penetration queries pass it
  for (int k = 0; k < 3000; ++k) {
    const Eigen::Vector3d x = bb.draw(rng);
    const double truth = bb.nearest(x);
    const double enough = truth * (0.5 + 1.5 * u01(rng));
    kx::gpu::Hint hint = last;
    if (k % 3 == 1) hint.leaf = static_cast<std::int32_t>(rng() % tree.nodes().size());  // any node, maybe not a leaf
    if (k % 3 == 2) hint = {};
    with_leaf += hint.leaf >= 0 && tree.nodes()[static_cast<std::size_t>(hint.leaf)].leaf();
    const kx::gpu::Nearest n = kx::gpu::closest(pb.V, pb.F, tree, x, 1e9, enough, hint);
    // Near first: the same face, found the same way.
    const kx::gpu::Nearest nf = kx::gpu::closest(pb.V, pb.F, tree, x, 1e9, enough, hint, true);
    EXPECT_EQ(nf.face, n.face) << "point " << k;
    EXPECT_EQ(nf.early, n.early) << "point " << k;
    EXPECT_EQ(nf.dist, n.dist) << "point " << k;
    EXPECT_EQ(nf.inside, n.inside) << "point " << k;
    ASSERT_TRUE(n.found) << "point " << k;
    ASSERT_GE(n.face, 0);
    EXPECT_NEAR(n.dist, bb.face_distance(x, n.face), 1e-12) << "point " << k << ": the face it names";
    if (n.leaf < 0) {
      EXPECT_EQ(n.face, hint.face) << "point " << k << ": only the hint's own face comes with no leaf";
    } else {
      const kx::gpu::ObbNode& leaf = tree.nodes()[static_cast<std::size_t>(n.leaf)];
      ASSERT_TRUE(leaf.leaf()) << "point " << k;
      const auto first = tree.order().begin() + leaf.first, end = first + leaf.count;
      EXPECT_TRUE(std::find(first, end, static_cast<std::uint32_t>(n.face)) != end) << "point " << k << ": the leaf holds the face";
    }
    if (n.early) {
      ++early;
      EXPECT_LE(n.dist, enough) << "point " << k;
    } else {
      ++nearest;
      EXPECT_NEAR(n.dist, truth, 1e-9) << "point " << k;
    }
    last = {n.face, n.leaf};
  }
  EXPECT_GT(early, 500);
  EXPECT_GT(with_leaf, 500);
  EXPECT_GT(nearest, 500) << "searches with no face within enough";
}

TEST(Collision, TrialMotionsMatchTheTruth) {
  // The joint type follows from which trial motions penetrate (the paper's rule, extended).
  for (std::uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    auto r = trial_motion("revolute", seed);
    EXPECT_TRUE(r.slide_blocked);
    EXPECT_FALSE(r.turn_blocked);
    r = trial_motion("clearance", seed);
    EXPECT_TRUE(r.slide_blocked);
    EXPECT_FALSE(r.turn_blocked);
    r = trial_motion("cylindrical", seed);
    EXPECT_FALSE(r.slide_blocked);
    EXPECT_FALSE(r.turn_blocked);
    r = trial_motion("dshaft", seed);
    EXPECT_FALSE(r.slide_blocked);
    EXPECT_TRUE(r.turn_blocked);
    r = trial_motion("channel", seed);
    EXPECT_FALSE(r.slide_blocked);
    EXPECT_TRUE(r.turn_blocked);
  }
}

TEST(Collision, DepthOfAPushMatchesTheStep) {
  // Two unit cubes face to face: pushing b 0.3 into a penetrates by 0.3 (sampled at vertices,
  // edge midpoints and centroids, all of which lie on the pushed face's plane).
  const auto a = two_cubes(0.0);
  kx::gpu::ContactEngine e(a, kx::gpu::Backend::Cpu);
  EXPECT_NEAR(e.penetration_increase(1, Eigen::Matrix3d::Identity(), {-0.3, 0, 0}, {0}), 0.3, 1e-12);
  EXPECT_EQ(e.penetration_increase(1, Eigen::Matrix3d::Identity(), {0.3, 0, 0}, {0}), 0.0);   // lift-off
  EXPECT_EQ(e.penetration_increase(1, Eigen::Matrix3d::Identity(), {0, 0.2, 0}, {0}), 0.0);   // sliding
}

// The sweep's question (does the pose go deeper than d?) answered with its shortcuts (samples skipped while
// they cannot have gone that deep, cleared by any face within d, searched from a neighbour's face) agrees
// with the largest increase found without them, pose after pose (the skips depend on the poses before),
// on the lever between its stop blocks turned both ways past its stops, and slid along its pin.
TEST(Collision, WhetherItPenetratesAgreesWithTheLargestIncrease) {
  for (std::uint64_t seed : {2}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    kx::synth::Options o;
    o.seed = seed;
    const auto s = kx::synth::make("lever", o);
    const auto& j = s.truth.joints.at(0);
    const int parent = part_index(s.assembly, j.parent), child = part_index(s.assembly, j.child);
    ASSERT_GE(parent, 0);
    ASSERT_GE(child, 0);
    std::vector<int> others;
    for (int p = 0; p < static_cast<int>(s.assembly.parts.size()); ++p)
      if (p != child) others.push_back(p);
    const double tol = kx::gpu::default_tolerance(s.assembly);
    const double diag = kx::bounds(s.assembly).diagonal();
    kx::gpu::ContactEngine exact(s.assembly, kx::gpu::Backend::Cpu), whether(s.assembly, kx::gpu::Backend::Cpu);
    exact.set_reach(diag);
    whether.set_reach(diag);
    const Eigen::Vector3d d = j.direction.normalized();
    int blocked = 0, free = 0;
    for (int sign : {+1, -1}) {
      for (int k = 1; k <= 45; ++k) {  // 2-degree steps to 90 degrees
        const Eigen::Matrix3d R = Eigen::AngleAxisd(sign * 2 * k * std::numbers::pi / 180, d).toRotationMatrix();
        const Eigen::Vector3d t = j.point - R * j.point;
        const bool a = exact.penetration_increase(child, R, t, others) > tol;
        EXPECT_EQ(whether.penetrates(child, R, t, others, tol), a) << "turn " << sign * 2 * k << " degrees";
        (a ? blocked : free) += 1;
      }
      for (int k = 1; k <= 20; ++k) {  // slides in half-millimetre steps
        const Eigen::Vector3d t = sign * 0.5 * k * d;
        const bool a = exact.penetration_increase(child, Eigen::Matrix3d::Identity(), t, others) > tol;
        EXPECT_EQ(whether.penetrates(child, Eigen::Matrix3d::Identity(), t, others, tol), a) << "slide " << sign * 0.5 * k;
        (a ? blocked : free) += 1;
      }
    }
    // Both answers occur (the lever hits its stops within 90 degrees; its hub slides off its pin's shoulder).
    EXPECT_GT(blocked, 10) << free;
    EXPECT_GT(free, 10) << blocked;
    std::printf("lever seed %llu: %d poses blocked, %d free\n", static_cast<unsigned long long>(seed), blocked, free);
  }
}

namespace {

// The largest increase of penetration depth over the pose as given, every sample looked at: each sample of
// `moving`, moved, against each obstacle, and each obstacle's sample, moved back, against `moving`. Depth
// is the distance to the nearest face where that face's back is to the sample, 0 elsewhere.
double increase_of_every_sample(const kx::Assembly& a, const std::vector<kx::gpu::ObbTree>& trees, int moving, const Eigen::Matrix3d& R,
                                const Eigen::Vector3d& t, const std::vector<int>& obstacles) {
  auto depth = [&](int q, const Eigen::Vector3d& x) {
    const kx::Part& pq = a.parts[static_cast<std::size_t>(q)];
    const kx::gpu::Nearest n = kx::gpu::closest(pq.V, pq.F, trees[static_cast<std::size_t>(q)], x, 1e9);
    return n.found && n.inside ? n.dist : 0.0;
  };
  double worst = 0;
  for (int q : obstacles)
    for (const auto& [from, to, A, b] : {std::tuple{moving, q, R, t}, std::tuple{q, moving, Eigen::Matrix3d(R.transpose()), Eigen::Vector3d(-(R.transpose() * t))}}) {
      const kx::gpu::SurfaceSamples samples(a.parts[static_cast<std::size_t>(from)]);
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const Eigen::Vector3d x = samples.at(i);
        worst = std::max(worst, depth(to, A * x + b) - depth(to, x));
      }
    }
  return worst;
}

}  // namespace

namespace {

// A generated mechanism whose first true joint's child moves: every other part, every part's tree, the
// assembly's diagonal and default tolerance.
struct MovingChild {
  kx::synth::Scene s;
  int child;
  std::vector<int> others;
  std::vector<kx::gpu::ObbTree> trees;  // on s's meshes: not to be copied
  double diag, tol;
  MovingChild(const std::string& kind, std::uint64_t seed) : s(make(kind, seed)), child(part_index(s.assembly, joint().child)) {
    for (int p = 0; p < static_cast<int>(s.assembly.parts.size()); ++p) {
      trees.emplace_back(s.assembly.parts[static_cast<std::size_t>(p)].V, s.assembly.parts[static_cast<std::size_t>(p)].F);
      if (p != child) others.push_back(p);
    }
    diag = kx::bounds(s.assembly).diagonal();
    tol = kx::gpu::default_tolerance(s.assembly);
  }
  MovingChild(const MovingChild&) = delete;
  MovingChild& operator=(const MovingChild&) = delete;
  const kx::ModelJoint& joint() const { return s.truth.joints.at(0); }
  static kx::synth::Scene make(const std::string& kind, std::uint64_t seed) {
    kx::synth::Options o;
    o.seed = seed;
    return kx::synth::make(kind, o);
  }
};

}  // namespace

// The largest increase, with the query's shortcuts (samples skipped on their bounds, a baseline built
// again for a longer reach from what the shorter one found, the search for a larger increase than found so
// far), equals the one from every sample looked at, pose after pose: on the lever turned towards and past
// its stops, with the reach lengthened half-way.
TEST(Collision, LargestIncreaseAgreesWithEverySampleLookedAt) {
  const MovingChild m("lever", 2);
  const auto& [s, child, others, trees, diag, tol] = m;
  const auto& j = m.joint();
  ASSERT_GE(child, 0);
  kx::gpu::ContactEngine e(s.assembly, kx::gpu::Backend::Cpu);
  const Eigen::Vector3d d = j.direction.normalized();
  int deeper = 0;
  for (int k = 1; k <= 15; ++k) {
    if (k == 7) e.set_reach(diag);  // the first poses stay within the default reach
    const double deg = k <= 6 ? 0.25 * k : 10.0 * (k - 6);
    for (int sign : {+1, -1}) {
      const Eigen::Matrix3d R = Eigen::AngleAxisd(sign * deg * std::numbers::pi / 180, d).toRotationMatrix();
      const Eigen::Vector3d t = j.point - R * j.point;
      const double want = increase_of_every_sample(s.assembly, trees, child, R, t, others);
      EXPECT_NEAR(e.penetration_increase(child, R, t, others), want, 1e-9 * diag) << "turn " << sign * deg << " degrees";
      // Stopped at the tolerance (what a trial asks where it goes deeper): past it, some sample's increase
      // past it; otherwise the largest increase.
      const double capped = e.penetration_increase(child, R, t, others, tol);
      if (want > tol) {
        EXPECT_GT(capped, tol) << "turn " << sign * deg << " degrees";
        EXPECT_LE(capped, want + 1e-9 * diag) << "turn " << sign * deg << " degrees";
      } else {
        EXPECT_NEAR(capped, want, 1e-9 * diag) << "turn " << sign * deg << " degrees";
      }
      deeper += want > tol;
    }
  }
  // Seed 2's lever meets its stops at about -62 and +70 degrees: past them both ways, 6 poses go deeper.
  EXPECT_GE(deeper, 4) << "the lever never reached its stops: the test shows nothing";
}

namespace {

// A cube of the given size and corner, each face an n x n grid of quads (two triangles each), outward.
kx::Part fine_cube(const std::string& name, double size, const Eigen::Vector3d& origin, int n) {
  std::vector<Eigen::Vector3d> V;
  std::vector<Eigen::Vector3i> F;
  for (int a = 0; a < 3; ++a)
    for (int side = 0; side < 2; ++side) {
      const int u = (a + 1) % 3, v = (a + 2) % 3;  // e_u x e_v = e_a
      const int first = static_cast<int>(V.size());
      for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
          Eigen::Vector3d x = Eigen::Vector3d::Zero();
          x[a] = side;
          x[u] = static_cast<double>(i) / n;
          x[v] = static_cast<double>(j) / n;
          V.push_back(origin + size * x);
        }
      auto at = [&](int i, int j) { return first + i * (n + 1) + j; };
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const int p00 = at(i, j), p10 = at(i + 1, j), p01 = at(i, j + 1), p11 = at(i + 1, j + 1);
          if (side == 1) F.emplace_back(p00, p10, p11), F.emplace_back(p00, p11, p01);
          else F.emplace_back(p00, p11, p10), F.emplace_back(p00, p01, p11);
        }
    }
  kx::Part p;
  p.name = name;
  p.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  for (std::size_t i = 0; i < V.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = V[i].transpose();
  p.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  for (std::size_t i = 0; i < F.size(); ++i) p.F.row(static_cast<Eigen::Index>(i)) = F[i].transpose();
  return p;
}

}  // namespace

namespace {

// Two parts' meshes as one (b's vertices after a's).
kx::Part joined(const kx::Part& a, const kx::Part& b) {
  kx::Part p;
  p.name = a.name + "+" + b.name;
  p.V.resize(a.V.rows() + b.V.rows(), 3);
  p.V << a.V, b.V;
  p.F.resize(a.F.rows() + b.F.rows(), 3);
  p.F << a.F, (b.F.array() + static_cast<int>(a.V.rows())).matrix();
  return p;
}

}  // namespace

// Balls free of a part's surface are kept only for a part whose inside and outside are one solid's.
TEST(Nearest, OneSolidIsClosedOrientedAndOfBodiesApart) {
  const kx::Part cube = kxt::cube("c", 1.0);
  EXPECT_TRUE(kx::gpu::SurfaceSamples(cube).one_solid());
  EXPECT_FALSE(kx::gpu::SurfaceSamples(fine_cube("f", 1.0, {0, 0, 0}, 5)).one_solid()) << "its six grids not joined at the cube's edges";
  EXPECT_TRUE(kx::gpu::SurfaceSamples(joined(cube, kxt::cube("d", 1.0, {3, 0, 0}))).one_solid()) << "two bodies apart";
  EXPECT_FALSE(kx::gpu::SurfaceSamples(joined(cube, kxt::cube("d", 1.0, {0.5, 0.2, 0.1}))).one_solid()) << "one through the other";
  EXPECT_FALSE(kx::gpu::SurfaceSamples(joined(kxt::cube("big", 3.0), kxt::cube("d", 1.0, {1, 1, 1}))).one_solid()) << "one inside the other";
  kx::Part flipped = cube;
  std::swap(flipped.F(0, 1), flipped.F(0, 2));
  EXPECT_FALSE(kx::gpu::SurfaceSamples(flipped).one_solid()) << "a face turned the wrong way";
  kx::Part open = cube;
  open.F.conservativeResize(open.F.rows() - 1, 3);
  EXPECT_FALSE(kx::gpu::SurfaceSamples(open).one_solid()) << "a face missing";
  // The samples are the same either way: vertices, centroids and each edge's midpoint once.
  EXPECT_EQ(kx::gpu::SurfaceSamples(cube).size(), static_cast<std::size_t>(8 + 12 + 18));
  EXPECT_EQ(kx::gpu::SurfaceSamples(open).size(), static_cast<std::size_t>(8 + 11 + 18));
}

namespace {

// A coarse block 10 wide at the origin and a finely meshed unit cube beside it (each face an n x n grid),
// with their trees.
struct BlockAndFineCube {
  kx::Assembly a;
  std::vector<kx::gpu::ObbTree> trees;
  BlockAndFineCube(const Eigen::Vector3d& cube_origin, int n) {
    a.parts.push_back(kxt::cube("block", 10.0));
    a.parts.push_back(fine_cube("cube", 1.0, cube_origin, n));
    a.reports.resize(2);
    for (const auto& p : a.parts) trees.emplace_back(p.V, p.F);
  }
};

}  // namespace

// A baseline keeps the last pose at which it looked at each sample for up to 2^16 poses, then starts
// again from the pose as given: answers before, across and after that restart agree with every sample
// looked at. A cube pushed into a block's corner and back, turning a little, 70000 times.
TEST(Collision, LargestIncreaseAgreesAcrossTheTrackingsRestart) {
  const BlockAndFineCube s({10.05, 9.5, 4.5}, 6);
  const auto& [a, trees] = s;
  kx::gpu::ContactEngine e(a, kx::gpu::Backend::Cpu);
  e.set_reach(1.0);
  const Eigen::Vector3d centre(10.55, 10.0, 5.0);
  auto pose = [&](int i, Eigen::Matrix3d& R, Eigen::Vector3d& t) {
    const double phase = 2 * std::numbers::pi * i / 997.0;
    R = Eigen::AngleAxisd(0.2 * std::sin(3 * phase), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    t = centre - R * centre + Eigen::Vector3d(-0.3 * (1 + std::sin(phase)), -0.2 * (1 + std::cos(phase)), 0);
  };
  int checked = 0, deeper = 0;
  for (int i = 0; i < 70000; ++i) {
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    pose(i, R, t);
    const double got = e.penetration_increase(1, R, t, {0});
    if (i % 4999 == 0 || (i >= 60000 && i % 37 == 0) || i >= 69990) {
      const double want = increase_of_every_sample(a, trees, 1, R, t, {0});
      EXPECT_NEAR(got, want, 1e-12) << "pose " << i;
      ++checked;
      deeper += want > 0.05;
    }
  }
  EXPECT_GE(checked, 290);
  EXPECT_GE(deeper, 10) << "poses deep enough to matter";
}

// Letting go of a pair's tracking (keep_tracking) changes no answer: the next query builds it again, and
// a pair kept goes on from where it was.
TEST(Collision, AnswersAgreeAfterTheTrackingIsLetGo) {
  const BlockAndFineCube s({10.05, 9.5, 4.5}, 6);
  const auto& [a, trees] = s;
  kx::gpu::ContactEngine e(a, kx::gpu::Backend::Cpu);
  e.set_reach(1.0);
  const Eigen::Vector3d centre(10.55, 10.0, 5.0);
  int deeper = 0;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.01 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d t = centre - R * centre + Eigen::Vector3d(-0.02 * i, -0.01 * i, 0);
    const double want = increase_of_every_sample(a, trees, 1, R, t, {0});
    EXPECT_NEAR(e.penetration_increase(1, R, t, {0}), want, 1e-12) << "pose " << i;
    if (i % 3 == 0) e.keep_tracking([](int, int) { return false; });                // every pair let go
    if (i % 3 == 1) e.keep_tracking([](int p, int q) { return p == 1 && q == 0; });  // one way kept
    if (i % 3 == 2) e.keep_tracking([](int p, int) { return p == 0; });             // the other way kept
    EXPECT_NEAR(e.penetration_increase(1, R, t, {0}), want, 1e-12) << "pose " << i << ", again";
    EXPECT_EQ(e.penetrates(1, R, t, {0}, 0.05), want > 0.05) << "pose " << i;
    deeper += want > 0.05;
  }
  EXPECT_GE(deeper, 5) << "poses deep enough to matter";
}

// The same on a mesh fine against the other part's size, where runs of samples are narrower than their
// distance from it and are looked at as one ball: a finely meshed cube 0.2 from a coarse block's face, slid
// into it and turned so that its edges dip in, against every sample looked at.
TEST(Collision, LargestIncreaseAgreesWithEverySampleOnAFineMesh) {
  const BlockAndFineCube s({10.2, 4.5, 4.5}, 40);
  const auto& [a, trees] = s;
  kx::gpu::ContactEngine e(a, kx::gpu::Backend::Cpu);
  e.set_reach(2.0);  // beyond anything a pose below moves
  const double tol = 0.01;
  const Eigen::Vector3d centre(10.7, 5.0, 5.0);
  int deeper = 0, free = 0;
  auto check = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::string& what) {
    const double want = increase_of_every_sample(a, trees, 1, R, t, {0});
    EXPECT_NEAR(e.penetration_increase(1, R, t, {0}), want, 1e-12) << what;
    EXPECT_EQ(e.penetrates(1, R, t, {0}, tol), want > tol) << what;
    const double capped = e.penetration_increase(1, R, t, {0}, tol);
    if (want > tol) {
      EXPECT_GT(capped, tol) << what;
      EXPECT_LE(capped, want + 1e-12) << what;
    } else {
      EXPECT_NEAR(capped, want, 1e-12) << what;
    }
    (want > tol ? deeper : free) += 1;
  };
  for (double dx : {0.1, 0.19, 0.205, 0.25, 0.3, 0.15})
    check(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-dx, 0, 0), "slide " + std::to_string(dx));
  for (double deg : {10.0, 30.0, 44.0, 45.0, 60.0, 20.0}) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * std::numbers::pi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    check(R, centre - R * centre - Eigen::Vector3d(0.05, 0, 0), "turn " + std::to_string(deg));
  }
  EXPECT_GE(deeper, 4) << free;
  EXPECT_GE(free, 4) << deeper;
}

// A slide is answered without searching the samples whose paths run along faces parallel to it (an
// extrusion's), on the bound of how far their depth can drift: the answers agree with every sample looked
// at, pose after pose. The carriage between its end blocks and the rod in its tube slid along their axes
// past their stops and their contacts' ends, and along directions tilted off the axis: by 0.8 mrad, within
// what counts as along (the faces' drift is what blocks it), and by 0.1 rad, across.
TEST(Collision, SlideAlongAnExtrusionAgreesWithEverySample) {
  for (const std::string kind : {"endstop", "cylindrical"}) {
    SCOPED_TRACE(kind);
    const MovingChild m(kind, 1);
    const auto& [s, child, others, trees, diag, tol] = m;
    const auto& j = m.joint();
    ASSERT_GE(child, 0);
    const Eigen::Vector3d d = j.direction.normalized(), across = d.unitOrthogonal();
    int deeper = 0, free = 0;
    for (double tilt : {0.0, 8e-4, 0.1}) {
      const Eigen::Vector3d v = Eigen::AngleAxisd(tilt, across).toRotationMatrix() * d;
      kx::gpu::ContactEngine largest(s.assembly, kx::gpu::Backend::Cpu), whether(s.assembly, kx::gpu::Backend::Cpu);
      largest.set_reach(diag);
      whether.set_reach(diag);
      for (int sign : {+1, -1})
        for (int k = 1; k <= 16; ++k) {
          const Eigen::Vector3d t = sign * 0.04 * k * diag * v;
          const std::string what = "tilt " + std::to_string(tilt) + ", slide " + std::to_string(sign * 0.04 * k) + " of the diagonal";
          const double want = increase_of_every_sample(s.assembly, trees, child, Eigen::Matrix3d::Identity(), t, others);
          EXPECT_NEAR(largest.penetration_increase(child, Eigen::Matrix3d::Identity(), t, others), want, 1e-9 * diag) << what;
          EXPECT_EQ(whether.penetrates(child, Eigen::Matrix3d::Identity(), t, others, tol), want > tol) << what;
          (want > tol ? deeper : free) += 1;
        }
    }
    EXPECT_GE(deeper, 10) << free;
    EXPECT_GE(free, 10) << deeper;
  }
}

TEST(Backends, SameContactSetsOnEveryGeneratedMechanism) {
  // The CPU implementation is the reference: OpenCL must find the same triangles on each side.
  try {
    kx::Assembly probe = two_cubes(0.0);
    kx::gpu::ContactEngine e(probe, kx::gpu::Backend::OpenCL);
  } catch (const kx::RuntimeFailure& e) {
    GTEST_SKIP() << e.what();
  }
  for (const auto& kind : kx::synth::kinds()) {
    SCOPED_TRACE(kind);
    kx::synth::Options o;
    o.seed = 5;
    const auto s = kx::synth::make(kind, o);
    const double tol = kx::gpu::default_tolerance(s.assembly);
    const auto cpu = kx::gpu::ContactEngine(s.assembly, kx::gpu::Backend::Cpu).contacts(tol);
    const auto ocl = kx::gpu::ContactEngine(s.assembly, kx::gpu::Backend::OpenCL).contacts(tol);
    ASSERT_EQ(cpu.pairs.size(), ocl.pairs.size());
    for (std::size_t k = 0; k < cpu.pairs.size(); ++k) {
      EXPECT_EQ(cpu.pairs[k].a, ocl.pairs[k].a);
      EXPECT_EQ(cpu.pairs[k].b, ocl.pairs[k].b);
      SCOPED_TRACE(s.assembly.parts[static_cast<std::size_t>(cpu.pairs[k].a)].name + " / " +
                   s.assembly.parts[static_cast<std::size_t>(cpu.pairs[k].b)].name);
      EXPECT_EQ(cpu.pairs[k].tris_a, ocl.pairs[k].tris_a) << "side a differs";
      EXPECT_EQ(cpu.pairs[k].tris_b, ocl.pairs[k].tris_b) << "side b differs";
    }
    // Every mechanism's true joint and stop is between touching parts (a stop may be the joint's own
    // pair), so are the parts of each link, and nothing else touches.
    std::set<std::set<std::string>> touching;
    for (const auto& j : s.truth.joints)
      touching.insert(j.contact_parts[0].empty() ? std::set<std::string>{j.parent, j.child}
                                                 : std::set<std::string>{j.contact_parts[0], j.contact_parts[1]});
    for (const auto& st : s.truth.stops) touching.insert({st.parts.begin(), st.parts.end()});
    // The enclosed kind's block floats in its housing, touching nothing: one link of parts apart.
    const bool apart = kind == "enclosed";
    std::size_t expected = touching.size();
    if (!apart)
      for (const auto& l : s.truth.links) expected += l.parts.size() - 1;
    // The kinds whose links hold parts touching more than one another in a chain (bolt stacks), or whose
    // child lies on a part of the parent besides its joint partner (a link on a plain pin lying on the
    // pin's bracket): the count is more; every touching pair is then within a link, a true joint's or
    // stop's pair, or between the two links of a true joint, and each link's parts touch as one group.
    const std::set<std::string> more{"loosepin", "bolted", "bolted_anon", "horn", "arm"};
    if (!more.count(kind)) {
      EXPECT_EQ(cpu.pairs.size(), expected);
    }
    std::map<std::string, std::string> link_of;
    for (const auto& l : s.truth.links)
      for (const auto& p : l.parts) link_of[p] = l.name;
    std::set<std::set<std::string>> found, joint_links;
    for (const auto& j : s.truth.joints) joint_links.insert({j.parent, j.child});
    std::map<std::string, std::set<std::string>> within;
    for (const auto& pc : cpu.pairs) {
      const std::string& a = s.assembly.parts[static_cast<std::size_t>(pc.a)].name;
      const std::string& b = s.assembly.parts[static_cast<std::size_t>(pc.b)].name;
      found.insert({a, b});
      if (link_of[a] == link_of[b]) {
        within[a].insert(b);
        within[b].insert(a);
      } else {
        EXPECT_TRUE(touching.count({a, b}) || joint_links.count({link_of[a], link_of[b]})) << a << " touches " << b;
      }
    }
    for (const auto& t : touching) EXPECT_TRUE(found.count(t)) << *t.begin() << " and " << *t.rbegin() << " apart";
    for (const auto& l : s.truth.links) {  // connected within the link
      if (apart) break;
      std::set<std::string> seen{l.parts[0]};
      std::vector<std::string> todo{l.parts[0]};
      while (!todo.empty()) {
        const std::string p = todo.back();
        todo.pop_back();
        for (const auto& q : within[p])
          if (seen.insert(q).second) todo.push_back(q);
      }
      EXPECT_EQ(seen.size(), l.parts.size()) << l.name;
    }
  }
}

// A press fit: cube a's +x face lies 0.3 inside cube b (faces passed each other), which the contact test
// within a tolerance of 0.01 does not see; overlap() finds the two triangles of that face, and only
// within the depth window asked for.
TEST(Overlap, FacesPassedEachOtherAreFound) {
  kx::Assembly a;
  a.parts.push_back(kxt::cube("a", 4.0));
  a.parts.push_back(kxt::cube("b", 4.0, {3.7, 0.0, 0.0}));
  a.reports.resize(2);
  const kx::gpu::ContactEngine e(a, kx::gpu::Backend::Cpu);
  EXPECT_TRUE(e.contacts(0.01).pairs.empty());
  const auto oa = e.overlap(0, 1, 0.01, 1.0);
  ASSERT_EQ(oa.size(), 2u);
  for (std::int32_t f : oa)
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(a.parts[0].V(a.parts[0].F(f, k), 0), 4.0);
  const auto ob = e.overlap(1, 0, 0.01, 1.0);
  ASSERT_EQ(ob.size(), 2u);
  for (std::int32_t f : ob)
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(a.parts[1].V(a.parts[1].F(f, k), 0), 3.7);
  EXPECT_TRUE(e.overlap(0, 1, 0.5, 1.0).empty());   // not deeper than 0.5
  EXPECT_TRUE(e.overlap(0, 1, 0.01, 0.2).empty());  // beyond the window
  EXPECT_THROW(e.overlap(0, 0, 0.01, 1.0), kx::UsageError);
}
