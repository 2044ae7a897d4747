// URDF output of a kinetic model: one tree of links with meshes, joints and inertials, in metres.
#pragma once

#include "kx/core/files.h"
#include "kx/export/tree.h"

#include "kx/core/assembly.h"
#include "kx/model/model.h"

#include <string>
#include <vector>

namespace kx {

using UrdfResult = ExportResult;

struct UrdfOptions {
  /// How the URDF names its meshes: "" relative to the URDF ("<stem>_meshes/<file>.stl"), "file" absolute
  /// file:// URIs, "package://NAME" as "package://NAME/<stem>_meshes/<file>.stl" (ROS tools).
  std::string mesh_uri;
};

/// UsageError unless `uri` is "", "file" or "package://NAME".
void check_mesh_uri(const std::string& uri);

/// Writes `path` (the URDF) and one binary STL per link with triangles into the folder `<stem>_meshes/`
/// beside it (created if needed; its parent must exist), referenced relatively as
/// "<stem>_meshes/<file>.stl". The meshes are written first and the URDF last, each atomically; on failure
/// the files this call wrote are removed again.
///
/// Tree: an added root link "kinex_world" holds every model root (and any other link no joint reaches)
/// by a fixed joint "kinex_world__<root>". A joint that would give a link a second parent, or close a
/// loop, cannot be expressed in a tree: it is left out with a warning.
///
/// Frames: a root's link frame is the input frame; any other link's frame is the input frame moved to
/// its joint's axis point (same orientation, so every joint origin is a translation with rpy 0 and
/// every axis is the model's unit direction). Link meshes are the link's parts' triangles expressed in
/// that frame, in metres.
///
/// Units: lengths are scaled by the model's unit (mm 0.001, cm 0.01, in 0.0254, m 1) in origins, limits
/// and mesh vertices; angles stay radians.
///
/// Joints:
/// - revolute: "continuous" without limits (or with both sides free); "revolute" with
///   <limit lower upper effort velocity> otherwise, a missing side put one full turn from the other
///   (a single stop) with a warning.
/// - prismatic: "prismatic"; a missing side of the travel becomes the assembly's bounding-box diagonal
///   with a warning "joint X: no measured travel...; URDF limit set to ...".
/// - cylindrical: "<joint>__slide" (prismatic, as above) into an added link "<child>__slide", then
///   "<joint>__turn" (continuous, or revolute from turn_limits) into the child.
/// - spherical: "<joint>__x", "<joint>__y", "<joint>__z" (continuous about x, y, z of the input frame)
///   through the added links "<child>__x" and "<child>__y", with a warning.
/// - planar: "planar" with axis = the plane's normal.
/// effort and velocity limits are placeholders (kinex measures geometry only).
///
/// Inertials on every link, written explicitly (full tensor about the centre of mass): the tree's
/// (build_robot_tree: from the meshes at ExportOptions::density). Added links get a tiny positive mass and
/// inertia.
///
/// Names: link and joint names are XML-escaped in attributes (control characters and invalid UTF-8,
/// which XML cannot hold, become '_'; names that then coincide get _2, _3). Mesh file names are
/// safe_file_name(link name) + ".stl", uniquified with _2, _3 on a (case-insensitive) collision, so
/// nothing is written outside the meshes folder.
///
/// No <mimic> is ever written: kinex reads no coupling between joints.
///
/// Throws InputError on I/O failure, and on a model it cannot write (see build_robot_tree); UsageError
/// for a bad mesh_uri.
UrdfResult write_urdf(const RobotTree& t, const std::string& path, const UrdfOptions& opt = {});
/// build_robot_tree, then the above; the tree's warnings first in the result.
UrdfResult write_urdf(const Model& m, const Assembly& a, const std::string& path, const ExportOptions& eo = {},
                      const UrdfOptions& opt = {});

}  // namespace kx
