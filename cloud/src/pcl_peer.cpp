// PCL's normals and RANSAC cylinder, as a benchmark peer (see pcl_peer.h).
#include "kx/cloud/pcl_peer.h"

#include "internal.h"

#include <pcl/ModelCoefficients.h>
#include <pcl/PointIndices.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>
#include <vector>

namespace kx::cloud {
namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
using Normals = pcl::PointCloud<pcl::Normal>;

pcl::PointXYZ to_point(const Eigen::RowVector3d& q) {
  return {static_cast<float>(q(0)), static_cast<float>(q(1)), static_cast<float>(q(2))};
}

}  // namespace

Vertices pcl_normals(const Vertices& P, int k) {
  if (k < 3) throw UsageError("pcl_normals: k must be at least 3, got " + std::to_string(k));
  quiet_pcl();
  const Eigen::Index n = P.rows();
  Vertices N(n, 3);
  N.setConstant(std::nan(""));
  if (n < k) return N;
  const Eigen::RowVector3d c = P.colwise().mean();
  auto cloud = pcl::make_shared<Cloud>();
  cloud->resize(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) (*cloud)[static_cast<std::size_t>(i)] = to_point(P.row(i) - c);
  auto tree = pcl::make_shared<pcl::search::KdTree<pcl::PointXYZ>>(false);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(cloud);
  ne.setSearchMethod(tree);
  ne.setKSearch(k);
  Normals out;
  ne.compute(out);
  for (Eigen::Index i = 0; i < n; ++i) {
    const pcl::Normal& m = out[static_cast<std::size_t>(i)];
    const Eigen::Vector3d v(m.normal_x, m.normal_y, m.normal_z);
    if (v.allFinite() && v.norm() > 0) N.row(i) = v.normalized().transpose();
  }
  return N;
}

PclCylinder pcl_fit_cylinder(const Vertices& P, const Vertices& N, double distance_threshold, double radius_min,
                             double radius_max, double normal_distance_weight, int max_iterations, unsigned seed) {
  if (N.rows() != P.rows()) throw UsageError("pcl_fit_cylinder: " + std::to_string(N.rows()) + " normals for " + std::to_string(P.rows()) + " points");
  quiet_pcl();
  PclCylinder r;
  std::vector<Eigen::Index> order;
  order.reserve(static_cast<std::size_t>(P.rows()));
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (N.row(i).allFinite() && N.row(i).norm() > 0) order.push_back(i);
  if (order.size() < 3) return r;
  if (seed != 0) {
    std::mt19937 g(seed);
    std::shuffle(order.begin(), order.end(), g);
  }
  Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
  for (const Eigen::Index i : order) c += P.row(i);
  c /= static_cast<double>(order.size());

  auto cloud = pcl::make_shared<Cloud>();
  auto normals = pcl::make_shared<Normals>();
  cloud->resize(order.size());
  normals->resize(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    (*cloud)[k] = to_point(P.row(order[k]) - c);
    const Eigen::RowVector3d m = N.row(order[k]).normalized();
    (*normals)[k] = pcl::Normal(static_cast<float>(m(0)), static_cast<float>(m(1)), static_cast<float>(m(2)));
  }

  pcl::SACSegmentationFromNormals<pcl::PointXYZ, pcl::Normal> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_CYLINDER);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setNormalDistanceWeight(normal_distance_weight);
  seg.setMaxIterations(max_iterations);
  seg.setDistanceThreshold(distance_threshold);
  seg.setRadiusLimits(radius_min, radius_max);
  seg.setInputCloud(cloud);
  seg.setInputNormals(normals);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeff;
  seg.segment(inliers, coeff);
  if (coeff.values.size() != 7 || inliers.indices.empty()) return r;
  const Eigen::Vector3d p(coeff.values[0], coeff.values[1], coeff.values[2]), d(coeff.values[3], coeff.values[4], coeff.values[5]);
  if (!p.allFinite() || !d.allFinite() || d.norm() == 0 || !std::isfinite(coeff.values[6])) return r;
  r.ok = true;
  r.point = p + c.transpose();
  r.direction = d.normalized();
  r.radius = coeff.values[6];
  r.inliers = static_cast<int>(inliers.indices.size());
  return r;
}

}  // namespace kx::cloud
