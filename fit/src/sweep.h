// Joint limits by sweeping (MODEL.md, "limits"): a joint's motion is swept both ways from the pose as given,
// every other joint held, the child link and everything beyond it moving against every other part, until
// the collision rule blocks it or, for a slide, until the joint's contact ends. The limit is the touching
// pose: where penetration first grows beyond the pose as given, not the pose a tolerance further.
#pragma once

#include "kx/fit/geometry.h"

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace kx::fit::detail {

/// A rigid motion with one parameter x: a right-hand turn by x radians about the line (point, direction),
/// or a slide by x model units along direction.
struct Motion {
  bool turn = false;
  Eigen::Vector3d point = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d rotation(double x) const;
  Eigen::Vector3d translation(double x) const;
};

struct SweepOptions {
  double tolerance = 0;       ///< the collision rule's depth: a pose is blocked past this increase
  /// Largest step of the parameter between two poses looked at. The caller bounds it by the geometry (the
  /// thinnest part in the way, over the farthest moving point's lever arm), so that no wall is stepped over.
  double step = 0;
  double range = 0;           ///< farthest parameter swept (a full turn; a slide's contact end)
  bool range_is_contact_end = false;  ///< a slide: reaching `range` means the contact ends there
  double rate = 1;            ///< largest displacement of a moving point per unit of the parameter
  double precision = 0;       ///< the parameter is bisected until the bracket is this narrow
};

/// One side of a sweep.
struct SweepSide {
  std::optional<double> limit;  ///< the parameter where it stops (>= 0); none: free over the whole range
  std::string reason;           ///< "blocked by <part> (...)" or "contact ends", empty when free
  int queries = 0;              ///< collision queries made (one pose against every obstacle each)
};

/// Sweeps `motion` from 0 towards +range (sign +1) or -range (sign -1): the `moving` parts against the
/// `obstacles`. The limit returned is the distance from 0 (non-negative); part names name the blocker.
SweepSide sweep(Geometry& g, const std::vector<int>& moving, const std::vector<int>& obstacles, const Motion& motion, int sign,
                const SweepOptions& opt, const std::vector<std::string>& part_names);

}  // namespace kx::fit::detail
