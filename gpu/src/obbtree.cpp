#include "obbtree.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace kx::gpu {

bool obb_overlap(const Obb& a, const Obb& b, const Rigid& b_in_a, double margin) {
  // Separating-axis test (Gottschalk et al.), with b's box expressed in a's axes.
  const Eigen::Matrix3d Rb = b_in_a.R * b.R;            // b's axes in the common frame
  const Eigen::Vector3d cb = b_in_a.R * b.c + b_in_a.t;  // b's centre in the common frame
  const Eigen::Matrix3d R = a.R.transpose() * Rb;        // b's axes in a's box frame
  const Eigen::Vector3d T = a.R.transpose() * (cb - a.c);
  Eigen::Matrix3d AbsR = R.cwiseAbs().array() + 1e-12;  // guards near-parallel edge axes
  const Eigen::Vector3d& ea = a.e;
  const Eigen::Vector3d& eb = b.e;
  for (int i = 0; i < 3; ++i)
    if (std::abs(T[i]) > ea[i] + eb.dot(AbsR.row(i)) + margin) return false;
  for (int j = 0; j < 3; ++j)
    if (std::abs(T.dot(R.col(j))) > ea.dot(AbsR.col(j)) + eb[j] + margin) return false;
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = ea[i1] * AbsR(i2, j) + ea[i2] * AbsR(i1, j);
      const double rb = eb[j1] * AbsR(i, j2) + eb[j2] * AbsR(i, j1);
      const double d = std::abs(T[i2] * R(i1, j) - T[i1] * R(i2, j));
      // The axis a_i x b_j is not unit length: scale the margin by its length.
      const double len = std::sqrt(std::max(0.0, 1.0 - R(i, j) * R(i, j)));
      if (d > ra + rb + margin * len) return false;
    }
  }
  return true;
}

ObbF ObbF::pack(const Obb& b) {
  ObbF f;
  for (int i = 0; i < 3; ++i) {
    f.r0[i] = static_cast<float>(b.R(i, 0));
    f.r1[i] = static_cast<float>(b.R(i, 1));
    f.c[i] = static_cast<float>(b.c[i]);
  }
  // Float rounding of the centre, the axes (not quite orthonormal) and the extents moves a corner by
  // at most a few float epsilons (1.2e-7) of |c| + |e|: grow the extents by 1e-6 of that.
  const double slack = 1e-6 * (b.c.cwiseAbs().maxCoeff() + b.e.sum()) + 1e-30;
  for (int i = 0; i < 3; ++i) f.e[i] = static_cast<float>(b.e[i] + slack);
  return f;
}

Obb ObbF::unpack() const {
  Obb b;
  for (int i = 0; i < 3; ++i) {
    b.R(i, 0) = r0[i];
    b.R(i, 1) = r1[i];
    b.c[i] = c[i];
    b.e[i] = e[i];
  }
  b.R.col(2) = b.R.col(0).cross(b.R.col(1));
  return b;
}

ObbTree::ObbTree(const Vertices& V, const Faces& F, int leaf_size) : V_(V), F_(F) {
  const auto n = static_cast<std::uint32_t>(F.rows());
  order_.resize(n);
  std::vector<Eigen::Vector3f> centroids(n);  // only orders the split: single precision is enough
  for (std::uint32_t f = 0; f < n; ++f) {
    order_[f] = f;
    centroids[f] = ((V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))).transpose() / 3.0).cast<float>();
  }
  // Leaves hold at least half a leaf (see build), so there are at most 2 n / (leaf / 2) + 1 nodes.
  nodes_.reserve(2 * (n / static_cast<std::uint32_t>(std::max(1, leaf_size / 2)) + 1) + 1);
  if (n > 0) {
    nodes_.emplace_back();
    build(0, 0, n, std::max(1, leaf_size), centroids);
  }
}

Obb ObbTree::fit(std::uint32_t first, std::uint32_t count, const std::vector<Eigen::Vector3f>& centroids) const {
  // Axes from the covariance of the triangles' centroids (corners for a handful of triangles, where
  // centroids are too few to span the box); extents from projecting every corner.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  if (count >= 16) {
    for (std::uint32_t i = first; i < first + count; ++i) mean += centroids[order_[i]].cast<double>();
    mean /= count;
    for (std::uint32_t i = first; i < first + count; ++i) {
      const Eigen::Vector3d d = centroids[order_[i]].cast<double>() - mean;
      C += d * d.transpose();
    }
  } else {
    for (std::uint32_t i = first; i < first + count; ++i)
      for (int k = 0; k < 3; ++k) mean += V_.row(F_(order_[i], k)).transpose();
    mean /= 3.0 * count;
    for (std::uint32_t i = first; i < first + count; ++i)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d d = V_.row(F_(order_[i], k)).transpose() - mean;
        C += d * d.transpose();
      }
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(C);
  Obb b;
  b.R = es.eigenvectors();
  if (!b.R.allFinite() || std::abs(std::abs(b.R.determinant()) - 1.0) > 1e-6) b.R.setIdentity();
  if (b.R.determinant() < 0) b.R.col(2) = -b.R.col(2);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  const Eigen::Matrix3d Rt = b.R.transpose();
  for (std::uint32_t i = first; i < first + count; ++i)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = Rt * V_.row(F_(order_[i], k)).transpose();
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  b.c = b.R * (0.5 * (lo + hi));
  b.e = 0.5 * (hi - lo);
  return b;
}

void ObbTree::build(std::uint32_t id, std::uint32_t first, std::uint32_t count, int leaf_size, std::vector<Eigen::Vector3f>& centroids) {
  const Obb box = fit(first, count, centroids);
  nodes_[id].box = ObbF::pack(box);
  if (count <= static_cast<std::uint32_t>(leaf_size)) {
    nodes_[id].first = first;
    nodes_[id].count = count;
    return;
  }
  int axis = 0;
  box.e.maxCoeff(&axis);
  const Eigen::Vector3d dir = box.R.col(axis);
  double mean = 0;
  for (std::uint32_t i = first; i < first + count; ++i) mean += dir.dot(centroids[order_[i]].cast<double>());
  mean /= count;
  auto* b = order_.data() + first;
  auto* e = b + count;
  auto* mid = std::partition(b, e, [&](std::uint32_t f) { return dir.dot(centroids[f].cast<double>()) < mean; });
  // The mean splits space well, but a side smaller than half a leaf makes the tree deep in nodes and
  // memory for nothing: then split at the median.
  const auto small = static_cast<long>(leaf_size) / 2;
  if (mid - b < small || e - mid < small) {
    mid = b + count / 2;
    std::nth_element(b, mid, e, [&](std::uint32_t x, std::uint32_t y) { return dir.dot(centroids[x].cast<double>()) < dir.dot(centroids[y].cast<double>()); });
  }
  const auto nleft = static_cast<std::uint32_t>(mid - b);
  const auto l = static_cast<std::uint32_t>(nodes_.size());
  nodes_.emplace_back();
  nodes_.emplace_back();
  nodes_[id].first = l;  // children adjacent: right = l + 1
  nodes_[id].count = 0;
  build(l, first, nleft, leaf_size, centroids);
  build(l + 1, first + nleft, count - nleft, leaf_size, centroids);
}

}  // namespace kx::gpu
