// URDF output of a kinetic model: one tree of links with meshes, joints and inertials, in metres.
#pragma once

#include "kx/core/files.h"

#include "kx/mesh/mesh.h"
#include "kx/model/model.h"

#include <string>
#include <vector>

namespace kx {

struct UrdfResult {
  std::vector<std::string> warnings;  ///< one line each, naming the joint or link
  std::vector<std::string> files;     ///< every file written: the meshes, then the URDF
};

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
/// Inertials on every link: mass = |mesh volume| x 1000 kg/m^3; inertia = diagonal, that of a solid box
/// filling the link's bounding box, about the box centre (the inertial origin). Added links get a tiny
/// positive mass and inertia.
///
/// Names: link and joint names are XML-escaped in attributes (control characters and invalid UTF-8,
/// which XML cannot hold, become '_'; names that then coincide get _2, _3). Mesh file names are
/// safe_file_name(link name) + ".stl", uniquified with _2, _3 on a (case-insensitive) collision, so
/// nothing is written outside the meshes folder.
///
/// Throws InputError on I/O failure, and on a model it cannot write: an unknown or repeated link
/// name, a part not in the assembly, a joint of unknown type or naming an unknown link, a non-finite
/// axis or limit, a zero axis direction, lower limit above upper, an unknown unit.
UrdfResult write_urdf(const Model& m, const Assembly& a, const std::string& path);

}  // namespace kx
