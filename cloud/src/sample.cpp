// Clouds sampled from meshes, and writing clouds as binary PCD.
#include "kx/cloud/cloud.h"

#include "kx/core/files.h"
#include "kx/core/parallel.h"
#include "raycast.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <numbers>
#include <numeric>
#include <random>
#include <set>
#include <unistd.h>

namespace fs = std::filesystem;

namespace kx::cloud {
namespace {

static_assert(std::endian::native == std::endian::little, "binary PCD is written in the host's byte order, little-endian");

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// std::mt19937_64 with its own uniform and normal transforms: the same numbers from every standard library.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : g_(seed) {}
  double u01() { return static_cast<double>(g_() >> 11) * 0x1.0p-53; }  ///< [0, 1)
  double normal() {                                                      ///< Box-Muller, both values used
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    const double r = std::sqrt(-2.0 * std::log(1.0 - u01())), t = 2.0 * std::numbers::pi * u01();
    spare_ = r * std::sin(t);
    have_spare_ = true;
    return r * std::cos(t);
  }

 private:
  std::mt19937_64 g_;
  double spare_ = 0;
  bool have_spare_ = false;
};

Eigen::Vector3d random_unit(Rng& rng) {
  for (;;) {
    const double x = rng.normal(), y = rng.normal(), z = rng.normal();
    const Eigen::Vector3d v(x, y, z);
    if (v.norm() > 1e-12) return v.normalized();
  }
}

std::string where(const Part& p) { return p.source.empty() ? "part '" + p.name + "'" : p.source + " (part '" + p.name + "')"; }

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string pcd_bytes(const CloudPart& part, bool with_normals) {
  const Eigen::Index n = part.P.rows();
  if (with_normals && part.N.rows() != n)
    throw UsageError("part '" + part.name + "': " + std::to_string(part.N.rows()) + " normals for " + std::to_string(n) + " points");
  const std::string header = std::string("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n") +
                             (with_normals ? "FIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\nCOUNT 1 1 1 1 1 1\n"
                                           : "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n") +
                             "WIDTH " + std::to_string(n) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(n) +
                             "\nDATA binary\n";
  const std::size_t per = with_normals ? 6 : 3;
  std::string out(header.size() + static_cast<std::size_t>(n) * per * sizeof(float), '\0');
  std::memcpy(out.data(), header.data(), header.size());
  char* w = out.data() + header.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    float v[6];
    for (int k = 0; k < 3; ++k) v[k] = static_cast<float>(part.P(i, k));
    if (with_normals)
      for (int k = 0; k < 3; ++k) v[3 + k] = static_cast<float>(part.N(i, k));
    std::memcpy(w, v, per * sizeof(float));
    w += per * sizeof(float);
  }
  return out;
}

}  // namespace

CloudAssembly sample(const Assembly& a, const SampleOptions& opt) {
  if (opt.points < 1 || opt.points > 1000000000L)
    throw UsageError("the number of points per part must be from 1 to 1000000000, not " + std::to_string(opt.points));
  if (!std::isfinite(opt.noise) || opt.noise < 0) throw UsageError("the noise sigma must be a finite number >= 0");
  if (opt.views < 0 || opt.views > kMaxViews)
    throw UsageError("the number of scanner views must be from 0 to " + std::to_string(kMaxViews) + ", not " + std::to_string(opt.views));
  if (!(opt.outliers >= 0 && opt.outliers <= 1)) throw UsageError("the outlier fraction must be from 0 to 1");
  CloudAssembly c;
  c.source = a.source;
  c.units = a.units;
  c.warnings = a.warnings;
  for (const Part& p : a.parts) {
    const Eigen::Index nf = p.F.rows();
    for (Eigen::Index f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        if (p.F(f, k) < 0 || p.F(f, k) >= p.V.rows())
          throw InputError(where(p) + ": face " + std::to_string(f) + " refers to vertex " + std::to_string(p.F(f, k)) + ", but there are only " +
                           std::to_string(p.V.rows()) + " vertices");
  }

  // The scanners: directions uniform on the sphere (their own stream, shared by every part), at 1.5
  // bounding-box diagonals from the box's centre, outside every part.
  std::vector<Eigen::Vector3d> scanners;
  std::unique_ptr<TriangleBvh> bvh;
  double margin = 0;
  if (opt.views > 0) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
    for (const Part& p : a.parts)
      for (Eigen::Index i = 0; i < p.V.rows(); ++i) {
        lo = lo.cwiseMin(p.V.row(i).transpose());
        hi = hi.cwiseMax(p.V.row(i).transpose());
      }
    const double diag = (hi - lo).norm();
    if (!(diag > 0) || !std::isfinite(diag)) throw InputError(a.source + ": the assembly has no extent to place scanners around");
    Rng srng(splitmix64(opt.seed ^ 0x7363616e6e657273ull));
    for (int v = 0; v < opt.views; ++v) scanners.push_back(0.5 * (lo + hi) + 1.5 * diag * random_unit(srng));
    bvh = std::make_unique<TriangleBvh>(a);
    margin = 1e-7 * diag;
  }

  std::vector<CloudPart> parts(a.parts.size());
  std::vector<std::string> notes(a.parts.size());
  parallel_for(a.parts.size(), [&](std::size_t pi) {
    const Part& p = a.parts[pi];
    const Eigen::Index nf = p.F.rows();
    // Cumulative triangle areas, and each triangle's unit normal.
    std::vector<double> cdf(static_cast<std::size_t>(nf)), area(static_cast<std::size_t>(nf));
    Vertices fn(nf, 3);
    double total = 0;
    for (Eigen::Index f = 0; f < nf; ++f) {
      const Eigen::Vector3d x = p.V.row(p.F(f, 0)).transpose(), y = p.V.row(p.F(f, 1)).transpose(), z = p.V.row(p.F(f, 2)).transpose();
      const Eigen::Vector3d cr = (y - x).cross(z - x);
      const double ar = 0.5 * cr.norm();
      fn.row(f) = ar > 0 ? Eigen::RowVector3d(cr.normalized().transpose()) : Eigen::RowVector3d::Zero();
      area[static_cast<std::size_t>(f)] = std::isfinite(ar) ? ar : 0;
      total += area[static_cast<std::size_t>(f)];
      cdf[static_cast<std::size_t>(f)] = total;
    }
    if (!(total > 0)) throw InputError(where(p) + ": no triangle area to sample points from");
    auto point_on = [&](Eigen::Index f, Rng& rng) {
      const double r1 = std::sqrt(rng.u01()), r2 = rng.u01();
      const Eigen::RowVector3d x = p.V.row(p.F(f, 0)), y = p.V.row(p.F(f, 1)), z = p.V.row(p.F(f, 2));
      return Eigen::RowVector3d((1 - r1) * x + r1 * (1 - r2) * y + r1 * r2 * z);
    };
    // Noise is drawn right after its point (the order of draws the plain sampling has always had).
    auto noisy = [&](Eigen::RowVector3d q, Rng& rng) {
      if (opt.noise > 0) {
        const double gx = rng.normal(), gy = rng.normal(), gz = rng.normal();
        q += opt.noise * Eigen::RowVector3d(gx, gy, gz);
      }
      return q;
    };
    auto pick = [](const std::vector<double>& cum, double u) {
      const auto i = static_cast<Eigen::Index>(std::upper_bound(cum.begin(), cum.end(), u) - cum.begin());
      return std::min(i, static_cast<Eigen::Index>(cum.size()) - 1);
    };

    CloudPart& out = parts[pi];
    out.name = p.name;
    out.source = p.source;
    Rng rng(splitmix64(opt.seed ^ splitmix64(pi + 1)));
    std::vector<Eigen::RowVector3d> kept;
    std::vector<Eigen::Index> kept_face;
    if (scanners.empty()) {
      for (long i = 0; i < opt.points; ++i) {
        const Eigen::Index f = pick(cdf, rng.u01() * total);
        kept.push_back(noisy(point_on(f, rng), rng));
        kept_face.push_back(f);
      }
    } else {
      // Per view, each triangle's share of a scanner's uniform rays: area times the cosine of incidence
      // over the squared distance, front faces only.
      std::vector<std::vector<double>> view_cdf(scanners.size(), std::vector<double>(static_cast<std::size_t>(nf)));
      std::vector<double> view_total(scanners.size());
      double all = 0;
      for (std::size_t v = 0; v < scanners.size(); ++v) {
        double sum = 0;
        for (Eigen::Index f = 0; f < nf; ++f) {
          const Eigen::Vector3d cen = (p.V.row(p.F(f, 0)) + p.V.row(p.F(f, 1)) + p.V.row(p.F(f, 2))).transpose() / 3;
          const Eigen::Vector3d to = scanners[v] - cen;
          const double d2 = to.squaredNorm(), cosi = fn.row(f).dot(to.transpose()) / std::sqrt(d2);
          if (cosi > 0 && d2 > 0) sum += area[static_cast<std::size_t>(f)] * cosi / d2;
          view_cdf[v][static_cast<std::size_t>(f)] = sum;
        }
        all += sum;
        view_total[v] = all;
      }
      const long max_draws = 20 * opt.points;
      long draws = 0;
      if (all > 0)
        while (static_cast<long>(kept.size()) < opt.points && draws < max_draws) {
          ++draws;
          const auto v = static_cast<std::size_t>(pick(view_total, rng.u01() * all));
          const Eigen::Index f = pick(view_cdf[v], rng.u01() * view_cdf[v].back());
          const Eigen::RowVector3d q = point_on(f, rng);
          if (bvh->blocked(scanners[v], q.transpose(), margin, pi, f)) continue;
          kept.push_back(noisy(q, rng));
          kept_face.push_back(f);
        }
      if (static_cast<long>(kept.size()) < kMinCloudPoints)
        notes[pi] = where(p) + ": " + std::to_string(kept.size()) + " points seen from " + std::to_string(opt.views) +
                    " scanner views (fewer than " + std::to_string(kMinCloudPoints) + "); the part is left out";
      else if (static_cast<long>(kept.size()) < opt.points)
        notes[pi] = where(p) + ": " + std::to_string(kept.size()) + " of " + std::to_string(opt.points) + " points seen from " +
                    std::to_string(opt.views) + " scanner views (" + std::to_string(max_draws) + " drawn)";
    }
    const auto n = static_cast<Eigen::Index>(kept.size());
    out.P.resize(n, 3);
    out.N.resize(n, 3);
    for (Eigen::Index i = 0; i < n; ++i) {
      out.P.row(i) = kept[static_cast<std::size_t>(i)];
      out.N.row(i) = fn.row(kept_face[static_cast<std::size_t>(i)]);
    }
    if (opt.outliers > 0 && n > 0) {
      // A stream of their own: the surface points do not depend on the outlier fraction.
      Rng orng(splitmix64(opt.seed ^ splitmix64(pi + 1) ^ 0x6f75746c69657273ull));
      const double reach = 0.01 * (p.V.colwise().maxCoeff() - p.V.colwise().minCoeff()).norm();
      const auto m = std::min<Eigen::Index>(n, std::llround(opt.outliers * static_cast<double>(n)));
      std::vector<Eigen::Index> idx(static_cast<std::size_t>(n));
      std::iota(idx.begin(), idx.end(), Eigen::Index{0});
      for (Eigen::Index k = 0; k < m; ++k) {  // a partial Fisher-Yates shuffle picks m distinct points
        const auto j = k + std::min<Eigen::Index>(n - k - 1, static_cast<Eigen::Index>(orng.u01() * static_cast<double>(n - k)));
        std::swap(idx[static_cast<std::size_t>(k)], idx[static_cast<std::size_t>(j)]);
        const Eigen::Index i = idx[static_cast<std::size_t>(k)];
        out.P.row(i) += reach * std::cbrt(orng.u01()) * random_unit(orng).transpose();
        out.N.row(i) = random_unit(orng).transpose();
      }
    }
  });
  for (std::size_t pi = 0; pi < parts.size(); ++pi) {
    if (!notes[pi].empty()) c.warnings.push_back(notes[pi]);
    if (parts[pi].P.rows() >= kMinCloudPoints || scanners.empty()) c.parts.push_back(std::move(parts[pi]));
  }
  if (c.parts.empty()) throw InputError(a.source + ": no part is seen from the " + std::to_string(opt.views) + " scanner views");
  return c;
}

void write_pcd(const std::string& path, const CloudPart& part, bool with_normals) {
  write_file_atomic(path, pcd_bytes(part, with_normals));
}

std::vector<std::string> write_cloud_assembly(const CloudAssembly& c, const std::string& dir, bool with_normals) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw InputError(dir + ": cannot create the output folder" + (ec ? " (" + ec.message() + ")" : ""));
  // File names: sanitised, unique case-insensitively (a name used twice gets _2, _3).
  std::set<std::string> taken;
  std::vector<fs::path> final_paths, temp_paths;
  for (const auto& p : c.parts) {
    const std::string base = safe_file_name(p.name);
    std::string name = base;
    for (int k = 2; !taken.insert(lower(name)).second; ++k) name = base + "_" + std::to_string(k);
    final_paths.push_back(fs::path(dir) / (name + ".pcd"));
  }
  // Everything to temporary names first, then renamed: a failure leaves nothing behind.
  std::random_device rd;
  const std::string tag = ".kinex-tmp-" + std::to_string(::getpid()) + "-" + std::to_string(rd()) + "-";
  auto cleanup = [&] {
    for (const auto& t : temp_paths) std::remove(t.c_str());
  };
  for (std::size_t i = 0; i < c.parts.size(); ++i) {
    const fs::path tmp = fs::path(dir) / (tag + final_paths[i].filename().string());
    std::string bytes;
    try {
      bytes = pcd_bytes(c.parts[i], with_normals);
    } catch (...) {
      cleanup();
      throw;
    }
    if (const int err = write_whole_file(tmp.string(), bytes)) {
      cleanup();
      throw_write_error(final_paths[i].string(), "write failed", err);
    }
    temp_paths.push_back(tmp);
  }
  std::vector<std::string> written;
  for (std::size_t i = 0; i < temp_paths.size(); ++i) {
    if (std::rename(temp_paths[i].c_str(), final_paths[i].c_str()) != 0) {
      const int err = errno;
      for (std::size_t j = i; j < temp_paths.size(); ++j) std::remove(temp_paths[j].c_str());
      throw_write_error(final_paths[i].string(), "cannot rename into place", err);
    }
    written.push_back(final_paths[i].string());
  }
  return written;
}

}  // namespace kx::cloud
