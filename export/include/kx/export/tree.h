// The robot tree: what every simulator writer (URDF, MJCF, SDF, the HTML page) reads.
//
// Built once from a kx::Model and its Assembly: links with frames at their joints, meshes in metres in
// those frames, mass properties from the meshes, joints with axes and limits in SI units, every root hung
// on an added world link, names made unique and XML-safe. A writer is a thin layer that prints it in its
// own format (expanding the joint kinds that format lacks through the auxiliary names reserved here).
#pragma once

#include "kx/core/files.h"

#include "kx/core/assembly.h"
#include "kx/model/model.h"

#include <Eigen/Core>

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace kx {

/// What a writer did.
struct ExportResult {
  std::vector<std::string> warnings;  ///< one line each, naming the joint or link
  std::vector<std::string> files;     ///< every file written: the meshes, then the model file
};

struct ExportOptions {
  double density = 1000;  ///< kg/m^3, uniform over every part (the material is unknown)
};

/// Mass properties of a link in its own frame, SI units.
struct MassProperties {
  double mass = 1e-6;                                      ///< kg, never 0
  Eigen::Vector3d com = Eigen::Vector3d::Zero();           ///< metres, link frame
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Identity() * 1e-12;  ///< kg m^2 about com, link-frame axes
  double volume = 0;                                       ///< m^3 used for the mass
  /// How they were had: "mesh" (closed meshes, divergence theorem), "hull" (at least one part by its
  /// convex hull), "box" (at least one part by its bounding box), "none" (no triangles: a placeholder).
  std::string method = "none";
};

enum class TreeJointKind { Fixed, Revolute, Prismatic, Cylindrical, Spherical, Planar };

struct TreeLink {
  std::string name;                      ///< unique, XML-clean
  std::optional<std::size_t> model_link; ///< index into Model::links; nullopt for the world link
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< frame origin in the input frame, metres; axes are the input's
  Vertices V;                            ///< the link's parts' triangles, metres, link frame (empty for none)
  Faces F;
  std::string mesh_file;                 ///< file name in the meshes folder (safe_file_name, unique); empty for none
  std::vector<std::string> parts;
  std::vector<Eigen::Index> part_faces;  ///< faces of each part in F, in parts' order
  bool flat = false;                     ///< the mesh's convex hull has no volume (a sheet): no simulator hull
  MassProperties inertial;
  std::optional<std::size_t> parent_joint;  ///< index into RobotTree::joints; nullopt for the world
  bool needs_check = false;              ///< the joint that holds it is needs_check
};

struct TreeJoint {
  std::string name;  ///< unique, XML-clean (the model joint's own where it has one)
  TreeJointKind kind = TreeJointKind::Fixed;
  std::size_t parent = 0, child = 0;  ///< link indices
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  ///< child frame origin in the parent frame, metres
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit, input (= every link's) axes; planar: the normal
  std::optional<std::pair<double, double>> turn;   ///< radians; nullopt = free (revolute, cylindrical)
  std::optional<std::pair<double, double>> slide;  ///< metres; always set for prismatic and cylindrical
  std::optional<std::size_t> model_joint;          ///< index into Model::joints; nullopt for a fixed world joint
  /// Unique names reserved for writers that expand this joint: cylindrical {"<child>__slide"} and joints
  /// {"<j>__slide", "<j>__turn"}; spherical {"<child>__x", "<child>__y"} and {"<j>__x", "<j>__y", "<j>__z"};
  /// planar {"<child>__u", "<child>__v"} and {"<j>__u", "<j>__v", "<j>__turn"}.
  std::vector<std::string> aux_links, aux_joints;
  bool needs_check = false;
};

struct RobotTree {
  std::string name;    ///< the robot's name: the source's base name, XML-clean, "kinex" when empty
  std::string units;   ///< the model's unit
  double scale = 1;    ///< metres per model unit
  double density = 1000;
  std::vector<TreeLink> links;    ///< [0] is the added world link "kinex_world"
  std::vector<TreeJoint> joints;  ///< the model's (tree order of the model), then the fixed world joints
  /// Pairs of link indices (a < b, world excluded) whose bounding boxes, grown by the contact tolerance,
  /// overlap: the touching neighbours whose contacts a simulator should not compute (the pose as given
  /// often overlaps, and a simulator's convex hulls overlap wherever a part sits in another's bore).
  std::vector<std::pair<std::size_t, std::size_t>> neighbours;
  std::vector<std::string> warnings;  ///< one line each, naming the joint, link or part
  /// Joints of `link` (indices into joints) in tree order.
  std::vector<std::size_t> child_joints(std::size_t link) const;
};

/// Builds the tree. Frames: a root's frame is the input frame; any other link's frame is the input
/// frame moved to its joint's axis point (same orientation, so every joint origin is a translation and
/// every axis the model's unit direction). Lengths are scaled by the model's unit (mm 0.001, cm 0.01, in
/// 0.0254, m 1).
///
/// Mass properties at `opt.density`: each part's volume, centre of mass and inertia tensor by the
/// divergence theorem over its triangles, summed over the link's parts. A part whose mesh is not closed
/// and consistently oriented (an open or non-manifold CAD export), whose volume is not positive, or whose
/// volume exceeds that of its convex hull (overlapping shells: a self-intersecting mesh) gets a warning and
/// its convex hull's properties instead; a flat part (no hull volume) those of its bounding box with
/// every side at least 1% of the longest. A tiny isotropic term (1e-6 of the trace) keeps every tensor
/// strictly positive definite and strictly within the triangle inequality, as simulators check.
/// A link without triangles gets 1e-6 kg and 1e-12 kg m^2.
///
/// Joints: a joint that would give a link a second parent or close a loop cannot be expressed in a tree:
/// it is left out with a warning. Limits: a turn free on both sides (or not measured) stays free; a turn
/// stopped on one side only gets one full turn to the other (a warning); a slide side not measured spans
/// the assembly's bounding-box diagonal (a warning).
///
/// Throws InputError on a model it cannot write: an unknown or repeated link name, a part not in the
/// assembly, a joint naming an unknown link, a non-finite axis or limit, a zero axis direction, lower
/// limit above upper, an unknown unit; UsageError for a density that is not finite and positive.
RobotTree build_robot_tree(const Model& m, const Assembly& a, const ExportOptions& opt = {});

/// The name shown in one-line warnings: quoted, cleaned of what XML cannot hold.
std::string display_name(const std::string& s);
/// The name with what XML 1.0 cannot hold (invalid UTF-8, control characters but tab, LF, CR) as '_'.
std::string xml_clean(const std::string& s);
/// Escaped for a double-quoted XML attribute or element text.
std::string xml_attr(const std::string& s);
/// Shortest text that reads back as the same double; never "-0".
std::string num(double v);
/// "x y z" with num().
std::string num3(const Eigen::Vector3d& v);

/// Writes one model file and, unless `with_meshes` is false, each link's mesh as binary STL into the
/// folder `<stem>_meshes/` beside it (created if needed; `path`'s folder must exist). The meshes go first
/// and the model file last, each atomically; `text` is called with the meshes folder's name (relative
/// to the model file) to make the model file's content. On failure the files this call wrote are
/// removed again, and the folder if it created it and it is empty. Returns every file written.
std::vector<std::string> write_model_files(const RobotTree& t, const std::string& path, bool with_meshes,
                                           const std::function<std::string(const std::string& folder)>& text);

}  // namespace kx
