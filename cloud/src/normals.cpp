// Normals of a point cloud (PCL's plane fit of the k nearest neighbours over a FLANN k-d tree), their
// outward orientation (Hoppe et al., "Surface reconstruction from unorganized points", 1992: propagation
// along the minimum spanning tree of the k-NN graph, corrected where a voxel grid of the points sees the
// outside on one side of a point), and the point spacing.
//
// The neighbours are searched with FLANN directly, once per point, and shared by the normal fit and the
// orientation graph: PCL's search wrapper (pcl::search::KdTree, which NormalEstimation queries) opens an
// OpenMP parallel region for every single query in Debian's build, which costs about 4 us a query, three
// times the search itself. The normal of each neighbourhood is pcl::computePointNormal, the routine
// NormalEstimation applies to the same neighbours.
#include "kx/core/morton.h"
#include "kx/core/parallel.h"
#include "kx/cloud/cloud.h"

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <thread>
#include <vector>

namespace kx::cloud {
namespace {

// Runs body(i) for i in [0, n) on every core, in contiguous chunks of at least 1024.
template <class F>
void parallel_points(std::size_t n, F&& body) {
  const std::size_t chunks = std::min<std::size_t>(hardware_threads(), std::max<std::size_t>(1, n / 1024));
  parallel_ranges(
      n,
      [&](std::size_t lo, std::size_t hi) {
        for (std::size_t i = lo; i < hi; ++i) body(i);
      },
      chunks);
}

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

// The points in Morton (Z-curve) order of their bounding box: neighbours in space are mostly neighbours
// in memory, which makes the k-d tree searches and the graph walks several times faster on large clouds
// than in the order of the file (often random for scans and samples).
std::vector<Eigen::Index> spatial_order(const Vertices& P) {
  const Eigen::Index n = P.rows();
  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
  if (n == 0) return order;
  const Eigen::RowVector3d lo = P.colwise().minCoeff(), ext = P.colwise().maxCoeff() - lo;
  const double scale = ext.maxCoeff() > 0 ? 2097151.0 / ext.maxCoeff() : 0;  // 21 bits per axis
  std::vector<std::uint64_t> code(static_cast<std::size_t>(n));
  auto cell = [&](Eigen::Index i, int a) { return static_cast<std::uint64_t>((P(i, a) - lo(a)) * scale); };
  for (Eigen::Index i = 0; i < n; ++i) code[static_cast<std::size_t>(i)] = morton_code(cell(i, 0), cell(i, 1), cell(i, 2));
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
    return code[static_cast<std::size_t>(a)] < code[static_cast<std::size_t>(b)];
  });
  return order;
}

Vertices rows_in(const Vertices& P, const std::vector<Eigen::Index>& order) {
  Vertices Q(P.rows(), 3);
  for (std::size_t i = 0; i < order.size(); ++i) Q.row(static_cast<Eigen::Index>(i)) = P.row(order[i]);
  return Q;
}

// The part's points as PCL points, about their centroid (so float keeps the resolution of doubles far
// from the origin).
Cloud to_pcl(const Vertices& P) {
  const Eigen::RowVector3d c = P.colwise().mean();
  Cloud cloud;
  cloud.resize(static_cast<std::size_t>(P.rows()));
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::RowVector3d q = P.row(i) - c;
    cloud[static_cast<std::size_t>(i)] = pcl::PointXYZ(static_cast<float>(q(0)), static_cast<float>(q(1)), static_cast<float>(q(2)));
  }
  return cloud;
}

// The k nearest points of every point of the cloud (itself among them), k per row; squared distances in d2
// when given. An exact search over a single k-d tree, run on every core.
std::vector<int> all_knn(const Cloud& cloud, int k, std::vector<float>* d2 = nullptr) {
  const std::size_t n = cloud.size(), kk = static_cast<std::size_t>(k);
  std::vector<float> xyz(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    xyz[3 * i] = cloud[i].x;
    xyz[3 * i + 1] = cloud[i].y;
    xyz[3 * i + 2] = cloud[i].z;
  }
  flann::KDTreeSingleIndex<flann::L2_Simple<float>> index(flann::Matrix<float>(xyz.data(), n, 3), flann::KDTreeSingleIndexParams(12, false));
  index.buildIndex();
  std::vector<int> nbr(n * kk, -1);
  if (d2) d2->assign(n * kk, std::numeric_limits<float>::infinity());
  const flann::SearchParams params(-1, 0, false);
  parallel_points(n, [&](std::size_t i) {
    thread_local std::vector<std::size_t> idx;
    thread_local std::vector<float> dist;
    idx.resize(kk);
    dist.resize(kk);
    flann::KNNSimpleResultSet<float> rs(kk);
    index.findNeighbors(rs, &xyz[3 * i], params);
    rs.copy(idx.data(), dist.data(), kk, false);
    for (std::size_t a = 0; a < kk && a < n; ++a) {
      nbr[i * kk + a] = static_cast<int>(idx[a]);
      if (d2) (*d2)[i * kk + a] = dist[a];
    }
  });
  return nbr;
}

std::string where(const CloudPart& p) { return p.source.empty() ? "part '" + p.name + "'" : p.source + " (part '" + p.name + "')"; }

// Which side of a surface is open to the outside, read from a voxel grid of the part's points: every cell
// whose centre lies within the reach R of a point is surface (R, the median distance to the k-th
// neighbour, closes the gaps between random samples), the empty cells reached from the grid's border
// (through empty cells a cell clear of the surface's, then the cell beside them) are outside, the other
// empty cells inside (a solid's interior, or a cavity closed at this resolution). The cells are R / 2 wide. From a point, a walk along its normal's line leaves the
// surface's cells within R and a cell of it on either side of a lone sheet of surface. A point votes for
// the side where its walk comes out into the outside when the other side's comes out inside. Where both
// come out outside (a wall thinner than the cells), neither does (a face against another body, a closed
// pocket), or one goes on through another sheet behind the point (a thin wall, a hollow's far side), it
// gives no vote. Nor does any point of a body whose shell the samples leave open somewhere (a random gap
// wider than about 2 R and three cells): its inside is then reached from the border, and no walk comes
// out inside. No vote is taken where the other side is blocked by another sheet: on a thin plate at the
// foot of a rib the walk outward runs along the rib's face and the walk through the plate comes out
// outside, which would vote the wrong way.
class OutsideGrid {
 public:
  // reach: R (model units). Cells R / 2 wide, or wider where the grid would hold over kMaxCells of them.
  OutsideGrid(const Vertices& P, double reach) {
    if (P.rows() == 0 || !(reach > 0) || !std::isfinite(reach)) return;
    const Eigen::RowVector3d lo = P.colwise().minCoeff(), hi = P.colwise().maxCoeff();
    double cell = reach / 2;
    auto size = [&](double h) {
      for (int a = 0; a < 3; ++a) dim_[a] = static_cast<long>(std::ceil((hi(a) - lo(a)) / h)) + 2 * kMargin + 1;
      return static_cast<double>(dim_[0]) * static_cast<double>(dim_[1]) * static_cast<double>(dim_[2]);
    };
    for (int tries = 0; size(cell) > kMaxCells && tries < 64; ++tries) cell *= 1.25;
    if (size(cell) > kMaxCells) return;
    h_ = cell;
    r_ = std::max(reach, cell);
    const long span = static_cast<long>(std::ceil(r_ / h_));
    if (span + 1 >= kMargin) return;
    lo_ = lo - Eigen::RowVector3d::Constant(kMargin * cell);
    cells_.assign(static_cast<std::size_t>(dim_[0] * dim_[1] * dim_[2]), kEmpty);
    const double r2 = r_ * r_;
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      long c[3];
      for (int a = 0; a < 3; ++a) c[a] = static_cast<long>(std::floor((P(i, a) - lo_(a)) / h_));
      for (long x = c[0] - span; x <= c[0] + span; ++x)
        for (long y = c[1] - span; y <= c[1] + span; ++y)
          for (long z = c[2] - span; z <= c[2] + span; ++z) {
            const Eigen::RowVector3d centre = lo_ + h_ * Eigen::RowVector3d(x + 0.5, y + 0.5, z + 0.5);
            if ((centre - P.row(i)).squaredNorm() <= r2) cells_[index(x, y, z)] = kSurface;
          }
    }
    // Outside: flooded from a corner through the empty cells at least a cell away from the surface's (the
    // margin is wider than a point's reach and that cell), then one cell further towards the surface. So
    // the outside does not leak through a gap in the surface's cells narrower than about three cells.
    std::vector<std::uint8_t> near(cells_.size(), 0);
    for (long x = 0; x < dim_[0]; ++x)
      for (long y = 0; y < dim_[1]; ++y)
        for (long z = 0; z < dim_[2]; ++z) {
          if (cells_[index(x, y, z)] != kSurface) continue;
          any_in_cube(x, y, z, [&](std::size_t j) { return near[j] = 1, false; });
        }
    std::vector<std::uint32_t> stack{0};  // at most kMaxCells cells
    cells_[0] = kOutside;
    while (!stack.empty()) {
      const std::size_t q = stack.back();
      stack.pop_back();
      const long x = static_cast<long>(q) / (dim_[1] * dim_[2]), y = (static_cast<long>(q) / dim_[2]) % dim_[1], z = static_cast<long>(q) % dim_[2];
      const long nb[6][3] = {{x - 1, y, z}, {x + 1, y, z}, {x, y - 1, z}, {x, y + 1, z}, {x, y, z - 1}, {x, y, z + 1}};
      for (const auto& c : nb) {
        if (c[0] < 0 || c[1] < 0 || c[2] < 0 || c[0] >= dim_[0] || c[1] >= dim_[1] || c[2] >= dim_[2]) continue;
        const std::size_t j = index(c[0], c[1], c[2]);
        if (cells_[j] != kEmpty || near[j]) continue;
        cells_[j] = kOutside;
        stack.push_back(static_cast<std::uint32_t>(j));
      }
    }
    // The band: an empty cell next to the surface is outside where an outside cell lies among its 26
    // neighbours (the same cube the band was drawn with).
    std::vector<std::uint32_t> band;
    for (long x = 0; x < dim_[0]; ++x)
      for (long y = 0; y < dim_[1]; ++y)
        for (long z = 0; z < dim_[2]; ++z) {
          const std::size_t i = index(x, y, z);
          if (cells_[i] != kEmpty || !near[i]) continue;
          if (any_in_cube(x, y, z, [&](std::size_t j) { return cells_[j] == kOutside && !near[j]; })) band.push_back(static_cast<std::uint32_t>(i));
        }
    for (std::uint32_t i : band) cells_[i] = kOutside;
  }

  // +1 where p's normal n points to the outside and -n inside, -1 the other way round, 0 otherwise.
  int vote(const Eigen::RowVector3d& p, const Eigen::RowVector3d& n) const {
    if (cells_.empty()) return 0;
    const int plus = side(p, n), minus = side(p, -n);
    if (plus == kOutside && minus == kEmpty) return 1;
    if (minus == kOutside && plus == kEmpty) return -1;
    return 0;
  }

 private:
  static constexpr unsigned char kEmpty = 0, kSurface = 1, kOutside = 2;
  static constexpr long kMargin = 4;
  static constexpr double kMaxCells = 1 << 23;

  std::size_t index(long x, long y, long z) const { return static_cast<std::size_t>((x * dim_[1] + y) * dim_[2] + z); }

  // Whether f(cell) holds for some cell of the 3 x 3 x 3 cube about (x, y, z) within the grid; stops at
  // the first that does.
  template <class F>
  bool any_in_cube(long x, long y, long z, F&& f) const {
    for (long u = std::max(0L, x - 1); u <= std::min(dim_[0] - 1, x + 1); ++u)
      for (long v = std::max(0L, y - 1); v <= std::min(dim_[1] - 1, y + 1); ++v)
        for (long w = std::max(0L, z - 1); w <= std::min(dim_[2] - 1, z + 1); ++w)
          if (f(index(u, v, w))) return true;
    return false;
  }

  // The first cell off the surface along p + t d, t up to R and one cell (in steps of half a cell):
  // kOutside or kEmpty (inside); kSurface when the walk does not leave the surface by then.
  int side(const Eigen::RowVector3d& p, const Eigen::RowVector3d& d) const {
    const int steps = static_cast<int>(std::ceil(2 * (r_ + h_) / h_));
    for (int t = 1; t <= steps; ++t) {
      const Eigen::RowVector3d q = p + (0.5 * t * h_) * d;
      long c[3];
      for (int a = 0; a < 3; ++a) {
        c[a] = static_cast<long>(std::floor((q(a) - lo_(a)) / h_));
        if (c[a] < 0 || c[a] >= dim_[a]) return kOutside;
      }
      const unsigned char v = cells_[index(c[0], c[1], c[2])];
      if (v != kSurface) return v;
    }
    return kSurface;
  }

  double h_ = 0, r_ = 0;
  Eigen::RowVector3d lo_ = Eigen::RowVector3d::Zero();
  long dim_[3] = {0, 0, 0};
  std::vector<unsigned char> cells_;
};

// A step between two neighbours crosses between sheets of surface when both normals are within about 37
// degrees of parallel as lines (|cos| > 0.8) and the step is within about 37 degrees of each normal's line.
constexpr double kCrossParallel = 0.8, kCrossAlong = 0.8;
// What a point's outside vote weighs against a tree edge (whose weight is its trust, at least kMinTrust).
constexpr float kVoteCost = 0.05f, kMinTrust = 0.02f;

// Orients N (unit or zero rows; zero = no normal) consistently over the symmetric k-NN graph and
// outward per connected component. nbr holds k neighbours per point (itself possibly among them).
void orient(const Vertices& P, Vertices& N, const std::vector<int>& nbr, int k, const OutsideGrid& grid) {
  const std::size_t n = static_cast<std::size_t>(P.rows());
  // Symmetric adjacency (CSR).
  std::vector<std::size_t> start(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (int a = 0; a < k; ++a) {
      const int j = nbr[i * static_cast<std::size_t>(k) + static_cast<std::size_t>(a)];
      if (j < 0 || static_cast<std::size_t>(j) == i) continue;
      ++start[i + 1];
      ++start[static_cast<std::size_t>(j) + 1];
    }
  for (std::size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  std::vector<int> adj(start[n]);
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      for (int a = 0; a < k; ++a) {
        const int j = nbr[i * static_cast<std::size_t>(k) + static_cast<std::size_t>(a)];
        if (j < 0 || static_cast<std::size_t>(j) == i) continue;
        adj[fill[i]++] = j;
        adj[fill[static_cast<std::size_t>(j)]++] = static_cast<int>(i);
      }
  }
  auto valid = [&](std::size_t i) { return N.row(static_cast<Eigen::Index>(i)).squaredNorm() > 0.5; };
  // Hoppe's weight (normals near parallel, either way, join first), plus four times the square of how far
  // the step between the two points leaves their tangent planes (the mean sine of its angle out of them):
  // across a thin wall the normals are opposite, parallel as lines, and the step runs along them; along
  // one surface it stays in it.
  auto weight = [&](std::size_t i, std::size_t j) -> float {
    if (!valid(i) || !valid(j)) return 2.0f;
    const Eigen::RowVector3d ni = N.row(static_cast<Eigen::Index>(i)), nj = N.row(static_cast<Eigen::Index>(j));
    const Eigen::RowVector3d d = P.row(static_cast<Eigen::Index>(j)) - P.row(static_cast<Eigen::Index>(i));
    const double len = d.norm();
    const double off = len > 0 ? 0.5 * (std::abs(d.dot(ni)) + std::abs(d.dot(nj))) / len : 0;
    return static_cast<float>(1.0 - std::abs(ni.dot(nj)) + 4 * off * off);
  };

  // Whether the step from i to j crosses from one sheet of surface to the next (a wall, a gap, a body
  // beside another) rather than running along one: both normals near parallel as lines and the step along
  // them. Along a line, the surfaces it crosses alternate in which way they face it (out of a solid, into
  // the next), so such neighbours face opposite ways; along one sheet they face the same way.
  auto crosses = [&](std::size_t i, std::size_t j) {
    const Eigen::RowVector3d ni = N.row(static_cast<Eigen::Index>(i)), nj = N.row(static_cast<Eigen::Index>(j));
    const Eigen::RowVector3d d = P.row(static_cast<Eigen::Index>(j)) - P.row(static_cast<Eigen::Index>(i));
    const double len = d.norm();
    return len > 0 && std::abs(ni.dot(nj)) > kCrossParallel && std::abs(d.dot(ni)) > kCrossAlong * len &&
           std::abs(d.dot(nj)) > kCrossAlong * len;
  };

  std::vector<int> comp(n, -1);
  std::vector<char> done(n, 0);
  std::vector<float> key(n, std::numeric_limits<float>::infinity());
  std::vector<int> parent(n, -1);
  std::vector<std::size_t> members, seq;
  std::vector<float> keep_cost(n, 0), flip_cost(n, 0);
  std::vector<char> flip(n, 0);
  for (std::size_t s0 = 0; s0 < n; ++s0) {
    if (comp[s0] >= 0) continue;
    // The connected component of s0, its centroid.
    members.clear();
    members.push_back(s0);
    comp[s0] = static_cast<int>(s0);
    for (std::size_t q = 0; q < members.size(); ++q)
      for (std::size_t e = start[members[q]]; e < start[members[q] + 1]; ++e) {
        const std::size_t j = static_cast<std::size_t>(adj[e]);
        if (comp[j] < 0) {
          comp[j] = static_cast<int>(s0);
          members.push_back(j);
        }
      }
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (std::size_t i : members) c += P.row(static_cast<Eigen::Index>(i));
    c /= static_cast<double>(members.size());
    // Seed: the point farthest from the centroid that has a normal.
    std::size_t seed = members.front();
    double far = -1;
    for (std::size_t i : members) {
      const double d = (P.row(static_cast<Eigen::Index>(i)) - c).squaredNorm();
      if (valid(i) && d > far) far = d, seed = i;
    }
    if (far < 0) {  // no normal anywhere in the component: point away from its centroid
      for (std::size_t i : members) {
        Eigen::RowVector3d d = P.row(static_cast<Eigen::Index>(i)) - c;
        N.row(static_cast<Eigen::Index>(i)) = d.norm() > 0 ? Eigen::RowVector3d(d.normalized()) : Eigen::RowVector3d(0, 0, 1);
      }
      continue;
    }
    // Prim's minimum spanning tree from the seed; each point takes its tree parent's side.
    using Item = std::pair<float, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
    key[seed] = 0;
    heap.push({0.0f, static_cast<int>(seed)});
    seq.clear();
    while (!heap.empty()) {
      const auto [w, vi] = heap.top();
      heap.pop();
      const std::size_t v = static_cast<std::size_t>(vi);
      if (done[v] || w > key[v]) continue;
      done[v] = 1;
      seq.push_back(v);
      if (parent[v] >= 0) {
        const Eigen::Index u = parent[v];
        const Eigen::Index r = static_cast<Eigen::Index>(v);
        if (!valid(v)) N.row(r) = N.row(u);
        else if ((N.row(u).dot(N.row(r)) < 0) != crosses(static_cast<std::size_t>(u), v)) N.row(r) = -N.row(r);
      }
      for (std::size_t e = start[v]; e < start[v + 1]; ++e) {
        const std::size_t j = static_cast<std::size_t>(adj[e]);
        if (done[j]) continue;
        const float wj = weight(v, j);
        if (wj < key[j]) {
          key[j] = wj;
          parent[j] = static_cast<int>(v);
          heap.push({wj, static_cast<int>(j)});
        }
      }
    }
    // The side: the points farthest from the centroid (the farthest 1 %, at least one) point away from it
    // on balance. There the surface faces away from the inside whatever the shape (cavities included).
    std::vector<std::pair<double, std::size_t>> by_distance;
    by_distance.reserve(members.size());
    for (std::size_t i : members) by_distance.emplace_back((P.row(static_cast<Eigen::Index>(i)) - c).squaredNorm(), i);
    const std::size_t m = std::max<std::size_t>(1, members.size() / 100);
    std::nth_element(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(m - 1), by_distance.end(),
                     [](const auto& a, const auto& b) { return a.first > b.first; });
    double vote = 0;
    for (std::size_t t = 0; t < m; ++t) {
      const Eigen::Index i = static_cast<Eigen::Index>(by_distance[t].second);
      const Eigen::RowVector3d d = P.row(i) - c;
      if (d.norm() > 0) vote += d.normalized().dot(N.row(i));
    }
    if (vote < 0)
      for (std::size_t i : members) N.row(static_cast<Eigen::Index>(i)) = -N.row(static_cast<Eigen::Index>(i));

    // Then the outside's votes, against the tree: each point may take the side the grid gives it (cost
    // kVoteCost where it does not) or keep its tree parent's (cost: how much the tree edge is to be trusted,
    // 1 - its weight, where it does not). The least total cost over the tree is exact by dynamic
    // programming, children before parents. A body that the tree entered on the wrong side (through the
    // face it shares with another, or where bodies pass through one another) turns over when enough of its
    // points see the outside; lone votes against their neighbours do not.
    auto trust = [&](std::size_t v) { return valid(v) ? std::max(kMinTrust, 1.0f - key[v]) : 1.0f; };
    bool any = false;
    for (std::size_t v : seq) {
      const int g = valid(v) ? grid.vote(P.row(static_cast<Eigen::Index>(v)), N.row(static_cast<Eigen::Index>(v))) : 0;
      keep_cost[v] = g < 0 ? kVoteCost : 0.0f;
      flip_cost[v] = g > 0 ? kVoteCost : 0.0f;
      any = any || g != 0;
    }
    if (!any) continue;
    for (std::size_t t = seq.size(); t-- > 1;) {
      const std::size_t v = seq[t], u = static_cast<std::size_t>(parent[v]);
      const float r = trust(v);
      keep_cost[u] += std::min(keep_cost[v], flip_cost[v] + r);
      flip_cost[u] += std::min(flip_cost[v], keep_cost[v] + r);
    }
    for (std::size_t t = 0; t < seq.size(); ++t) {
      const std::size_t v = seq[t];
      if (t == 0) {
        flip[v] = flip_cost[v] < keep_cost[v];
      } else {
        const float r = trust(v);
        flip[v] = flip[static_cast<std::size_t>(parent[v])] ? flip_cost[v] <= keep_cost[v] + r : keep_cost[v] > flip_cost[v] + r;
      }
      if (flip[v]) N.row(static_cast<Eigen::Index>(v)) = -N.row(static_cast<Eigen::Index>(v));
    }
  }
}

}  // namespace

void estimate_normals(CloudPart& part, int k) {
  if (k < 3) throw UsageError("normal estimation needs at least 3 neighbours, not " + std::to_string(k));
  const Eigen::Index n = part.P.rows();
  if (n < kMinCloudPoints)
    throw InputError(where(part) + ": only " + std::to_string(n) + " points (a cloud part needs at least " + std::to_string(kMinCloudPoints) + ")");
  k = static_cast<int>(std::min<Eigen::Index>(k, n));
  // Everything runs on the points in spatial order; the normals are put back in the part's order at the end.
  const std::vector<Eigen::Index> order = spatial_order(part.P);
  const Vertices P = rows_in(part.P, order);
  const Cloud cloud = to_pcl(P);
  std::vector<float> d2;
  const std::vector<int> nbr = all_knn(cloud, k, &d2);
  // Each point's normal: the least-squares plane of its neighbours (a zero row where they give none).
  Vertices N(n, 3);
  parallel_points(static_cast<std::size_t>(n), [&](std::size_t i) {
    thread_local pcl::Indices idx;
    idx.clear();
    for (int a = 0; a < k; ++a)
      if (const int j = nbr[i * static_cast<std::size_t>(k) + static_cast<std::size_t>(a)]; j >= 0) idx.push_back(j);
    Eigen::Vector4f plane;
    float curvature = 0;
    const Eigen::Index r = static_cast<Eigen::Index>(i);
    if (pcl::computePointNormal(cloud, idx, plane, curvature)) {
      const Eigen::RowVector3d v(plane[0], plane[1], plane[2]);
      const double len = v.norm();
      if (std::isfinite(len) && len > 1e-12) {
        N.row(r) = v / len;
        return;
      }
    }
    N.row(r).setZero();
  });
  // The outside grid's cell: the median distance to the k-th nearest neighbour, about twice the typical
  // gap between samples.
  std::vector<float> reach;
  reach.reserve(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    float far = 0;
    for (int a = 0; a < k; ++a)
      if (const float v = d2[static_cast<std::size_t>(i) * static_cast<std::size_t>(k) + static_cast<std::size_t>(a)]; std::isfinite(v)) far = std::max(far, v);
    reach.push_back(std::sqrt(far));
  }
  std::nth_element(reach.begin(), reach.begin() + static_cast<std::ptrdiff_t>(reach.size() / 2), reach.end());
  const OutsideGrid grid(P, static_cast<double>(reach[reach.size() / 2]));
  orient(P, N, nbr, k, grid);
  part.N.resize(n, 3);
  for (std::size_t i = 0; i < order.size(); ++i) part.N.row(order[i]) = N.row(static_cast<Eigen::Index>(i));
  part.normals_from_file = false;
}

double point_spacing(const CloudAssembly& c) {
  std::vector<float> d;
  for (const auto& p : c.parts) {
    const std::size_t n = static_cast<std::size_t>(p.P.rows());
    if (n < 2) continue;
    std::vector<float> d2;
    const std::vector<int> nbr = all_knn(to_pcl(rows_in(p.P, spatial_order(p.P))), 2, &d2);
    for (std::size_t i = 0; i < n; ++i) {
      // The nearest other point (a duplicate of this one may come first, at distance 0).
      float best = std::numeric_limits<float>::infinity();
      for (std::size_t a = 0; a < 2; ++a)
        if (nbr[2 * i + a] >= 0 && static_cast<std::size_t>(nbr[2 * i + a]) != i) best = std::min(best, d2[2 * i + a]);
      d.push_back(std::sqrt(best));
    }
  }
  if (d.empty()) return 0;
  auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  return static_cast<double>(*mid);
}

}  // namespace kx::cloud
