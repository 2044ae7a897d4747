// The extractor's state and stages (private to fit/): one Extractor reads an assembly's geometry into a
// kinetic model. Its member functions are defined by stage:
//   extract.cpp    the run, links and their readings, pins, links held by a face, the model
//   read.cpp       reading one pair of links: patches, cues (cylinders, rings, face groups), trial motions
//   fasteners.cpp  bolts, screws, rods and their nuts and washers found by shape (MODEL.md "Fasteners hold")
//   limits.cpp     sweeping every joint for its limits
#pragma once

#include "kx/core/angles.h"
#include "kx/core/parallel.h"
#include "kx/core/union_find.h"
#include "kx/fit/axis.h"
#include "kx/fit/extract.h"
#include "sweep.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <array>
#include <tuple>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <numbers>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>

namespace kx::fit::detail {

// Faces passed each other by more than this many tolerances are not a press fit but a part sunk into another
// (the mesh geometry's interference window). The other thresholds are ExtractOptions::rules.
constexpr double kPressDepthTolerances = 20;

// Plane patches of a contact that face one way (as seen from link a), merged.
struct FaceGroup {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double area = 0;
};

// Contact triangles of one side of one part pair, split into smooth patches.
struct Patch {
  int part = -1;
  std::vector<std::int32_t> elems;
  OrientedPoints samples;  // empty where not `sampled`: Extractor::with_samples makes them again
  bool sampled = true;
  GaussMap gauss;
  double area = 0;
};

// Patches held elsewhere (the patch cache), looked at together.
using PatchRefs = std::vector<std::reference_wrapper<const Patch>>;

// What one pair of links' contact says, before and after trial motion.
// What the reading of a pair of links decided: a joint of one of three types, or none.
enum class Outcome { Revolute, Prismatic, Cylindrical, Fixed, Stop, Unresolved };

inline bool is_joint(Outcome o) { return o == Outcome::Revolute || o == Outcome::Prismatic || o == Outcome::Cylindrical; }

inline JointType joint_type(Outcome o) {
  switch (o) {
    case Outcome::Prismatic: return JointType::Prismatic;
    case Outcome::Cylindrical: return JointType::Cylindrical;
    default: return JointType::Revolute;
  }
}

inline const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::Revolute: return "revolute";
    case Outcome::Prismatic: return "prismatic";
    case Outcome::Cylindrical: return "cylindrical";
    case Outcome::Fixed: return "fixed";
    case Outcome::Stop: return "stop";
    case Outcome::Unresolved: return "unresolved";
  }
  return "?";
}

struct PairReading {
  enum Kind { Axis, Ring, Faces, Stop, Unclear } kind = Unclear;
  std::string cue;  // cylinder | planes
  std::string surface;
  Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
  std::optional<double> radius;
  double rms = 0;
  double gap = 0;  // how closely the sides sit: median signed distance of contact samples from the other surface (negative: interfering)
  std::optional<double> sigma_deg;
  std::optional<double> cue_agreement_deg;
  bool needs_check = false;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double area = 0;
  long tris_a = 0, tris_b = 0;        // contact triangles on each link's side
  int part_a = -1, part_b = -1;       // the part pair with the largest contact area
  // trial motion: does the motion of link a (in +/- direction) penetrate link b?
  bool slide_pos = false, slide_neg = false, turn_pos = false, turn_neg = false;
  Outcome type = Outcome::Unresolved;
  // The contact's sample positions on each side, each position once: where a slide's contact ends
  // follows from them. Shared, not copied, with every copy of the reading.
  struct ContactPoints {
    std::vector<Eigen::Vector3d> a, b;
  };
  std::shared_ptr<const ContactPoints> contact = std::make_shared<const ContactPoints>();
  std::string reason;
  std::string rigid_kind;               // for Fixed: blocked | seated | press
  std::vector<int> parts_a, parts_b;    // the two links' parts when read
  std::vector<ExtractResult::Cue> cues;      // every cue read, with its fit
  std::vector<ExtractResult::Trial> trials;  // every motion tried
};

inline Eigen::Vector3d canonical(Eigen::Vector3d d) {
  // A direction and its reverse are one axis: make the largest component positive.
  int k = 0;
  d.cwiseAbs().maxCoeff(&k);
  return d[k] < 0 ? Eigen::Vector3d(-d) : d;
}

inline double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))) * kDegPerRad;
}

// Distance of point q from the line (p, d).
inline double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const Eigen::Vector3d& q) {
  const Eigen::Vector3d v = q - p;
  return (v - v.dot(d) * d).norm();
}

class Extractor {
 public:
  Extractor(Geometry& g, const ExtractOptions& opt) : g_(g), opt_(opt), uf_(static_cast<std::size_t>(g.part_count())) {
    tol_ = opt.tolerance > 0 ? opt.tolerance : g.default_tolerance();
    // Trial motions move contact points one step; points four steps from the other part are tracked.
    g_.set_reach(4 * opt.step_tolerances * tol_);
    for (int i = 0; i < g.part_count(); ++i) {
      info_.push_back(g.part(i));
      by_name_[info_.back().name] = i;
      volume_.push_back(g.volume(i));
    }
  }

  ExtractResult run();

 private:
  // ---- links -------------------------------------------------------------------------------------
  // Why the touching part pairs between links la and lb (about to be one link) are rigid; the first reason
  // given for a pair stands.
  void note_rigid(int la, int lb, const std::string& kind, const std::string& reason);

  std::vector<int> parts_of(int link);
  double link_volume(int link);
  std::string link_name(int link);
  // Link a before link b: the larger by volume, ties by name (where a rule prefers the larger link).
  bool larger_link(int a, int b) { return link_volume(a) > link_volume(b) || (link_volume(a) == link_volume(b) && link_name(a) < link_name(b)); }

  // Readings for every pair of links in contact, keyed by (link a, link b), a < b (representatives).
  std::map<std::pair<int, int>, PairReading>& readings();
  std::string signature(int la, int lb);

  // ---- reading one link pair ---------------------------------------------------------------------
  // With `sagitta`: the largest chord_sagitta of the patches is kept there and each patch's samples are
  // let go as soon as it is made (contact_patches makes them again), so that one patch's are held at a time.
  std::vector<Patch> patches(int part, const std::vector<std::int32_t>& elems, double* sagitta = nullptr);

  // How closely the two sides of a contact sit: the median distance of each side's contact vertices from
  // the other part's surface (faceting and clearance both show in it).
  double surface_gap(const std::vector<const Contact*>& cs);
  // The contact's sample positions on each side (side a: link la's parts), each once.
  std::shared_ptr<const PairReading::ContactPoints> contact_points(int la, const std::vector<const Contact*>& cs);

  // The normal of a flat patch from its positions: the plane through its on-surface samples (least squares,
  // then again without the samples more than a tolerance off it: a fillet's or chamfer's edge), oriented as
  // its mean normal. Triangles that lean a little (within the patch angle) tilt the mean normal; they lie
  // off the plane and do not tilt this one.
  // With sd, its standard deviation (radians; infinite where the plane was not fitted).
  Eigen::Vector3d flat_normal(const Patch& p, double* sd = nullptr) const;

  struct RingFit {
    Eigen::Vector3d centre, normal;
    double radius, rms, arc_deg;
    // It bounds its face from outside (a horn's rim), or from inside with the face all round it (a
    // washer's bore): not a hole's edge beside which the face lies.
    bool outer = false;
    // Standard deviations: of the normal's direction (radians, flat_normal's) and of the centre (model units).
    double normal_sd = INFINITY, centre_sd = INFINITY;
  };
  // The rings of a flat contact, as one axis: circles on the outlines of its plane patches (either side),
  // grouped by the axis they share (concentric rims, holes and a second ring along the normal agree);
  // of the groups holding a rim (a circle over 240 degrees or more), the one with the most support (each
  // circle counts its arc times its radius, so a screw hole weighs little against a rim) wins.
  // Best-supported circle first; empty when no outline has a rim.
  std::vector<RingFit> rings(const std::vector<const Patch*>& planes);



  // The smooth patches of both sides of a contact (side 0: part a), cached.
  const std::array<std::vector<Patch>, 2>& contact_patches(const Contact& c);
  // Lets go of every cached patch's samples (their Gauss maps, areas and elements stay). No reference to
  // a patch's samples may be held across it.
  void release_patch_samples();
  // The contact's cached patches (made where not cached yet), their samples as they are: let go or not.
  std::array<std::vector<Patch>, 2>& patch_entry(const Contact& c);
  // Calls f(const OrientedPoints&) with p's samples, in their order: its own where it holds them,
  // otherwise made again from its elements a block at a time, so that a large contact's samples need
  // not be held whole.
  template <class F>
  void with_samples(const Patch& p, F&& f) const {
    if (p.sampled) {
      f(p.samples);
      return;
    }
    sample_blocks(p.part, p.elems, f);
  }
  // Calls f(const OrientedPoints&) with the samples of `part`'s elements `elems`, in their order, made a
  // block of elements at a time.
  template <class F>
  void sample_blocks(int part, const std::vector<std::int32_t>& elems, F&& f) const {
    constexpr std::size_t kBlock = 4096;
    std::vector<std::int32_t> block;
    OrientedPoints s;  // one buffer for every block
    for (std::size_t lo = 0; lo < elems.size(); lo += kBlock) {
      block.assign(elems.begin() + static_cast<std::ptrdiff_t>(lo), elems.begin() + static_cast<std::ptrdiff_t>(std::min(elems.size(), lo + kBlock)));
      g_.samples_into(part, block, s);
      f(static_cast<const OrientedPoints&>(s));
    }
  }

  // The chordal error of a cylinder patch's tessellation: its corners lie on the surface, its facets'
  // centroids sag inside by about 0.89 of the chord's sagitta. The corners' circle (an algebraic fit
  // across the Gauss map's axis) against the centroids' distances (their 90th percentile). 0 for planes,
  // and for samples that do not say which positions lie on the surface (point clouds).
  static double chord_sagitta(const Patch& p);
  double allowance(int part) const;
  double allowance(const std::vector<int>& parts) const;

  // How far link a slides along sign * d before its contact with b ends: each face that slides on itself
  // (a face group, or the cylinder patches) ends where its two sides' sliding surfaces stop overlapping;
  // the contact ends when faces holding half of the sliding area have ended (a carriage lifted off its
  // rail still grazes a tall end flange, but its walls have left the rail).
  struct SlidingFace {
    double alo, ahi, blo, bhi;  // how far each side's sliding surface reaches along d
    double area;
  };
  // Each such face's extents (the same for either sense along d).
  std::vector<SlidingFace> sliding_faces(const PatchRefs& counted, int la, const std::vector<int>& A, const std::vector<int>& B,
                                         const Eigen::Vector3d& d);
  static double contact_travel(const std::vector<SlidingFace>& faces, int sign);

  // Plane patches grouped by the way they face, seen from link la (b's normals turned round), within 10
  // degrees; each group with its area-weighted normal and centroid.
  std::vector<FaceGroup> face_groups(const std::vector<const Patch*>& planes, int la);

  // The patches of a contact that count in its reading: those holding at least `significant` of its area,
  // and for measured points (a cloud's, thinned to a contact and broken up where its points are sparse or
  // rough) also the plane patches of one part whose plane's patches together hold that much: one face.
  PatchRefs counted_patches(const PatchRefs& all, double significant, bool measured);

  // Share of the counted patches' area whose surface slides on itself in a slide along d.
  double keep_share_slide(const PatchRefs& counted, const Eigen::Vector3d& d);
  // The same for a turn about the line (point, d): each sample's velocity against its normal.
  double keep_share_turn(const PatchRefs& counted, const Eigen::Vector3d& point, const Eigen::Vector3d& d);

  // How much deeper link a's parts go into link b's (and b's into a's) under x -> R x + t, and into which
  // part of b the deepest went (or which part of b went deepest into a).
  struct Probe {
    double depth = 0;
    int into = -1;
    std::optional<Eigen::Vector3d> at;  // where it went that deep, where the geometry says
    double allowance = 0;  // the tessellations' share of the depth that does not count
    bool blocked = false;
  };
  // Blocked where the increase passes the tolerance plus what the two parts' tessellations allow.
  Probe probe(const std::vector<int>& moving, const std::vector<int>& obstacles, const Eigen::Matrix3d& R, const Eigen::Vector3d& t);

  // A part's extent along d.
  double part_extent(int part, const Eigen::Vector3d& d);
  // The part's surface samples' least and greatest x . d.
  std::pair<double, double> part_range(int part, const Eigen::Vector3d& d);

  // The blocked trials in words: how deep each went, into which part.
  static std::string deepest(const std::vector<ExtractResult::Trial>& trials);
  static std::string fmt3(const Eigen::Vector3d& v);

  PairReading read_pair(int la, int lb, const std::vector<const Contact*>& cs);

  // ---- fasteners ---------------------------------------------------------------------------------
  // A body of revolution (a bolt, a screw, a rod, a nut, a washer): at least 90 % of its surface faces
  // along one axis or straight away from it (a hexagon's faces within 31 degrees of radial). Its axis
  // through the centroid of its surface, and its shape.
  struct Revolved {
    bool ok = false;
    Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
    double radius = 0;  // largest distance of its surface from the axis
    double length = 0;  // extent along the axis
    double share = 0;   // the share of its surface whose normal lies in a plane through the axis
  };
  /// The lines about which the part is a body of revolution, most nearly first (empty: none).
  const std::vector<Revolved>& revolved(int part);
  // The same, worked out (revolved() keeps it); reads nothing it writes, so parts may be done at once.
  std::vector<Revolved> revolved_of(int part);

  // The same test about a given line (a ring on a shaft: a nut's faces may hold a third of its area each
  // way, which leaves its own axis undetermined): its surface centroid on the line, and 90 % of its
  // surface facing along the line or straight away from it.
  Revolved revolved_about(int part, const Eigen::Vector3d& point, const Eigen::Vector3d& dir);
  std::vector<Revolved> revolved_about(int part, const Eigen::Vector3d& point, const std::vector<Eigen::Vector3d>& dirs);

  static bool named_as_fastener(const std::string& name);

  // How part p's side of a contact sits about the line (c, d): plane patches facing along it (with the
  // way the other part's face looks, +1 or -1 along d), cylinder patches about it (convex: a shaft), and
  // whether every significant patch is one of those.
  struct Coaxial {
    bool all = true;
    double axial_pos = 0, axial_neg = 0;  // area of the other part's faces looking +d / -d
    double shaft = 0, bore = 0;           // area of p's convex / concave cylinder patches about the line
  };
  // Only faces that the shaft passes through count as pressing (a head's underside, a nut's face): the
  // shaft [shaft_lo, shaft_hi] along d reaches beyond them on the side they face; a pin's end face on the
  // floor of its bore faces away from the shaft and holds nothing.
  Coaxial coaxial_side(int p, const Contact& c, const Eigen::Vector3d& point, const Eigen::Vector3d& d, double shaft_lo, double shaft_hi);

  // Fasteners hold (MODEL.md): a shaft (a bolt, a screw, a rod) with the rings on it (nuts, washers), all
  // bodies of revolution about one line, that press the parts they pass through from both sides (or from
  // one side, held by a thread: the shaft in another part's bore), are rigid with those parts, and so are
  // they with one another. A stack is a fastener when it clamps two parts or more, or when a headed shaft
  // carries a nut or washer, or when a name says so; a shaft with shoulders in one bore stays a joint.
  void fasten_stacks();

  // ---- pins --------------------------------------------------------------------------------------
  bool merge_pins(Model& m);
  // Two readings' axes on one line: directions within coaxial_deg, and b's point within 10 tolerances (or
  // 5 % of `radius`) of a's line.
  bool on_one_line(const PairReading& a, const PairReading& b, double radius) const {
    return angle_deg(a.direction, b.direction) <= opt_.coaxial_deg &&
           line_distance(a.point, a.direction, b.point) <= std::max(10 * tol_, 0.05 * radius);
  }

  // ---- links held by a face only ----------------------------------------------------------------

  // The root of each group of touching links: a --base part's link, else the largest by volume.
  std::map<int, int> roots_by_group(std::map<std::pair<int, int>, PairReading>& rs, UnionFind& groups);

  // A link that no joint reaches from its root but that lies on a reached link with a face (a stop
  // reading: one plane, no axis) is fastened to it: a part held only by a face is bolted there (a
  // gripper's bar on the gripper). The largest such face goes first, one at a time, as each changes
  // what the next can reach. Links with a joint of their own keep their faces as stops.
  bool fasten_floating(Model& m);

  // A link whose only joints are two revolute joints about one line, to two other links, adds no motion
  // of its own: the two turn against each other about that line whether it turns or not (a servo's case
  // on its bracket's face round a boss ring, its horn under the next link). It is held where it touches
  // most (the larger contact area: the face it is mounted by, not the horn), and the joint on the other
  // side stays. One at a time, as each changes the links' readings.
  bool merge_spinners(Model& m);

  // A part that touches nothing at the tolerance but cannot leave the link around it (every slide along its
  // principal axes, both ways, blocked within ReadingRules::enclosed_reach of its largest extent, by parts
  // of that one link) is in that link: a connector or a board floating in a servo's case. It stays
  // listed as isolated; `merged` says where it went and why. Meshes only (it sweeps).
  void enclose_isolated(Model& m);

  // ---- the model ---------------------------------------------------------------------------------
  void build_model(Model& m, std::vector<std::string>& warnings);

  ModelJoint joint_of(int parent, int child, const PairReading& r, bool parent_is_a, std::map<int, std::string>& names);

  // ---- limits ------------------------------------------------------------------------------------
  struct SweepInput {
    std::size_t joint;                                // index in the model's joints
    int child, parent;                                // links
    const std::vector<Eigen::Vector3d>* child_contact;  // the contact's samples on the child's side
    const std::vector<Eigen::Vector3d>* parent_contact;
  };

  // Samples of every element of a part, for lever arms, extents and thicknesses: fn(block, k) for each
  // sample k of each block of elements, in element order (the samples of every element at once would be
  // the largest allocation of the run on a large assembly: four points, normals and weights a triangle).
  template <class Fn>
  void each_sample(int part, Fn&& fn) {
    each_sample_in(part, 0, sample_block_count(part), fn);
  }

  // A span along a line (lowest, highest), and widening one by another: reduce_samples' merge for spans.
  using Range = std::pair<double, double>;
  static void widen(Range& into, const Range& from) {
    into.first = std::min(into.first, from.first);
    into.second = std::max(into.second, from.second);
  }

  // The same pass over the cores, for a reduction whose answer does not depend on the order (a minimum, a
  // maximum): each of a few runs of blocks folds its samples into its own copy of `init` with fn(state,
  // block, k), and the copies are merged in run order with merge(into, from).
  template <class State, class Fn, class Merge>
  State reduce_samples(int part, const State& init, Fn&& fn, Merge&& merge) {
    const std::size_t blocks = sample_block_count(part);
    std::vector<State> runs(std::min(blocks, hardware_threads()), init);
    parallel_for(runs.size(), [&](std::size_t r) {
      each_sample_in(part, blocks * r / runs.size(), blocks * (r + 1) / runs.size(),
                     [&](const OrientedPoints& s, std::size_t k) { fn(runs[r], s, k); });
    }, runs.size());
    State out = init;
    for (const State& st : runs) merge(out, st);
    return out;
  }

  static constexpr long kSampleBlock = 4096;  // elements a block of each_sample's
  std::size_t sample_block_count(int part) const {
    const PartInfo& pi = info_[static_cast<std::size_t>(part)];
    const long n = pi.triangles >= 0 ? pi.triangles : pi.points;
    return static_cast<std::size_t>((n + kSampleBlock - 1) / kSampleBlock);
  }
  // fn(block, k) for the samples of the part's blocks [first, last), made into one buffer.
  template <class Fn>
  void each_sample_in(int part, std::size_t first, std::size_t last, Fn&& fn) const {
    const PartInfo& pi = info_[static_cast<std::size_t>(part)];
    const long n = pi.triangles >= 0 ? pi.triangles : pi.points;
    std::vector<std::int32_t> elems;
    OrientedPoints s;
    for (std::size_t b = first; b < last; ++b) {
      const long lo = static_cast<long>(b) * kSampleBlock;
      elems.resize(static_cast<std::size_t>(std::min(n, lo + kSampleBlock) - lo));
      std::iota(elems.begin(), elems.end(), static_cast<std::int32_t>(lo));
      g_.samples_into(part, elems, s);
      const OrientedPoints& cs = s;
      for (std::size_t k = 0; k < cs.size(); ++k) fn(cs, k);
    }
  }

  // How far along d the surface that slides on the contact reaches on one side: the samples of the side's
  // parts that lie on the contact's cross-section (within the tolerance of a contact sample's position
  // across d) and face across d. A bar longer than its channel slides on its whole length. With `facing`,
  // only samples facing within 25 degrees of it count (one face group: another face of the part that
  // crosses the same cross-section, such as an end flange, is not this face).
  std::pair<double, double> sliding_extent(const std::vector<int>& parts, const std::vector<Eigen::Vector3d>& contact,
                                           const Eigen::Vector3d& d, const Eigen::Vector3d* facing = nullptr);

  // A part's bounding box (cached).
  const Eigen::AlignedBox3d& part_box(int part);

  // A part's principal box: the axes of its samples' covariance (columns) and its extent along each;
  // not valid for fewer than four samples.
  struct PrincipalBox {
    Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
    Eigen::Vector3d extent = Eigen::Vector3d::Zero();
    bool valid = false;
  };
  PrincipalBox principal_box(int part);

  // The smallest extent of a part's principal box: how thin a wall of it can be at most.
  double thickness(int part);
  double thickness_of(int part);  // the same, worked out (thickness() keeps it); writes nothing

  // Every joint's motion swept both ways (MODEL.md "limits"): the child link and everything beyond it move,
  // every other part is an obstacle.
  void sweep_limits(Model& m);

  // A revolute joint whose sweep turns less than ReadingRules::play_deg in all, blocked both ways by one
  // link, is no joint: by its own parent, play in a seat (a servo case in its bracket's pocket: rigid,
  // kind blocked); by a third link, for a leaf, a part held by that link (an idle horn in the next
  // bracket: merged into it). Unites them; true when any was.
  bool merge_play(Model& m);

  Geometry& g_;
  ExtractOptions opt_;
  std::vector<SweepInput> sweeps_;
  std::map<int, double> thickness_;
  std::map<int, Eigen::AlignedBox3d> part_box_;
  std::vector<ExtractResult::Sweep> sweep_log_;
  std::map<std::string, detail::SweepSide> sweep_memo_;  // a sweep's answer by its parts, obstacles and motion
  std::vector<PartInfo> info_;
  UnionFind uf_;
  double tol_ = 0;
  std::map<std::string, int> by_name_;
  std::vector<double> volume_;
  std::set<int> base_;
  std::set<int> clamp_links_;
  std::map<int, std::vector<Revolved>> revolved_;
  std::map<std::pair<int, int>, std::pair<std::string, std::string>> rigid_;  // part pair -> (kind, reason)
  std::set<int> fastener_parts_;  // the shafts, nuts and washers of the fastener stacks found
  std::map<std::pair<int, int>, Contact> contacts_;
  std::map<std::string, PairReading> cache_;
  std::map<std::pair<int, int>, PairReading> current_;
  // Each part pair's patches on both sides. Their samples (four points, normals and weights a contact
  // triangle: the largest allocation of the extraction) are held only while a reading needs them, and
  // made again from the same elements when it is read again (release_patch_samples).
  std::map<std::pair<int, int>, std::array<std::vector<Patch>, 2>> patch_cache_;
  std::map<int, double> sagitta_;  // each part's chordal error on its curved contact surfaces

  // Wall time of the trial motions (probes and pull-off sweeps), outermost calls only.
  double trial_seconds_ = 0;
  int timing_trials_ = 0;
  struct TrialClock {
    Extractor& x;
    std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
    explicit TrialClock(Extractor& e) : x(e) { ++x.timing_trials_; }
    ~TrialClock() {
      if (--x.timing_trials_ == 0) x.trial_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  };
};

}  // namespace kx::fit::detail
