// The point-cloud side of joint extraction: a cloud assembly seen through fit::Geometry.
//
// Contacts are points of one part near the other's surface with opposed normals; the surface near a
// point is the local plane of its nearest neighbours in the other cloud (their centroid and mean
// normal), which averages the noise of single points. Trial motions measure penetration against those
// local planes, as the increase over the pose as given, and count a collision only where a handful of
// points agree, so single noisy points decide nothing.
#pragma once

#include "kx/cloud/cloud.h"
#include "kx/fit/geometry.h"

#include <memory>

namespace kx::cloud {

/// What the geometry measured of the clouds when it was built.
struct CloudStats {
  double spacing = 0;  ///< median nearest-neighbour distance, over all parts
  double noise = 0;    ///< robust rms of the points' distances from their local planes, over all parts
};

/// The tolerance a cloud assembly gets by default (CLI.md: from the point spacing): the larger of half
/// the spacing and four times the measured noise.
double default_tolerance(const CloudStats& s);

/// Builds one k-d tree per part (FLANN) and the per-point areas. The assembly must outlive the result.
std::unique_ptr<fit::Geometry> cloud_geometry(const CloudAssembly& c, CloudStats* stats = nullptr);

}  // namespace kx::cloud
