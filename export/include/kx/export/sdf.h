// SDF 1.9 (Gazebo, sdformat) output of a kinetic model: one model of links with meshes, inertials and joints.
#pragma once

#include "kx/export/tree.h"

#include <string>

namespace kx {

/// Writes `path` (SDFormat 1.9) and the tree's meshes into `<stem>_meshes/` beside it (write_model_files),
/// referenced by relative URIs.
///
/// - One `<model>`; each link posed in the model frame (the input frame, metres) at its frame origin, no
///   rotation; its inertial explicit (pose of the centre of mass in the link frame, full tensor); one
///   visual and one collision mesh. The tree's world link is SDF's own `world`: every root hangs on it by
///   a fixed joint.
/// - Joints: their frames are the child link's (SDF's default), so the joint origin is the axis point;
///   axes are written `expressed_in="__model__"` (the model's unit direction). revolute `revolute` with
///   `<limit>` where limited, else `continuous`; prismatic `prismatic` (always limited, metres);
///   cylindrical `prismatic` into an added link, then `revolute`/`continuous`; spherical `ball`; planar
///   two `prismatic`s in the plane through two added links, then `continuous` about the normal. Added
///   links carry a tiny placeholder mass.
/// - Names: SDF keeps links and joints in one namespace and reserves `world`, names with "::" and names
///   that start and end with "__": such names get '_' for ':' and a "kx_" prefix, and every name is unique
///   across links and joints (_2, _3 ...).
///
/// Throws as write_model_files does.
ExportResult write_sdf(const RobotTree& t, const std::string& path);

}  // namespace kx
