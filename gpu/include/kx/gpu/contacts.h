// Contact detection: which parts touch, on which triangles.
//
// Two triangles of different parts are in contact when they face each other (outward normals within
// `facing_angle_deg` of exactly opposed) and come within `tolerance` of each other; intersecting
// triangles are at distance 0, so the tiny interpenetrations of independently tessellated mating
// surfaces count as contact.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace kx::gpu {

/// Backend for the triangle-pair tests: `auto` takes OpenCL where a usable device exists, else CPU.
enum class Backend { Auto, OpenCL, Cpu };
/// Parses auto|opencl|cpu; throws UsageError otherwise.
Backend parse_backend(const std::string& s);

/// Starts the OpenCL device and program in the background while it lives, so that their start-up
/// overlaps reading the input; a later engine with backend auto or opencl uses them. Does nothing for
/// Backend::Cpu, nor when the set-up has already been started. The destructor waits for the set-up it
/// started: the process must not exit while the driver is being loaded (its libraries register static
/// destructors from that thread, which exit() would run under it), so keep one in the scope that reads
/// the input, and every way out of that scope, an exception included, waits.
class BackendWarmup {
 public:
  explicit BackendWarmup(Backend b);
  ~BackendWarmup();
  BackendWarmup(const BackendWarmup&) = delete;
  BackendWarmup& operator=(const BackendWarmup&) = delete;

 private:
  std::thread thread_;
};

struct ContactOptions {
  double tolerance = 0;            ///< model units; <= 0 takes default_tolerance() of the assembly
  double facing_angle_deg = 60;    ///< largest angle between one normal and the other's reverse
  Backend backend = Backend::Auto;
};

/// CLI.md's default: 2e-4 times the assembly's bounding-box diagonal.
double default_tolerance(const Assembly& a);

/// The contact between two parts. Triangle indices refer to the parts' face arrays, sorted.
struct PairContact {
  int a = -1, b = -1;                      ///< part indices, a < b
  std::vector<std::int32_t> tris_a, tris_b;
  double area_a = 0, area_b = 0;           ///< summed area of each side's contact triangles
  double area = 0;                         ///< contact area: the smaller of area_a, area_b
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< area-weighted, over the smaller side
  /// Every field, the area and centroid exactly (both are summed on the host from the triangle sets, in
  /// one order, whichever backend found them).
  bool operator==(const PairContact& o) const = default;
};

struct ContactResult {
  double tolerance = 0;
  std::string backend;                 ///< "opencl (<device>)" or "cpu"
  std::vector<PairContact> pairs;      ///< sorted by (a, b)
  std::size_t candidate_pairs = 0;     ///< triangle pairs the trees passed to the backend
};

/// Keeps one OBB tree per part and a backend; built once, queried many times.
class ContactEngine {
 public:
  /// Builds the trees. The assembly must outlive the engine. Throws RuntimeFailure when an explicitly
  /// requested backend cannot start (the message says why).
  ContactEngine(const Assembly& a, Backend backend = Backend::Auto);
  ~ContactEngine();
  ContactEngine(const ContactEngine&) = delete;
  ContactEngine& operator=(const ContactEngine&) = delete;

  /// Which backend runs the triangle tests, in words.
  const std::string& backend_name() const;

  /// All touching part pairs at the given tolerance.
  ContactResult contacts(double tolerance, double facing_angle_deg = 60) const;

  /// Contact between parts i and j only (empty triangle lists when they do not touch).
  PairContact contact(int i, int j, double tolerance, double facing_angle_deg = 60) const;

  /// How much deeper than in the pose as given part `moving`, moved rigidly by x -> R x + t (input
  /// frame), penetrates the parts `obstacles` (and they it): the largest increase of penetration depth
  /// over surface samples of both sides (vertices, edge midpoints, face centroids), in model units; 0 when
  /// nothing goes deeper. Depth is read against the other part's surface through its tree; overlap
  /// already present in the given pose is the baseline. Samples are considered within `reach` of the
  /// other part (set_reach; default 2 % of the assembly's diagonal), so motions should move no point
  /// farther.
  /// Not thread-safe: caches samples, baselines and where each sample was last looked at, per part pair
  /// (it uses every core within one call).
  /// With stop_above set, returns as soon as the increase exceeds it (a value above stop_above, not
  /// necessarily the largest).
  /// `where`, when given, receives the sample that went that much deeper, in the input frame with the
  /// moving part moved (left as it is when nothing went deeper).
  double penetration_increase(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                              const std::vector<int>& obstacles, double stop_above = INFINITY,
                              Eigen::Vector3d* where = nullptr);
  /// penetration_increase(...) > depth, answered with less work: a sample that cannot have gone that
  /// deep since it was last looked at is skipped, and one with any face of the other part within that
  /// depth of it is cleared without finding the nearest. The question of a collision test or a sweep.
  bool penetrates(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                  double depth);
  /// Interference: the triangles of part i whose centroid lies inside part j deeper than min_depth and
  /// at most max_depth below j's surface, facing j's nearest face (normals within facing_angle_deg of
  /// opposed): one side of a press fit, which the contact test (within the tolerance) does not see.
  std::vector<std::int32_t> overlap(int i, int j, double min_depth, double max_depth, double facing_angle_deg = 60) const;

  /// Distance from p to part `part`'s surface, or `radius` where none of it is nearer.
  double distance(int part, const Eigen::Vector3d& p, double radius) const;
  /// The same, negative inside the part (within -radius..radius).
  double signed_distance(int part, const Eigen::Vector3d& p, double radius) const;

  /// How far from another part samples are tracked (model units). Baselines built for at least this
  /// reach are kept (they track more samples than needed, never fewer); smaller ones are built again.
  void set_reach(double reach);
  /// Lets go of the penetration baselines of the part pairs (p, q) for which keep(p, q) is false (each
  /// order asked apart), and of the samples of parts in no baseline kept: for queries that have moved on
  /// to other parts. A query that needs one again builds it again, with the same answers.
  void keep_tracking(const std::function<bool(int, int)>& keep);

  /// penetrates(..., tolerance).
  bool collides(int moving, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::vector<int>& obstacles,
                double tolerance) {
    return penetrates(moving, R, t, obstacles, tolerance);
  }

  /// Bytes held by the trees and device buffers.
  std::size_t memory_bytes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-off call: builds an engine and returns all contacts.
ContactResult find_contacts(const Assembly& a, const ContactOptions& opt);

}  // namespace kx::gpu
