// MJCF (MuJoCo) output of a kinetic model: nested bodies with meshes, explicit inertials and joints.
#pragma once

#include "kx/export/tree.h"

#include <string>

namespace kx {

/// Writes `path` (MJCF, for MuJoCo 2.2 and later) and the tree's meshes into `<stem>_meshes/` beside it
/// (write_model_files), referenced relative to the model file.
///
/// - `<compiler angle="radian" inertiafromgeom="false">`: angles in radians; every body's inertial is the
///   tree's, written explicitly (`<inertial pos mass fullinertia>`), so MuJoCo never derives one from a mesh.
/// - One body per link, nested as the tree: a root is a body of the worldbody without a joint (welded to
///   the world); a child's body sits at its joint's axis point (`pos`, in its parent's frame; no rotation).
/// - Joints at the body origin, axes the model's direction: revolute `hinge` (`limited` with `range` where
///   limited), prismatic `slide` (always limited), cylindrical a `slide` and a `hinge` on the same axis in
///   one body (the tree's auxiliary joint names), spherical `ball`, planar two `slide`s in the plane and a
///   `hinge` about its normal.
/// - One mesh geom per link with triangles, coloured by link. Bodies, geoms and meshes take the link's
///   name; a link named "world" (MuJoCo's world body) becomes "kx_world" (made unique). A link whose mesh
///   is flat (MuJoCo collides convex hulls, and a sheet has none) gets its bounding box, every side at
///   least 1% of the longest, as a box geom instead, with a warning.
/// - `<contact><exclude>` for every pair of the tree's neighbours (overlapping bounding boxes): MuJoCo
///   collides convex hulls, which overlap wherever a part sits in another's bore.
/// - Gravity -9.81 m/s^2 along z of the input frame (the default): the input says nothing about up.
///
/// Throws as write_model_files does.
ExportResult write_mjcf(const RobotTree& t, const std::string& path);

}  // namespace kx
