#include "kx/core/morton.h"
#include "kx/core/parallel.h"
#include "kx/gpu/contacts.h"

#include "backend.h"
#include "obbtree.h"
#include "penetration.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <thread>
#include <numbers>

namespace kx::gpu {

Backend parse_backend(const std::string& s) {
  if (s == "auto") return Backend::Auto;
  if (s == "opencl") return Backend::OpenCL;
  if (s == "cpu") return Backend::Cpu;
  throw UsageError("--backend must be auto, opencl or cpu, not '" + s + "'");
}

BackendWarmup::BackendWarmup(Backend b) {
  if (b != Backend::Cpu) thread_ = start_opencl();
}

BackendWarmup::~BackendWarmup() {
  if (thread_.joinable()) thread_.join();
}

double default_tolerance(const Assembly& a) { return 2e-4 * bounds(a).diagonal(); }

namespace {
// Morton code of a point in the unit cube, 21 bits an axis.
std::uint64_t morton(const Eigen::Vector3d& u) {
  auto q = [](double x) { return static_cast<std::uint64_t>(std::clamp(x, 0.0, 1.0) * 2097151.0); };
  return morton_code(q(u.x()), q(u.y()), q(u.z()));
}

// Candidate triangle pairs are handed to the backend in batches of this many.
constexpr std::size_t kBatchPairs = 1 << 16;
// Penetration samples are looked at on every core from this many on (fewer: the threads cost more).
constexpr std::size_t kParallelSamples = 4096;
// and in this many chunks, handed out to the cores as they come free.
constexpr std::size_t kSampleChunks = 64;
// Samples per run of neighbours that a penetration query can skip in one test.
constexpr std::size_t kClusterSamples = 32;
// The penetration queries' cache of balls found free of a part: a slot (32 bytes) for every 16 of the
// assembly's triangles, within these bounds, and cells of each part four of its triangles wide (the
// legs of a right isosceles triangle of its mean area). Measured on the 1 M-triangle bench scene with an
// earlier form of the cache: cells of 1, 2, 4, 8 and 16 triangles gave limit sweeps of 4.5, 4.3, 4.1 to
// 4.2, 4.3 and 4.5 s, and 4 to 64 times the slots none faster.
constexpr std::size_t kNearFacesPerSlot = 16, kNearSlotsMin = std::size_t{1} << 12, kNearSlotsMax = std::size_t{1} << 18;
constexpr double kNearCellTriangles = 4;
// Slides: a face whose unit normal's component along the slide is larger than this is across it (the
// surface does not run on along the slide there); the others run along it. Measured on the generated
// mechanisms in random poses against their fitted axes: the faces along an extrusion 1e-5 at most (the
// single-precision vertices), the others 0.1 and more.
constexpr double kAcrossSlide = 1e-3;
// Directions kept per part for slides (each a flag per tree node), the least recently used let go.
constexpr std::size_t kSlideDirections = 4;
// Two lines are one slide's where their unit directions differ by at most this (a motion's direction, its
// translation over its length, differs from pose to pose in its last bits).
constexpr double kSameSlide = 1e-12;
// Bounds and unit normals of one leaf's triangles, computed on the fly (no per-triangle storage).
struct LeafCache {
  static constexpr int kMax = 64;
  const Part& p;
  const std::vector<std::uint32_t>& order;
  std::uint32_t tri[kMax];
  Eigen::Vector3d lo[kMax], hi[kMax], n[kMax];
  LeafCache(const Part& part, const std::vector<std::uint32_t>& ord) : p(part), order(ord) {}
  void load(const ObbNode& leaf) {
    for (std::uint32_t k = 0; k < leaf.count; ++k) {
      const std::uint32_t f = order[leaf.first + k];
      tri[k] = f;
      const Eigen::Vector3d a = p.V.row(p.F(f, 0)).transpose(), b = p.V.row(p.F(f, 1)).transpose(), c = p.V.row(p.F(f, 2)).transpose();
      lo[k] = a.cwiseMin(b).cwiseMin(c);
      hi[k] = a.cwiseMax(b).cwiseMax(c);
      const Eigen::Vector3d nn = (b - a).cross(c - a);
      const double l = nn.norm();
      n[k] = l > 0 ? Eigen::Vector3d(nn / l) : Eigen::Vector3d::Zero();
    }
  }
};

}  // namespace

struct ContactEngine::Impl {
  const Assembly& a;
  std::vector<std::optional<ObbTree>> trees;
  std::vector<Eigen::AlignedBox3d> boxes;
  std::unique_ptr<PairBackend> backend;
  double reach = 0;  // how far from another part samples are tracked for penetration

  // Penetration baselines: the samples of part p within reach of part q, with their distance to q's
  // surface and their depth inside q in the pose as given.
  struct Baseline {
    std::vector<std::uint32_t> idx;  // the samples (SurfaceSamples indices)
    // A lower bound of each one's distance to q; for a sample inside q, -(j + 1) for the j-th entry of
    // `inside` (exact in a float up to 2^24; beyond, -2^24, and looked up by place). Negative, so that no
    // test of a sample being farther from q than some distance passes for it.
    std::vector<float> dist0;
    // The depth inside q of the samples inside it (by their place in idx, ascending): few where parts
    // only touch, so they are kept apart rather than as a depth for every sample.
    std::vector<std::pair<std::uint32_t, double>> inside;
    static constexpr float kLastExact = 16777216.0f;  // 2^24
    static float inside_mark(std::size_t j) { return j + 1 < 16777216 ? -static_cast<float>(j + 1) : -kLastExact; }
    double depth0(std::size_t k) const {
      const float d = dist0[k];
      if (!(d < 0)) return 0.0;
      if (d > -kLastExact) return inside[static_cast<std::size_t>(-d) - 1].second;
      const auto at = static_cast<std::uint32_t>(k);
      return std::lower_bound(inside.begin(), inside.end(), at, [](const auto& e, std::uint32_t v) { return e.first < v; })->second;
    }
    // The pose each sample was in when last looked at (an index into `poses`, p's placement relative to
    // q), and an upper bound of its signed depth in q there (its depth inside, minus its clearance
    // outside). Signed depth changes by at most the distance moved, so a sample that has moved less since
    // than separates that bound from the depth in question need not be looked at again: a sweep's
    // consecutive poses skip most of their distance queries (conservative advancement).
    std::vector<std::uint16_t> last_pose;
    std::vector<float> last_u;
    std::vector<Eigen::Matrix<double, 3, 4>> poses;  // at most kMaxPoses, then the tracking starts again
    static constexpr std::size_t kMaxPoses = std::size_t{1} << 16;
    // Back to what the pose as given says of every sample (as when built): the bounds of its depth that
    // later poses found are let go, and `poses` holds the given pose only.
    void restart_tracking() {
      poses.assign(1, Eigen::Matrix<double, 3, 4>::Identity());
      std::fill(last_pose.begin(), last_pose.end(), std::uint16_t{0});
      for (std::size_t k = 0; k < idx.size(); ++k) last_u[k] = dist0[k] < 0 ? round_up(depth0(k)) : -dist0[k];
      for (std::size_t r = 0; r < runs.size(); ++r) {
        Run& run = runs[r];
        run.pose = 0;
        run.u = -INFINITY;
        for (std::size_t k = r * kClusterSamples; k < std::min(idx.size(), (r + 1) * kClusterSamples); ++k) run.u = std::max(run.u, last_u[k]);
      }
    }
    // Runs of kClusterSamples consecutive samples (neighbours, in the curve order below), each with a ball
    // holding their given positions and the same bound kept for the run as a whole, at the pose where it
    // was last opened: a run whose ball cannot have moved from its bound to the depth in question is
    // skipped in one test, which is most of them in a sweep, whose samples are mostly far from anything.
    struct Run {
      Eigen::Vector3d c;       // centre of the ball, in p's given frame
      double r = 0;            // its radius
      float depth0_min = 0;    // the least depth0 in the run (rounded down)
      float dist0_min = 0;     // the least dist0 in the run
      float u = 0;             // an upper bound of every sample's signed depth at poses[pose]
      std::uint32_t pose = 0;
      // In the pose as given: upper bounds of every sample's signed depth (u0) and of its signed depth
      // less its depth0 (slack0), of the samples within the probe radius (see the construction).
      float u0 = 0, slack0 = 0;
    };
    std::vector<Run> runs;
    // For slides along the line `slide_d` (SlideFaces), each run's anchor: a travel along it where its
    // samples' signed depths were bounded (at, rounded to a float; the pose as given at first), that
    // bound (u) and the slack0 of it (slack), and the travel from there, up and down the line, over which
    // q's surface round the samples' paths runs along the slide (NaN: not yet looked at; slide_free).
    // Let go at the first motion that turns.
    struct Anchor {
      float at = 0, up = NAN, down = NAN, u = 0, slack = 0;
    };
    Eigen::Vector3d slide_d = Eigen::Vector3d::Zero();
    std::vector<Anchor> anchors;  // one per run
    // Per run: 1 where some of its samples lie beyond the probe radius, not yet shown outside; 0 where
    // none does or all were shown outside (see deepen); 2 where one could not be.
    std::vector<std::uint8_t> mixed;
    // The dist0 from which on a sample lay beyond the probe radius: taken for outside by that much, its
    // distance not known.
    float beyond = INFINITY;
    bool unknown(std::size_t k) const { return dist0[k] >= beyond; }
    float dist0_min = INFINITY;  // over all samples
    double reach = 0;  // built for this reach: it serves every reach up to that (its samples are a superset)
    double probe = 0;  // the radius its distances were looked up to
  };
  std::vector<std::optional<SurfaceSamples>> samples;
  std::map<std::pair<int, int>, Baseline> baselines;
  std::optional<NearCache> near;  // balls the penetration queries found free of a part (made at the first)

  void make_near_cache() {
    if (near) return;
    std::size_t faces = 0;
    for (const Part& p : a.parts) faces += static_cast<std::size_t>(p.F.rows());
    near.emplace(std::clamp<std::size_t>(faces / kNearFacesPerSlot, kNearSlotsMin, kNearSlotsMax), a.parts.size());
  }
  // A part's samples, made when first asked for; balls free of it are kept from then on if it is one
  // solid, in cells kNearCellTriangles of its triangles wide (the legs of a right isosceles triangle of
  // its mean area).
  const SurfaceSamples& samples_of(int i) {
    auto& sp = samples[static_cast<std::size_t>(i)];
    if (sp) return *sp;
    const Part& p = a.parts[static_cast<std::size_t>(i)];
    sp.emplace(p);
    if (sp->one_solid()) near->keep(i, kNearCellTriangles * std::sqrt(2 * surface_area(p.V, p.F) / static_cast<double>(p.F.rows())));
    return *sp;
  }

  explicit Impl(const Assembly& as) : a(as) {}

  // Slides (a motion by translation only): where every face of q round a sample's path runs along the
  // slide (|n . d| at most kAcrossSlide, the largest such `eps`), q's surface there is close to an
  // extrusion along d, and the sample's signed distance to it changes by at most fold * eps per unit of
  // travel: its nearest point moves with it, and the distance's gradient lies in the cone of the normals
  // of the faces at that point, which `fold` bounds (see fold_of). A run of samples whose paths no face
  // across the slide comes near is then no deeper than it was in the pose as given, by more than that.
  struct SlideFaces {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();  // the slide's line, its largest component positive
    std::vector<std::uint8_t> across;             // per tree node: a face across the slide is under it
    double eps = 0;                               // the largest |n . d| of the faces along it
    std::uint64_t used = 0;                       // when it was last asked for (the least recent goes)
  };
  struct PartSlides {
    double fold = -1;  // not yet computed
    std::vector<SlideFaces> dirs;
  };
  std::vector<PartSlides> slides;
  std::uint64_t slide_clock = 0;

  static Eigen::Vector3d unit_normal(const Part& p, Eigen::Index f) {
    const Eigen::Vector3d a = p.V.row(p.F(f, 0)).transpose(), b = p.V.row(p.F(f, 1)).transpose(), c = p.V.row(p.F(f, 2)).transpose();
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double l = n.norm();
    return l > 0 ? Eigen::Vector3d(n / l) : Eigen::Vector3d::Zero();
  }

  // 1 / cos of the widest angle between a face's normal and the mean of the normals at one of its
  // vertices (any direction serves; the mean makes the angle small): the gradient of the distance to the surface, a unit vector in the cone of the normals of
  // the faces at its nearest point, has at most that times the largest of their components along any
  // direction. Infinite where some vertex's normals do not lie within 87 degrees of one direction (a
  // sheet's edge): no slide is certified against such a part.
  static double fold_of(const Part& p) {
    const auto nv = static_cast<std::size_t>(p.V.rows());
    // The mean weighted by each face's angle at the vertex: a fan of many thin faces in one plane counts
    // as much as one face of the same angle beside it.
    std::vector<Eigen::Vector3f> sum(nv, Eigen::Vector3f::Zero());
    for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
      const Eigen::Vector3d n = unit_normal(p, f);
      if (n.isZero()) continue;
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d x = p.V.row(p.F(f, k)).transpose();
        const Eigen::Vector3d e1 = Eigen::Vector3d(p.V.row(p.F(f, (k + 1) % 3)).transpose()) - x;
        const Eigen::Vector3d e2 = Eigen::Vector3d(p.V.row(p.F(f, (k + 2) % 3)).transpose()) - x;
        const double angle = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
        sum[static_cast<std::size_t>(p.F(f, k))] += static_cast<float>(angle) * n.cast<float>();
      }
    }
    for (auto& m : sum) {
      const float l = m.norm();
      m = l > 1e-6f ? Eigen::Vector3f(m / l) : Eigen::Vector3f::Zero();
    }
    // And halfway from it to the normal farthest from it (a plane's rim on a bore: the bore's fan of
    // wide faces and the plane's slivers, 90 degrees apart, give a mean near the bore's normal); each
    // vertex keeps whichever of the two leaves its normals the narrower cone.
    std::vector<Eigen::Vector3f> half(nv, Eigen::Vector3f::Zero());
    {
      std::vector<float> far_dot(nv, 2.0f);
      for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
        const Eigen::Vector3f n = unit_normal(p, f).cast<float>();
        if (n.isZero()) continue;
        for (int k = 0; k < 3; ++k) {
          const auto v = static_cast<std::size_t>(p.F(f, k));
          const float d = n.dot(sum[v]);
          if (d < far_dot[v]) far_dot[v] = d, half[v] = n;
        }
      }
      for (std::size_t v = 0; v < nv; ++v) {
        const Eigen::Vector3f m = sum[v] + half[v];
        const float l = m.norm();
        half[v] = l > 1e-3f ? Eigen::Vector3f(m / l) : sum[v];
      }
    }
    std::vector<float> worst_mean(nv, 1.0f), worst_half(nv, 1.0f);
    for (Eigen::Index f = 0; f < p.F.rows(); ++f) {
      const Eigen::Vector3d n = unit_normal(p, f);
      if (n.isZero()) continue;
      for (int k = 0; k < 3; ++k) {
        const auto v = static_cast<std::size_t>(p.F(f, k));
        worst_mean[v] = std::min(worst_mean[v], static_cast<float>(n.dot(sum[v].cast<double>())));
        worst_half[v] = std::min(worst_half[v], static_cast<float>(n.dot(half[v].cast<double>())));
      }
    }
    double worst = 1;
    for (std::size_t v = 0; v < nv; ++v) worst = std::min(worst, static_cast<double>(std::max(worst_mean[v], worst_half[v])));
    // The float rounding of the directions and the dot products is far less than this margin.
    worst -= 1e-4;
    return worst > 0.05 ? 1.0 / worst : INFINITY;
  }

  // The faces of q along and across the line d (d unit, its largest component positive), made when
  // first asked for.
  const SlideFaces& slide_faces(int q, const Eigen::Vector3d& d) {
    PartSlides& ps = slides[static_cast<std::size_t>(q)];
    const Part& p = a.parts[static_cast<std::size_t>(q)];
    if (ps.fold < 0) ps.fold = fold_of(p);
    ++slide_clock;
    // The same line to within rounding (a motion's direction is its translation over its length): the
    // one kept; the caller allows for the difference.
    for (SlideFaces& sf : ps.dirs)
      if ((sf.d - d).norm() <= kSameSlide) {
        sf.used = slide_clock;
        return sf;
      }
    if (ps.dirs.size() >= kSlideDirections)
      ps.dirs.erase(std::min_element(ps.dirs.begin(), ps.dirs.end(), [](const SlideFaces& x, const SlideFaces& y) { return x.used < y.used; }));
    SlideFaces sf;
    sf.d = d;
    sf.used = slide_clock;
    const ObbTree& tq = *trees[static_cast<std::size_t>(q)];
    const auto& nodes = tq.nodes();
    const auto& order = tq.order();
    sf.across.assign(nodes.size(), 0);
    for (std::size_t i = nodes.size(); i-- > 0;) {
      const ObbNode& nd = nodes[i];
      if (!nd.leaf()) {
        sf.across[i] = sf.across[static_cast<std::size_t>(nd.left())] | sf.across[static_cast<std::size_t>(nd.right())];
        continue;
      }
      for (std::uint32_t k = 0; k < nd.count; ++k) {
        const double x = std::abs(unit_normal(p, order[nd.first + k]).dot(d));
        if (x > kAcrossSlide) sf.across[i] = 1;
        else sf.eps = std::max(sf.eps, x);
      }
    }
    ps.dirs.push_back(std::move(sf));
    return ps.dirs.back();
  }

  // The parameters of the line x + s v (v in the box's frame) within the box of half-extents e centred
  // at the origin: false where it misses it.
  static bool slab(const Eigen::Vector3d& x, const Eigen::Vector3d& v, const Eigen::Vector3d& e, double& s0, double& s1) {
    s0 = -INFINITY;
    s1 = INFINITY;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(v[k]) < 1e-12) {
        if (std::abs(x[k]) > e[k]) return false;
        continue;
      }
      double a0 = (-e[k] - x[k]) / v[k], a1 = (e[k] - x[k]) / v[k];
      if (a0 > a1) std::swap(a0, a1);
      s0 = std::max(s0, a0);
      s1 = std::min(s1, a1);
      if (s0 > s1) return false;
    }
    return true;
  }

  // How far a ball round c can slide along +d and -d, each at most `range`, with no face of q across the
  // slide within `radius` of the line through c (conservatively: of its box grown by the radius).
  static std::pair<double, double> slide_free(const Part& pq, const ObbTree& tq, const SlideFaces& sf, const Eigen::Vector3d& c,
                                              double radius, double range) {
    double up = range, down = range;
    if (!sf.across[0]) return {up, down};
    const auto& nodes = tq.nodes();
    const auto& order = tq.order();
    auto matters = [&](double s0, double s1) { return (s1 >= 0 && std::max(0.0, s0) < up) || (s0 <= 0 && std::max(0.0, -s1) < down); };
    auto cut = [&](double s0, double s1) {
      if (s1 >= 0) up = std::min(up, std::max(0.0, s0));
      if (s0 <= 0) down = std::min(down, std::max(0.0, -s1));
    };
    std::uint32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0 && (up > 0 || down > 0)) {
      const std::uint32_t i = stack[--top];
      if (!sf.across[i]) continue;
      const ObbNode& nd = nodes[i];
      const Obb b = nd.box.unpack();
      double s0, s1;
      if (!slab(b.R.transpose() * (c - b.c), b.R.transpose() * sf.d, Eigen::Vector3d(b.e.array() + radius), s0, s1) || !matters(s0, s1)) continue;
      if (!nd.leaf()) {
        if (top + 2 > 128) {  // deeper than any tree built here: the rest is taken as across
          cut(s0, s1);
          continue;
        }
        stack[top++] = static_cast<std::uint32_t>(nd.right());
        stack[top++] = static_cast<std::uint32_t>(nd.left());
        continue;
      }
      for (std::uint32_t k = 0; k < nd.count; ++k) {
        const auto f = static_cast<Eigen::Index>(order[nd.first + k]);
        if (std::abs(unit_normal(pq, f).dot(sf.d)) <= kAcrossSlide) continue;
        const Eigen::Vector3d v0 = pq.V.row(pq.F(f, 0)).transpose(), v1 = pq.V.row(pq.F(f, 1)).transpose(), v2 = pq.V.row(pq.F(f, 2)).transpose();
        const Eigen::Vector3d lo = v0.cwiseMin(v1).cwiseMin(v2), hi = v0.cwiseMax(v1).cwiseMax(v2);
        if (slab(c - 0.5 * (lo + hi), sf.d, Eigen::Vector3d((0.5 * (hi - lo)).array() + radius), s0, s1) && matters(s0, s1)) cut(s0, s1);
      }
    }
    return {up, down};
  }


  static float round_down(double x) {
    float f = static_cast<float>(x);
    return static_cast<double>(f) > x ? std::nextafter(f, -INFINITY) : f;
  }
  static float round_up(double x) {
    float f = static_cast<float>(x);
    return static_cast<double>(f) < x ? std::nextafter(f, INFINITY) : f;
  }

  Baseline& baseline(int p, int q) {
    auto it = baselines.find({p, q});
    if (it != baselines.end() && it->second.reach >= reach) return it->second;
    std::optional<Baseline> before;  // built for a shorter reach
    if (it != baselines.end()) {
      before = std::move(it->second);
      baselines.erase(it);
    }
    const SurfaceSamples* sp = &samples_of(p);
    samples_of(q);  // whether balls free of q are kept
    Eigen::AlignedBox3d box = boxes[static_cast<std::size_t>(q)];
    box.min().array() -= reach;
    box.max().array() += reach;
    const Part& pq = a.parts[static_cast<std::size_t>(q)];
    // Distances are looked up to a probe radius only (1 % of q's size, at most the reach); a sample
    // farther than that keeps the probe radius as a lower bound of its distance, which is all the
    // queries need (a sample cannot reach q before it has moved that far), and is looked up when it has.
    const double probe = std::min(reach, 0.01 * boxes[static_cast<std::size_t>(q)].diagonal().norm());
    const std::size_t ns = sp->size();
    enum : std::uint8_t { kAway, kOutside, kInside, kBeyondProbe };
    std::vector<std::uint8_t> state(ns, kAway);
    std::vector<double> dist(ns, 0.0);
    // A baseline for a shorter reach, looked up to the same probe radius, tracked every sample within its
    // box (none was beyond its reach): those samples keep what was found for them, and only the ones the
    // longer reach adds are looked up. What is kept is what a lookup would find again.
    if (before && before->probe == probe && before->probe < before->reach)
      for (std::size_t k = 0; k < before->idx.size(); ++k) {
        const std::uint32_t i = before->idx[k];
        const bool inside = before->dist0[k] < 0;
        state[i] = inside ? kInside : kOutside;
        dist[i] = inside ? before->depth0(k) : static_cast<double>(before->dist0[k]);
      }
    before.reset();  // all it holds that is kept is in state and dist now
    const ObbTree& tq = *trees[static_cast<std::size_t>(q)];
    // Nor is a sample within reach of q whose distance from q's bounding box, the oriented one, is more.
    const Obb ob = tq.root();
    parallel_ranges(ns, [&](std::size_t lo, std::size_t hi) {
      // Consecutive samples are mostly neighbours (a part's samples go face by face): the face the last one
      // found bounds the next one's search from the start.
      Hint hint;
      for (std::size_t i = lo; i < hi; ++i) {
        if (state[i] != kAway) continue;
        const Eigen::Vector3d x = sp->at(i);
        if (!box.contains(x)) continue;
        if (((ob.R.transpose() * (x - ob.c)).cwiseAbs() - ob.e).cwiseMax(0.0).squaredNorm() > reach * reach) continue;
        const Nearest n = closest(pq.V, pq.F, tq, x, probe, -1.0, hint);
        if (n.found) hint = {n.face, n.leaf};
        state[i] = n.found ? (n.inside ? kInside : kOutside) : (probe < reach ? kBeyondProbe : kAway);
        dist[i] = n.found ? n.dist : probe;
      }
    }, ns < kParallelSamples ? 1 : 0);
    // In space-filling-curve order, so that consecutive samples are neighbours and each one's nearest
    // face is a good first guess for the next.
    Eigen::AlignedBox3d span;
    for (std::size_t i = 0; i < ns; ++i)
      if (state[i] != kAway) span.extend(sp->at(i));
    const Eigen::Vector3d lo = span.min(), size = (span.max() - span.min()).cwiseMax(1e-300);
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
    for (std::size_t i = 0; i < ns; ++i)
      if (state[i] != kAway)
        keyed.emplace_back(morton(((sp->at(i) - lo).array() / size.array()).matrix()), static_cast<std::uint32_t>(i));
    std::sort(keyed.begin(), keyed.end());
    Baseline b;
    b.beyond = round_down(probe);
    b.runs.reserve((keyed.size() + kClusterSamples - 1) / kClusterSamples);
    b.mixed.reserve(b.runs.capacity());
    b.idx.reserve(keyed.size());
    b.dist0.reserve(keyed.size());
    b.last_u.reserve(keyed.size());
    for (const auto& [key, i] : keyed) {
      const bool inside = state[i] == kInside;
      b.idx.push_back(i);
      if (inside) b.inside.emplace_back(static_cast<std::uint32_t>(b.idx.size() - 1), dist[i]);
      b.dist0.push_back(inside ? Baseline::inside_mark(b.inside.size() - 1) : round_down(dist[i]));
      b.last_u.push_back(round_up(inside ? dist[i] : -dist[i]));
    }
    b.last_pose.assign(b.idx.size(), 0);
    b.poses.push_back(Eigen::Matrix<double, 3, 4>::Identity());
    for (std::size_t lo = 0; lo < b.idx.size(); lo += kClusterSamples) {
      const std::size_t hi = std::min(b.idx.size(), lo + kClusterSamples);
      std::array<Eigen::Vector3d, kClusterSamples> x;
      Eigen::AlignedBox3d box;
      for (std::size_t i = lo; i < hi; ++i) box.extend(x[i - lo] = sp->at(b.idx[i]));
      Baseline::Run run;
      run.c = box.center();
      run.dist0_min = INFINITY;
      run.u = -INFINITY;
      double depth0_min = INFINITY, u0 = -INFINITY, slack0 = -INFINITY;
      // A sample beyond the probe radius is taken for outside by that much, but may lie deeper inside q
      // (an overlap of the model), and the slide certificate takes its bounds for exact: such samples are
      // left out of u0 and slack0, and looked at one by one (`mixed`).
      bool unknown = false;
      for (std::size_t i = lo; i < hi; ++i) {
        const bool far = b.unknown(i);
        unknown |= far;
        run.r = std::max(run.r, (x[i - lo] - run.c).norm());
        const double depth0 = b.depth0(i);
        depth0_min = std::min(depth0_min, depth0);
        run.dist0_min = std::min(run.dist0_min, b.dist0[i]);
        run.u = std::max(run.u, b.last_u[i]);
        if (far) continue;
        u0 = std::max(u0, static_cast<double>(b.last_u[i]));
        slack0 = std::max(slack0, static_cast<double>(b.last_u[i]) - depth0);
      }
      run.depth0_min = round_down(depth0_min);
      run.u0 = round_up(u0);
      run.slack0 = round_up(slack0);  // -infinity (as u0) where none is known
      b.mixed.push_back(unknown);
      run.r = std::nextafter(run.r, INFINITY);
      b.dist0_min = std::min(b.dist0_min, run.dist0_min);
      b.runs.push_back(run);
    }
    b.reach = reach;
    b.probe = probe;
    return baselines.emplace(std::make_pair(p, q), std::move(b)).first->second;
  }

  // What deepen() is asked of the increase past stop_above.
  enum class Ask {
    kWhether,    // only whether some sample passes it: above stop_above if so, otherwise at most stop_above
    kFirstPast,  // where some sample does, the increase that the largest-increase search reports (below);
                 // otherwise at most stop_above, not the largest increase
    kLargest,    // the largest increase, or, past stop_above, the increase of the lowest chunk's first
                 // sample past it
  };

  // Largest depth increase of p's samples inside q when p moves by x -> R x + t relative to q, stopping
  // once above stop_above, as `ask` says. A whether-question (and the first sample past) lets a sample be
  // cleared by any face within the depth in question.
  double deepen(int p, int q, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double stop_above, Ask ask,
                Eigen::Vector3d* at = nullptr) {
    const bool only_whether = ask == Ask::kWhether, up_to_stop = ask != Ask::kLargest;
    Baseline& b = baseline(p, q);
    const std::size_t n = b.idx.size();
    if (n == 0) return 0.0;
    const SurfaceSamples& sp = *samples[static_cast<std::size_t>(p)];
    // A rigid motion's displacement is convex in x: its largest over p's box is at a corner. Samples
    // farther than that from q cannot end up inside.
    const Eigen::AlignedBox3d& box = boxes[static_cast<std::size_t>(p)];
    double disp = 0;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d x = box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c));
      disp = std::max(disp, (R * x + t - x).norm());
    }
    const Part& pq = a.parts[static_cast<std::size_t>(q)];
    const ObbTree& tq = *trees[static_cast<std::size_t>(q)];
    // A sample matters only where it could go deeper than its baseline by more than `extra`: the depth in
    // question (a whether-question), or the largest increase found so far in this chunk (the largest
    // increase: a sample that cannot pass it cannot change the answer, and any face within that much of it
    // shows that it does not; the answer stays the exact largest increase).
    Eigen::Matrix<double, 3, 4> pose;
    pose << R, t;
    if (b.poses.size() >= Baseline::kMaxPoses) b.restart_tracking();
    const auto cur = static_cast<std::uint16_t>(b.poses.size());
    b.poses.push_back(pose);
    // A fixed split into chunks, whatever the cores: the value returned does not depend on the machine.
    // A whether-question ends everywhere at the first sample past the depth; the largest increase ends
    // each chunk at its own first such sample, and the lowest chunk that has one answers (the same value
    // from run to run, which the reasons quote). The first sample past asks each chunk only whether it has
    // one, up to it (the same sample, so the same value), and no chunk above one that has goes on.
    std::atomic<bool> done{false};
    std::atomic<std::size_t> lowest_past{SIZE_MAX};
    const std::size_t nr = b.runs.size();
    const std::size_t chunks = n < kParallelSamples ? 1 : kSampleChunks;
    std::vector<double> worst_of(chunks, 0.0);
    std::vector<Eigen::Vector3d> at_of(chunks, Eigen::Vector3d::Zero());
    // Largest displacement of any point of a ball (c, r) between two placements (A, a) and (B, b):
    // |(A - B) c + a - b| + |A - B| r, the Frobenius norm bounding the spectral one.
    auto ball_moved = [](const Eigen::Matrix3d& A, const Eigen::Vector3d& a, const Eigen::Matrix3d& B, const Eigen::Vector3d& bb,
                         const Eigen::Vector3d& c, double r) {
      const Eigen::Matrix3d D = A - B;
      return (D * c + a - bb).norm() + D.norm() * r;
    };
    if (b.dist0_min > disp) return 0.0;  // every sample is farther from q than any point of p moves
    // A slide (no turn) against one solid: runs whose paths only faces along the slide come near are
    // known no deeper than in the pose as given but for the drift (see SlideFaces), without a search.
    const SlideFaces* slide = nullptr;
    double slide_s = 0, slide_rate = 0, slide_range = 0;
    if (R == Eigen::Matrix3d::Identity() && !t.isZero() && samples[static_cast<std::size_t>(q)]->one_solid()) {
      Eigen::Index big = 0;
      t.cwiseAbs().maxCoeff(&big);
      const Eigen::Vector3d d = (t[big] < 0 ? -t : t).normalized();
      slide_s = t[big] < 0 ? -t.norm() : t.norm();
      if (slides.empty()) slides.resize(a.parts.size());
      slide = &slide_faces(q, d);
      // The motion's direction is the line's to within kSameSlide: its departure from the line, at most that
      // of the travel, is added to the rate.
      slide_rate = slides[static_cast<std::size_t>(q)].fold * (slide->eps + kSameSlide) + kSameSlide;
      slide_range = b.reach;
      if (!std::isfinite(slide_rate)) {
        slide = nullptr;
      } else if (b.slide_d != slide->d) {
        b.slide_d = slide->d;
        b.anchors.resize(nr);
        for (std::size_t r = 0; r < nr; ++r) b.anchors[r] = {0.0f, NAN, NAN, b.runs[r].u0, b.runs[r].slack0};
      }
      if (slide && std::abs(slide_s) > slide_range) slide = nullptr;
    } else if (R != Eigen::Matrix3d::Identity() && !b.anchors.empty()) {
      b.slide_d.setZero();
      b.anchors = {};
    }
    // An anchor's travel is a float: within this of the pose it was set at.
    const double slide_rounding = 1e-7 * slide_range;
    // A slide's new anchor for run ri, here, where its samples were bounded by u_run (run.u, rounded up).
    auto anchor_here = [&](std::size_t ri, double u_run) {
      const Baseline::Run& run = b.runs[ri];
      if (slide && std::isfinite(run.slack0))
        b.anchors[ri] = {static_cast<float>(slide_s), NAN, NAN, run.u, round_up(u_run - static_cast<double>(run.depth0_min))};
    };
    parallel_for(chunks, [&](std::size_t k) {
      const std::size_t rlo = nr * k / chunks, rhi = nr * (k + 1) / chunks;
      double worst = 0;
      auto extra = [&] { return up_to_stop ? stop_above : worst; };
      Hint hint;  // the face the last sample looked at found, and its leaf
      bool stop = false;
      for (std::size_t ri = rlo; ri < rhi && !stop && !done.load(std::memory_order_relaxed) && k < lowest_past.load(std::memory_order_relaxed);
           ++ri) {
        Baseline::Run& run = b.runs[ri];
        if (run.dist0_min > disp) continue;
        const auto& rl = b.poses[run.pose];
        // No sample of the run can be deeper than its bound plus how far its ball has moved since.
        const double since_last = ball_moved(R, t, rl.leftCols<3>(), rl.col(3), run.c, run.r);
        if (static_cast<double>(run.u) + since_last <= static_cast<double>(run.depth0_min) + extra()) continue;
        if (static_cast<double>(run.dist0_min) > ball_moved(R, t, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), run.c, run.r))
          continue;
        double known_bound = NAN;  // where the run is certified: the bound of its samples within the probe radius
        if (slide && b.mixed[ri] == 1) {
          // Its samples beyond the probe radius shown outside, in the pose as given, once: all of them at
          // once where a ball free of q holds the run, else each by its nearest face within the reach.
          // Where one cannot be, they are looked at one by one at every pose, as without a certificate.
          Baseline::Anchor& an = b.anchors[ri];
          double free_r = near->clearance(q, run.c);
          if (!(free_r > run.r)) {
            const Nearest nc = closest(pq.V, pq.F, tq, run.c, b.reach);
            free_r = nc.found && !nc.inside ? nc.dist : 0.0;
            if (nc.found && !nc.inside) near->put(q, run.c, round_down(nc.dist));
          }
          double far_u = -INFINITY;
          bool outside = true;
          for (std::size_t i = ri * kClusterSamples, e = std::min(n, (ri + 1) * kClusterSamples); i < e && outside; ++i) {
            if (!b.unknown(i)) continue;
            const Eigen::Vector3d x = sp.at(b.idx[i]);
            if (free_r > run.r) {
              far_u = std::max(far_u, (x - run.c).norm() - free_r);
              continue;
            }
            const Nearest nb = closest(pq.V, pq.F, tq, x, b.reach);
            outside = nb.found && !nb.inside;
            if (outside) far_u = std::max(far_u, -nb.dist);
          }
          b.mixed[ri] = outside ? 0 : 2;
          if (outside) {  // their depth0 is 0: their slack is their bound
            run.u0 = round_up(std::max(static_cast<double>(run.u0), far_u));
            run.slack0 = round_up(std::max(static_cast<double>(run.slack0), far_u));
            an.u = round_up(std::max(static_cast<double>(an.u), far_u));
            an.slack = round_up(std::max(static_cast<double>(an.slack), far_u));
          }
        }
        if (slide && std::isfinite(run.slack0)) {
          // From the run's anchor: each sample's signed depth was at most its bound there (an.u for them
          // all), and changes by at most the drift since while its nearest point on q lies within `band` of
          // it: within the tube below, where every face runs along the slide. A sample farther outside
          // comes within the band no deeper than its edge, -band, and the drift keeps it from crossing it.
          // Every increase (of the depth inside, never below 0) is then at most the larger of 0 and the
          // slack plus the drift.
          Baseline::Anchor& an = b.anchors[ri];
          const double moved = slide_s - static_cast<double>(an.at), drift = slide_rate * (std::abs(moved) + slide_rounding);
          const double band = std::max(0.0, static_cast<double>(an.u)) + 2 * slide_rate * slide_range + 1e-9 * (1 + run.c.norm());
          const double slack = std::max(static_cast<double>(an.slack), -band - static_cast<double>(run.depth0_min));
          if (slack + drift <= extra()) {
            if (std::isnan(an.up)) {
              const auto [up, down] = slide_free(pq, tq, *slide, run.c + static_cast<double>(an.at) * slide->d, run.r + band, slide_range);
              an.up = round_down(up);
              an.down = round_down(down);
            }
            if (moved >= 0 ? moved + slide_rounding <= an.up : slide_rounding - moved <= an.down) {
              known_bound = std::max(static_cast<double>(an.u), -band) + drift;
              if (b.mixed[ri] == 0) {
                run.pose = cur;
                run.u = round_up(known_bound);
                continue;
              }
            }
          }
        }
        double u_run = -INFINITY;  // the run's new bound, at this pose
        const std::size_t lo = ri * kClusterSamples, hi = std::min(n, lo + kClusterSamples);
        // A run clear of q in the pose as given (its ball farther from q than its radius) is looked at as a
        // whole first: where its ball, moved, lies in space free of q's surface and its centre is outside,
        // every sample in it is outside, by at least its distance from the ball's edge. One search then
        // stands for all of the run's, which is most of them for samples near q but not touching it.
        if (static_cast<double>(run.dist0_min) > run.r) {
          const Eigen::Vector3d centre = R * run.c + t;
          // The centre is within r of every sample, so no deeper than their bound plus r: a search that
          // finds no face within that shows it outside.
          const double reach_c = std::max(static_cast<double>(run.u) + since_last + run.r, run.r) + 1e-12;
          // A ball found free of q's surface earlier, near here, may hold this one already. (Kept from a
          // nearest face that shows the centre outside; not from a search that finds none, see below.)
          double free_r = near->clearance(q, centre);
          if (!(free_r > run.r)) {
            const Nearest nc = closest(pq.V, pq.F, tq, centre, reach_c, -1.0, hint);
            free_r = !nc.found ? nc.beyond : nc.inside ? 0.0 : nc.dist;
            if (nc.found) hint = {nc.face, nc.leaf};
            if (nc.found && !nc.inside) near->put(q, centre, round_down(nc.dist));
          }
          if (free_r > run.r) {
            for (std::size_t i = lo; i < hi; ++i) {
              const Eigen::Vector3d x = R * sp.at(b.idx[i]) + t;
              b.last_u[i] = round_up(-(free_r - (x - centre).norm()));
              b.last_pose[i] = cur;
              u_run = std::max(u_run, static_cast<double>(b.last_u[i]));
            }
            run.pose = cur;
            run.u = round_up(u_run);
            anchor_here(ri, u_run);  // every sample outside
            continue;
          }
        }
        for (std::size_t i = lo; i < hi; ++i) {
          if (!std::isnan(known_bound) && (b.mixed[ri] == 0 || !b.unknown(i))) {  // certified above
            u_run = std::max(u_run, known_bound);
            continue;
          }
          if (b.dist0[i] > disp) {  // farther from q than any point of p moves
            u_run = std::max(u_run, disp - b.dist0[i]);
            continue;
          }
          const Eigen::Vector3d x0 = sp.at(b.idx[i]);
          const Eigen::Vector3d x = R * x0 + t;
          const double moved = (x - x0).norm();
          if (b.dist0[i] > moved) {  // farther from q than it moves
            u_run = std::max(u_run, moved - b.dist0[i]);
            continue;
          }
          // The depth that matters: beyond the baseline (the largest increase), or beyond the baseline by
          // stop_above (whether it is exceeded). A sample whose bound cannot pass it is not looked at.
          const double depth0 = b.depth0(i);
          const double matters = depth0 + extra();
          const auto& last = b.poses[b.last_pose[i]];
          const Eigen::Vector3d x_last = last.leftCols<3>() * x0 + last.col(3);
          const double bound = std::min(static_cast<double>(b.last_u[i]) + (x - x_last).norm(), depth0 + moved);
          if (bound <= matters) {
            u_run = std::max(u_run, bound);
            continue;
          }
          // A ball found free of q's surface round a point outside it, earlier and near here (by this
          // or another sample, at this or another pose: q does not move in its own frame), holds the
          // sample outside: no deeper than it was, which is all a whether-question or the largest
          // increase asks of it.
          if (const double clear = near->clearance(q, x); clear > 0) {
            b.last_pose[i] = cur;
            b.last_u[i] = round_up(-clear);
            u_run = std::max(u_run, static_cast<double>(b.last_u[i]));
            continue;
          }
          // Inside, its nearest face is no farther than the bound on its depth: a search that finds none
          // within it shows the sample outside by at least that much.
          const double radius = bound + 1e-12;
          // A whether-question is mostly a sweep's, whose samples mostly slide on the other part: a face within
          // the depth is looked for near the sample first. (A trial's first sample past, measured on
          // kx_bench_query, meets more samples pushed in, for which that is slower.)
          const Nearest nq = closest(pq.V, pq.F, tq, x, radius, matters, hint, only_whether);
          if (nq.found) hint = {nq.face, nq.leaf};
          b.last_pose[i] = cur;
          // Kept only where the nearest face itself shows the sample outside. A search that finds no face
          // within its radius shows that only as far as the sample's bounds hold, and those of a sample
          // deep inside q from the start, beyond its baseline's probe radius, take it for outside.
          if (!nq.early && nq.found && !nq.inside) near->put(q, x, round_down(nq.dist));
          if (nq.early) {
            b.last_u[i] = round_up(nq.dist);  // some face is that near: no deeper than that inside
            u_run = std::max(u_run, static_cast<double>(b.last_u[i]));
            continue;
          }
          const double depth = nq.found && nq.inside ? nq.dist : 0.0;
          b.last_u[i] = round_up(!nq.found ? -nq.beyond : nq.inside ? nq.dist : -nq.dist);
          u_run = std::max(u_run, static_cast<double>(b.last_u[i]));
          if (depth - depth0 > worst) worst = depth - depth0, at_of[k] = x;
          if (worst > stop_above) {
            if (only_whether) done.store(true, std::memory_order_relaxed);
            if (ask == Ask::kFirstPast) {
              std::size_t low = lowest_past.load(std::memory_order_relaxed);
              while (k < low && !lowest_past.compare_exchange_weak(low, k, std::memory_order_relaxed)) {
              }
            }
            stop = true;
            break;
          }
        }
        if (!stop) {
          run.pose = cur, run.u = round_up(u_run);  // (left as it was where the run was cut short)
          anchor_here(ri, u_run);
        }
      }
      worst_of[k] = worst;
    });
    for (std::size_t k = 0; k < chunks; ++k)
      if (worst_of[k] > stop_above) {
        if (at) *at = at_of[k];
        return worst_of[k];
      }
    const std::size_t k = static_cast<std::size_t>(std::max_element(worst_of.begin(), worst_of.end()) - worst_of.begin());
    if (at && worst_of[k] > 0) *at = at_of[k];
    return worst_of[k];
  }

  double increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                  double stop_above, bool only_whether, Eigen::Vector3d* where = nullptr);
  double increase_as(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                     double stop_above, Ask ask, Eigen::Vector3d* where);

  MeshView view(int i) const {
    const Part& p = a.parts[static_cast<std::size_t>(i)];
    return {i, p.V.data(), p.F.data(), static_cast<std::size_t>(p.V.rows()), static_cast<std::size_t>(p.F.rows())};
  }

  PairContact pair(int i, int j, double tol, double cos_facing, std::size_t* candidates) const {
    PairContact pc;
    pc.a = i;
    pc.b = j;
    Eigen::AlignedBox3d bi = boxes[static_cast<std::size_t>(i)];
    bi.min().array() -= tol;
    bi.max().array() += tol;
    if (!bi.intersects(boxes[static_cast<std::size_t>(j)])) return pc;
    const ObbTree& A = *trees[static_cast<std::size_t>(i)];
    const ObbTree& B = *trees[static_cast<std::size_t>(j)];
    static const double kIdentity[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    backend->begin(view(i), view(j), kIdentity, tol, cos_facing);
    std::vector<std::uint32_t> buf;
    buf.reserve(2 * kBatchPairs + 2 * 64 * 64);
    std::size_t total = 0;
    const auto& oa = A.order();
    const auto& ob = B.order();
    const Part& pa = a.parts[static_cast<std::size_t>(i)];
    const Part& pb = a.parts[static_cast<std::size_t>(j)];
    // Leaf pairs are filtered per triangle pair before they reach the backend: bounds within tol and
    // normals facing. Both are necessary conditions of kx_pair_in_contact, so nothing is lost.
    LeafCache la_cache(pa, oa), lb_cache(pb, ob);
    traverse(A, B, Rigid{}, tol, [&](const ObbNode& la, const ObbNode& lb) {
      la_cache.load(la);
      lb_cache.load(lb);
      for (std::uint32_t x = 0; x < la.count; ++x)
        for (std::uint32_t y = 0; y < lb.count; ++y) {
          if (la_cache.n[x].dot(lb_cache.n[y]) > cos_facing + 1e-9) continue;
          if ((la_cache.lo[x].array() > lb_cache.hi[y].array() + tol).any() || (lb_cache.lo[y].array() > la_cache.hi[x].array() + tol).any()) continue;
          buf.push_back(la_cache.tri[x]);
          buf.push_back(lb_cache.tri[y]);
        }
      if (buf.size() >= 2 * kBatchPairs) {
        backend->add(buf.data(), buf.size() / 2);
        total += buf.size() / 2;
        buf.clear();
      }
    });
    backend->add(buf.data(), buf.size() / 2);
    total += buf.size() / 2;
    std::vector<std::uint8_t> fa, fb;
    backend->finish(fa, fb);
    if (candidates) *candidates += total;
    auto collect = [](const Part& p, const std::vector<std::uint8_t>& flags, std::vector<std::int32_t>& out, double& area,
                      Eigen::Vector3d& wsum) {
      wsum.setZero();
      area = 0;
      for (std::size_t f = 0; f < flags.size(); ++f) {
        if (!flags[f]) continue;
        out.push_back(static_cast<std::int32_t>(f));
        const Eigen::Vector3d v0 = p.V.row(p.F(static_cast<Eigen::Index>(f), 0)).transpose();
        const Eigen::Vector3d v1 = p.V.row(p.F(static_cast<Eigen::Index>(f), 1)).transpose();
        const Eigen::Vector3d v2 = p.V.row(p.F(static_cast<Eigen::Index>(f), 2)).transpose();
        const double ar = 0.5 * (v1 - v0).cross(v2 - v0).norm();
        area += ar;
        wsum += ar * (v0 + v1 + v2) / 3.0;
      }
    };
    Eigen::Vector3d ca, cb;
    collect(pa, fa, pc.tris_a, pc.area_a, ca);
    collect(pb, fb, pc.tris_b, pc.area_b, cb);
    if (pc.tris_a.empty() || pc.tris_b.empty()) {
      pc.tris_a.clear();
      pc.tris_b.clear();
      return pc;
    }
    const bool a_smaller = pc.area_a <= pc.area_b;
    pc.area = a_smaller ? pc.area_a : pc.area_b;
    const double w = a_smaller ? pc.area_a : pc.area_b;
    pc.centroid = (a_smaller ? ca : cb) / (w > 0 ? w : 1.0);
    return pc;
  }
};

ContactEngine::ContactEngine(const Assembly& a, Backend backend) : impl_(std::make_unique<Impl>(a)) {
  if (backend != Backend::Cpu) {
    std::string why;
    impl_->backend = make_opencl_backend(why);
    if (!impl_->backend && backend == Backend::OpenCL) throw RuntimeFailure("--backend opencl: " + why);
  }
  if (!impl_->backend) impl_->backend = make_cpu_backend();
  impl_->reach = 0.02 * bounds(a).diagonal();
  // Trees are built in parallel, one part per task, largest first.
  const std::size_t n = a.parts.size();
  impl_->trees.resize(n);
  impl_->boxes.resize(n);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return a.parts[x].F.rows() > a.parts[y].F.rows(); });
  parallel_for(n, [&](std::size_t k) {
    const Part& p = a.parts[order[k]];
    impl_->trees[order[k]].emplace(p.V, p.F);
    impl_->boxes[order[k]] = Eigen::AlignedBox3d(p.V.colwise().minCoeff().transpose(), p.V.colwise().maxCoeff().transpose());
  });
}

ContactEngine::~ContactEngine() = default;

const std::string& ContactEngine::backend_name() const { return impl_->backend->name(); }

PairContact ContactEngine::contact(int i, int j, double tolerance, double facing_angle_deg) const {
  const double cos_facing = -std::cos(facing_angle_deg * std::numbers::pi / 180.0);
  return impl_->pair(std::min(i, j), std::max(i, j), tolerance, cos_facing, nullptr);
}

ContactResult ContactEngine::contacts(double tolerance, double facing_angle_deg) const {
  ContactResult r;
  r.tolerance = tolerance;
  r.backend = backend_name();
  const double cos_facing = -std::cos(facing_angle_deg * std::numbers::pi / 180.0);
  const int n = static_cast<int>(impl_->a.parts.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      PairContact pc = impl_->pair(i, j, tolerance, cos_facing, &r.candidate_pairs);
      if (!pc.tris_a.empty()) r.pairs.push_back(std::move(pc));
    }
  return r;
}

void ContactEngine::set_reach(double reach) {
  if (!(reach > 0)) throw UsageError("set_reach: reach must be positive");
  impl_->reach = reach;
}

void ContactEngine::keep_tracking(const std::function<bool(int, int)>& keep) {
  std::vector<bool> used(impl_->samples.size(), false);
  for (auto it = impl_->baselines.begin(); it != impl_->baselines.end();) {
    const auto [p, q] = it->first;
    if (!keep(p, q)) {
      it = impl_->baselines.erase(it);
      continue;
    }
    used[static_cast<std::size_t>(p)] = used[static_cast<std::size_t>(q)] = true;
    ++it;
  }
  for (std::size_t i = 0; i < impl_->samples.size(); ++i)
    if (!used[i]) impl_->samples[i].reset();
}

std::vector<std::int32_t> ContactEngine::overlap(int i, int j, double min_depth, double max_depth, double facing_angle_deg) const {
  const int n = static_cast<int>(impl_->a.parts.size());
  if (i < 0 || i >= n || j < 0 || j >= n || i == j) throw UsageError("overlap: parts " + std::to_string(i) + ", " + std::to_string(j));
  const Part& pi = impl_->a.parts[static_cast<std::size_t>(i)];
  const Part& pj = impl_->a.parts[static_cast<std::size_t>(j)];
  const ObbTree& tj = *impl_->trees[static_cast<std::size_t>(j)];
  const Eigen::AlignedBox3d& box = impl_->boxes[static_cast<std::size_t>(j)];
  const double cos_facing = std::cos(facing_angle_deg * std::numbers::pi / 180.0);
  // Chunks of faces over the cores, each chunk's faces in order, the chunks joined in order.
  const std::size_t nf_all = static_cast<std::size_t>(pi.F.rows());
  const std::size_t chunks = nf_all < kParallelSamples ? 1 : kSampleChunks;
  std::vector<std::vector<std::int32_t>> found(std::min(chunks, std::max<std::size_t>(nf_all, 1)));
  parallel_for(found.size(), [&](std::size_t k) {
    Hint hint;  // neighbouring faces mostly have neighbouring nearest faces
    for (std::size_t f = nf_all * k / found.size(); f < nf_all * (k + 1) / found.size(); ++f) {
      const Eigen::Index r = static_cast<Eigen::Index>(f);
      const Eigen::Vector3d a = pi.V.row(pi.F(r, 0)), b = pi.V.row(pi.F(r, 1)), c = pi.V.row(pi.F(r, 2));
      const Eigen::Vector3d centroid = (a + b + c) / 3.0;
      if (!box.contains(centroid)) continue;  // inside j means inside its box
      const Nearest near = closest(pj.V, pj.F, tj, centroid, max_depth, -1.0, hint);
      if (near.found) hint = {near.face, near.leaf};
      if (!near.found || !near.inside || near.dist <= min_depth) continue;
      const Eigen::Vector3d nf = (b - a).cross(c - a);
      if (nf.norm() == 0 || nf.normalized().dot(near.normal) > -cos_facing) continue;
      found[k].push_back(static_cast<std::int32_t>(f));
    }
  });
  std::vector<std::int32_t> out;
  for (const auto& v : found) out.insert(out.end(), v.begin(), v.end());
  return out;
}

double ContactEngine::distance(int part, const Eigen::Vector3d& p, double radius) const {
  return std::abs(signed_distance(part, p, radius));
}

double ContactEngine::signed_distance(int part, const Eigen::Vector3d& p, double radius) const {
  const Part& q = impl_->a.parts.at(static_cast<std::size_t>(part));
  const Nearest n = closest(q.V, q.F, *impl_->trees[static_cast<std::size_t>(part)], p, radius);
  return !n.found ? radius : n.inside ? -n.dist : n.dist;
}

double ContactEngine::Impl::increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                     const std::vector<int>& obstacles, double stop_above, bool only_whether,
                                     Eigen::Vector3d* where) {
  const int n = static_cast<int>(a.parts.size());
  if (moving < 0 || moving >= n) throw UsageError("penetration_increase: no part " + std::to_string(moving));
  if (samples.empty()) samples.resize(static_cast<std::size_t>(n));
  make_near_cache();
  if (only_whether) return increase_as(moving, R, t, obstacles, stop_above, Ask::kWhether, where);
  if (!std::isfinite(stop_above)) return increase_as(moving, R, t, obstacles, stop_above, Ask::kLargest, where);
  // Past stop_above the answer is the first obstacle's (in order, each way) that some sample passes it
  // in, and there the increase of its lowest chunk's first sample past it: found as a whether-question
  // finds it, without the largest increase of the samples before it. Only where none passes it is the
  // largest increase looked for.
  const double past = increase_as(moving, R, t, obstacles, stop_above, Ask::kFirstPast, where);
  if (past > stop_above) return past;
  return increase_as(moving, R, t, obstacles, stop_above, Ask::kLargest, where);
}

double ContactEngine::Impl::increase_as(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                        const std::vector<int>& obstacles, double stop_above, Ask ask, Eigen::Vector3d* where) {
  const int n = static_cast<int>(a.parts.size());
  // The inverse motion places the obstacles' samples in the moving part's given frame.
  const Eigen::Matrix3d Ri = R.transpose();
  const Eigen::Vector3d ti = -(Ri * t);
  const bool up_to = ask == Ask::kFirstPast;  // then a value not past stop_above means nothing
  double worst = 0;
  const Rigid motion{R, t};
  const Obb moved = trees[static_cast<std::size_t>(moving)]->root();
  for (int q : obstacles) {
    if (q == moving || q < 0 || q >= n) continue;
    // Apart in this pose (the moving part's box, moved, clear of the obstacle's): no point of either is
    // inside the other, so neither goes deeper than it was.
    if (!obb_overlap(trees[static_cast<std::size_t>(q)]->root(), moved, motion, 0.0)) continue;
    Eigen::Vector3d at;
    const double a = deepen(moving, q, R, t, stop_above, ask, where ? &at : nullptr);
    if (a > worst && (!up_to || a > stop_above)) {
      worst = a;
      if (where) *where = at;  // the moving part's sample, where it moved to
    }
    if (worst > stop_above) break;
    const double b = deepen(q, moving, Ri, ti, stop_above, ask, where ? &at : nullptr);
    if (b > worst && (!up_to || b > stop_above)) {
      worst = b;
      if (where) *where = R * at + t;  // the obstacle's sample, seen from the moving part: back in the input frame
    }
    if (worst > stop_above) break;
  }
  return worst;
}

double ContactEngine::penetration_increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                           const std::vector<int>& obstacles, double stop_above, Eigen::Vector3d* where) {
  return impl_->increase(moving, R, t, obstacles, stop_above, false, where);
}

bool ContactEngine::penetrates(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                               double depth) {
  return impl_->increase(moving, R, t, obstacles, depth, true) > depth;
}

std::size_t ContactEngine::memory_bytes() const {
  std::size_t b = impl_->backend->memory_bytes();
  for (const auto& t : impl_->trees) b += t->memory_bytes();
  if (impl_->near) b += impl_->near->memory_bytes();
  return b;
}

ContactResult find_contacts(const Assembly& a, const ContactOptions& opt) {
  const double tol = opt.tolerance > 0 ? opt.tolerance : default_tolerance(a);
  ContactEngine e(a, opt.backend);
  return e.contacts(tol, opt.facing_angle_deg);
}

}  // namespace kx::gpu
