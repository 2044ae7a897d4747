// Exact axes from a STEP file's B-rep faces: where a contact lies on cylindrical, conical or toroidal
// faces, the face's own axis; where a flat ring was read, the circle of a plane face's edge. The mesh
// fit that found the axis stays as the cross-check (cue_agreement_deg).
#pragma once

#include "kx/fit/geometry.h"

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace kx::fit {

/// The fields of a pair's axis reading that a B-rep cue refines.
struct AxisReadingRef {
  std::string& cue;                          ///< cylinder | ring | two_rings in; brep_cylinder | brep_circle out
  Eigen::Vector3d& point;                    ///< the axis point nearest the contact's centroid
  Eigen::Vector3d& direction;
  std::optional<double>& radius;
  std::optional<double>& cue_agreement_deg;  ///< raised to the angle between the mesh fit and the B-rep axis
};

/// Replaces a mesh-read axis (`cue` cylinder, ring or two_rings) by the exact one of the B-rep faces
/// the contact `cs` lies on, when the parts have B-rep faces and one of them agrees with the mesh fit
/// (within `max_deg`, and its axis passes within a few tolerances of the mesh axis at the centroid).
/// Returns whether it did.
bool apply_brep_cue(const Geometry& g, const std::vector<const Contact*>& cs, const Eigen::Vector3d& centroid, double tolerance,
                    double max_deg, AxisReadingRef r);

}  // namespace kx::fit
