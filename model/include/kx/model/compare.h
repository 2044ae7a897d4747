// Two kinetic models of one assembly side by side: a mesh-derived against a cloud-derived one, or a
// result against its truth.
#pragma once

#include "kx/model/model.h"

#include <optional>
#include <string>
#include <vector>

namespace kx {

struct JointComparison {
  std::string name_a, name_b;  ///< empty on the side that lacks the joint
  std::optional<JointType> type_a, type_b;  ///< absent on the side that lacks the joint
  bool matched = false;        ///< found on both sides
  bool types_agree = false;
  /// Angle between the axis directions, degrees (0..90: an axis and its reverse are one axis).
  std::optional<double> angle_deg;
  /// The larger of the distances of each axis point from the other's line; absent for prismatic joints,
  /// whose axis has a direction only.
  std::optional<double> offset;
  std::optional<double> radius_diff;  ///< radius of b minus radius of a, where both have one
  bool within = false;                ///< matched, same type, angle and offset within the limits
};

struct Comparison {
  std::vector<JointComparison> joints;  ///< matched pairs first, in a's order, then joints of one side only
  bool all_within = false;              ///< every joint matched and within the limits
  double max_deg = 0, max_dist = 0;     ///< the limits applied
  std::string units;                    ///< the models' length unit (offsets, radii and max_dist are in it)
};

/// Matches the joints of a and b by the parts they join: two joints match when the parts of their parent
/// links overlap and so do those of their child links (either way round); among several candidates the
/// one whose contact names the same two parts, then the smallest angle, wins. Throws InputError when the
/// models' units differ.
Comparison compare(const Model& a, const Model& b, double max_deg, double max_dist);

/// One line per joint: names, types, angle, offset, radius difference, verdict.
std::string comparison_table(const Comparison& c);
/// The comparison as JSON (for scripts).
std::string comparison_json(const Comparison& c);

}  // namespace kx
