// PCL's own cylinder fit, as a peer for benchmarks: normals by pcl::NormalEstimation and a RANSAC
// cylinder by pcl::SACSegmentationFromNormals. No PCL type crosses this boundary.
#pragma once

#include "kx/core/assembly.h"

#include <Eigen/Core>

namespace kx::cloud {

/// Unit normals of P as PCL computes them: pcl::NormalEstimation<PointXYZ, Normal> over a
/// pcl::search::KdTree, k nearest neighbours (the point itself included), oriented towards PCL's default
/// viewpoint (the origin of the cloud's centred frame), not outward. Rows PCL gives no normal are NaN.
/// Throws UsageError for k < 3.
Vertices pcl_normals(const Vertices& P, int k = 16);

/// A cylinder as PCL's RANSAC reports it (coefficients after its optimisation).
struct PclCylinder {
  bool ok = false;                                        ///< PCL found a model
  Eigen::Vector3d point = Eigen::Vector3d::Zero();        ///< a point of the axis
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();   ///< unit axis direction
  double radius = 0;
  int inliers = 0;                                        ///< points within the threshold of the final model
};

/// Fits a cylinder to points P with normals N (rows with a non-finite normal are left out) through
/// pcl::SACSegmentationFromNormals<PointXYZ, Normal>: SACMODEL_CYLINDER, SAC_RANSAC,
/// setOptimizeCoefficients(true), the given distance threshold, normal distance weight, iteration limit
/// and radius limits [radius_min, radius_max]. The points are handed to PCL about their centroid (PCL
/// works in float). PCL's generator has a fixed seed (12345); `seed` shuffles the order of the points
/// it draws from (0: as given), so different seeds give different RANSAC samples, each reproducible.
/// Throws UsageError when N does not match P.
PclCylinder pcl_fit_cylinder(const Vertices& P, const Vertices& N, double distance_threshold, double radius_min,
                             double radius_max, double normal_distance_weight = 0.1, int max_iterations = 10000,
                             unsigned seed = 1);

}  // namespace kx::cloud
