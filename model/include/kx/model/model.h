// The kinetic model (`kinex-model/1`, see MODEL.md): links, roots, joints, and what could not be decided.
#pragma once

#include "kx/core/errors.h"
#include "kx/core/files.h"

#include <Eigen/Core>

#include <array>
#include <iosfwd>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kx {

struct Limits {
  std::optional<double> lower, upper;  ///< radians (turning) or length units (sliding); nullopt = free
  bool operator==(const Limits&) const = default;
};

/// Why each side of a limit is where it is: "blocked by <part>", "contact ends"; nullopt where that side is free.
struct LimitReasons {
  std::optional<std::string> lower, upper;
  bool operator==(const LimitReasons&) const = default;
};

/// MODEL.md's joint types.
enum class JointType { Revolute, Prismatic, Cylindrical, Spherical, Planar };
/// "revolute", "prismatic", "cylindrical", "spherical", "planar".
const char* to_string(JointType t);
/// The type a name means; nullopt for any other name.
std::optional<JointType> parse_joint_type(std::string_view name);
std::ostream& operator<<(std::ostream& o, JointType t);

struct ModelJoint {
  std::string name;
  JointType type = JointType::Revolute;
  std::string parent;  ///< link name, nearer its root
  std::string child;   ///< link name
  Eigen::Vector3d point{0, 0, 0};      ///< a point of the axis (nearest the contact's centroid)
  Eigen::Vector3d direction{0, 0, 1};  ///< unit axis direction in the input frame
  std::optional<Limits> limits;        ///< slide (or turn for revolute); nullopt = not measured
  std::optional<Limits> turn_limits;   ///< cylindrical only
  std::optional<LimitReasons> limit_reasons;       ///< for limits
  std::optional<LimitReasons> turn_limit_reasons;  ///< for turn_limits (cylindrical)
  // contact
  std::array<std::string, 2> contact_parts;
  std::array<long, 2> contact_triangles{0, 0};  ///< contact elements of each side: triangles, or points
  bool contact_points = false;                   ///< the contact was read from point clouds
  double contact_area = 0;
  std::string surface;  ///< cylinder | plane | sphere | mixed
  // fit
  std::optional<double> radius;
  double rms = 0;
  std::optional<double> direction_sigma_deg;
  // optional reporting
  std::string reason;
  bool needs_check = false;
  std::string axis_cue;  ///< cylinder | ring | two_rings | planes | sphere, empty when absent
  std::optional<double> cue_agreement_deg;
};

struct ModelPart {
  std::string name, source;
  long triangles = -1;  ///< mesh parts
  long points = -1;     ///< cloud parts
};

struct ModelLink {
  std::string name;
  std::vector<std::string> parts;
};

struct Model {
  std::string units = "mm";
  std::string source;
  double tolerance = 0;  ///< the contact tolerance used (model units); written as an extra field
  std::vector<ModelPart> parts;
  std::vector<ModelLink> links;
  std::vector<std::string> roots;
  std::vector<ModelJoint> joints;
  std::vector<std::string> isolated;
  struct Merged { std::string part, into, reason; };
  struct PartsReason { std::vector<std::string> parts; std::string reason; };
  std::vector<Merged> merged;
  /// A touching pair of parts that ended in one link, and why (MODEL.md: `blocked`, `seated`, `press`,
  /// `fastener`, `pin`, `fastened_face`).
  struct Rigid { std::vector<std::string> parts; std::string reason, kind; };
  std::vector<Rigid> rigid;
  std::vector<PartsReason> stops;
  std::vector<PartsReason> loops;  ///< parts holds link names here
  std::vector<PartsReason> unresolved;
};

/// Serialises as MODEL.md fixes it (2-space indented JSON, trailing newline).
std::string to_json(const Model& m);
/// Parses a kinex-model/1 document; throws InputError naming `origin` on malformed input.
Model model_from_json(const std::string& text, const std::string& origin);

}  // namespace kx
