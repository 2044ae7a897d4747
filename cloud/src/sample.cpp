// Clouds sampled from meshes, and writing clouds as binary PCD.
#include "kx/cloud/cloud.h"

#include "kx/core/files.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numbers>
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
  CloudAssembly c;
  c.source = a.source;
  c.units = a.units;
  c.warnings = a.warnings;
  c.parts.reserve(a.parts.size());
  for (std::size_t pi = 0; pi < a.parts.size(); ++pi) {
    const Part& p = a.parts[pi];
    const Eigen::Index nf = p.F.rows();
    for (Eigen::Index f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        if (p.F(f, k) < 0 || p.F(f, k) >= p.V.rows())
          throw InputError(where(p) + ": face " + std::to_string(f) + " refers to vertex " + std::to_string(p.F(f, k)) + ", but there are only " +
                           std::to_string(p.V.rows()) + " vertices");
    // Cumulative triangle areas, and each triangle's unit normal.
    std::vector<double> cdf(static_cast<std::size_t>(nf));
    Vertices fn(nf, 3);
    double total = 0;
    for (Eigen::Index f = 0; f < nf; ++f) {
      const Eigen::Vector3d x = p.V.row(p.F(f, 0)).transpose(), y = p.V.row(p.F(f, 1)).transpose(), z = p.V.row(p.F(f, 2)).transpose();
      const Eigen::Vector3d cr = (y - x).cross(z - x);
      const double area = 0.5 * cr.norm();
      fn.row(f) = area > 0 ? Eigen::RowVector3d(cr.normalized().transpose()) : Eigen::RowVector3d::Zero();
      total += std::isfinite(area) ? area : 0;
      cdf[static_cast<std::size_t>(f)] = total;
    }
    if (!(total > 0)) throw InputError(where(p) + ": no triangle area to sample points from");

    CloudPart out;
    out.name = p.name;
    out.source = p.source;
    out.P.resize(opt.points, 3);
    out.N.resize(opt.points, 3);
    Rng rng(splitmix64(opt.seed ^ splitmix64(pi + 1)));
    for (long i = 0; i < opt.points; ++i) {
      const double u = rng.u01() * total;
      Eigen::Index f = static_cast<Eigen::Index>(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
      f = std::min(f, nf - 1);
      const double r1 = std::sqrt(rng.u01()), r2 = rng.u01();
      const Eigen::RowVector3d x = p.V.row(p.F(f, 0)), y = p.V.row(p.F(f, 1)), z = p.V.row(p.F(f, 2));
      Eigen::RowVector3d q = (1 - r1) * x + r1 * (1 - r2) * y + r1 * r2 * z;
      if (opt.noise > 0) {
        const double gx = rng.normal(), gy = rng.normal(), gz = rng.normal();
        q += opt.noise * Eigen::RowVector3d(gx, gy, gz);
      }
      out.P.row(i) = q;
      out.N.row(i) = fn.row(f);
    }
    c.parts.push_back(std::move(out));
  }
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
