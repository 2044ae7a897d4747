// kx_bench_normals: how often estimated normals point the wrong way, against the sampler's.
//
//   kx_bench_normals [--points P] [--k K] [--seed S] [--units U] [DIR:SIGMA ...]
//
// Each mesh assembly DIR is sampled (kx::cloud::sample: P points a part, default 50000, Gaussian noise of
// sigma SIGMA per coordinate in the model's units, seed S), and every part's normals are estimated again
// from its points alone (kx::cloud::estimate_normals, k neighbours, default 16), as for a scan without
// normals. A point's estimated normal is flipped where it points against the sampled triangle's own
// (dot product below 0); of the points whose surface a neighbouring part touches (within 4 SIGMA of one
// of its sampled points, at least the median spacing), the share flipped is printed apart, since
// contacts are what the extraction reads. Without arguments: the mesh assemblies of ../shared/data/real,
// each at 0.5 % of the smallest joint radius its mesh model reads (the README's cloud table). Prints one
// markdown table of parts and one of assemblies.
#include "kx/cloud/cloud.h"
#include "kx/core/assembly.h"
#include "kx/mesh/io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace {

struct Case {
  std::string dir;
  double sigma;
};

// A part's points in a uniform grid of cell r: whether some point lies within r of a position.
class Near {
 public:
  Near(const kx::Vertices& P, double r) : P_(P), r_(r) {
    for (Eigen::Index j = 0; j < P.rows(); ++j) grid_[key(cell(P(j, 0)), cell(P(j, 1)), cell(P(j, 2)))].push_back(j);
  }
  bool operator()(const Eigen::RowVector3d& x) const {
    const long long cx = cell(x(0)), cy = cell(x(1)), cz = cell(x(2));
    for (long long dx = -1; dx <= 1; ++dx)
      for (long long dy = -1; dy <= 1; ++dy)
        for (long long dz = -1; dz <= 1; ++dz) {
          const auto it = grid_.find(key(cx + dx, cy + dy, cz + dz));
          if (it == grid_.end()) continue;
          for (Eigen::Index j : it->second)
            if ((x - P_.row(j)).squaredNorm() <= r_ * r_) return true;
        }
    return false;
  }

 private:
  long long cell(double v) const { return static_cast<long long>(std::floor(v / r_)); }
  static long long key(long long x, long long y, long long z) { return (x * 73856093LL) ^ (y * 19349663LL) ^ (z * 83492791LL); }
  const kx::Vertices& P_;
  double r_;
  std::unordered_map<long long, std::vector<Eigen::Index>> grid_;
};

}  // namespace

int main(int argc, char** argv) try {
  long points = 50000;
  int k = 16;
  std::uint64_t seed = 1;
  std::string units;
  std::vector<Case> cases;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error(a + " needs a value");
      return argv[++i];
    };
    if (a == "--points") points = std::stol(value());
    else if (a == "--k") k = std::stoi(value());
    else if (a == "--seed") seed = std::stoull(value());
    else if (a == "--units") units = value();
    else if (const auto colon = a.rfind(':'); colon != std::string::npos) cases.push_back({a.substr(0, colon), std::stod(a.substr(colon + 1))});
    else throw std::runtime_error("expected DIR:SIGMA, not '" + a + "'");
  }
  if (cases.empty()) {
    const std::string real = std::string(KX_BENCH_SHARED) + "/data/real/";
    cases = {{real + "koch_low_cost_arm/urdf_assembled_zero_pose", 0.0303},
             {real + "interbotix_wx250s/assembled_zero_pose", 4.78e-05},
             {real + "nop_flat_hinge/clearance_0mm", 0.00712},
             {real + "nop_lm8uu_rod_sk8", 0.0200},
             {real + "nop_mgn12_rail_carriage", 0.0275}};
  }
  std::printf("| assembly | part | points | flipped | at contacts | flipped there |\n|---|---|---:|---:|---:|---:|\n");
  std::vector<std::string> totals;
  for (const Case& c : cases) {
    kx::ReadOptions ro;
    ro.units = units;
    const kx::Assembly mesh = kx::read_assembly(c.dir, ro);
    kx::cloud::SampleOptions so;
    so.points = points;
    so.noise = c.sigma;
    so.seed = seed;
    kx::cloud::CloudAssembly cloud = kx::cloud::sample(mesh, so);
    const double spacing = kx::cloud::point_spacing(cloud);
    const double reach = std::max(4 * c.sigma, spacing);
    std::vector<kx::Vertices> truth;
    for (auto& p : cloud.parts) {
      truth.push_back(p.N);
      kx::cloud::estimate_normals(p, k);
    }
    const std::filesystem::path dir = std::filesystem::path(c.dir).lexically_normal();
    const std::string name = dir.parent_path().filename() == "real" ? dir.filename().string()
                                                                    : (dir.parent_path().filename() / dir.filename()).string();
    std::vector<Near> near;
    for (const auto& p : cloud.parts) near.emplace_back(p.P, reach);
    long all = 0, all_flip = 0, all_contact = 0, all_contact_flip = 0;
    for (std::size_t i = 0; i < cloud.parts.size(); ++i) {
      const auto& p = cloud.parts[i];
      long flip = 0, at = 0, at_flip = 0;
      for (Eigen::Index r = 0; r < p.P.rows(); ++r) {
        const bool f = p.N.row(r).dot(truth[i].row(r)) < 0;
        flip += f;
        bool contact = false;
        for (std::size_t j = 0; j < cloud.parts.size() && !contact; ++j) contact = j != i && near[j](p.P.row(r));
        if (contact) ++at, at_flip += f;
      }
      std::printf("| %s | %s | %ld | %.2f %% | %ld | %.2f %% |\n", name.c_str(), p.name.c_str(), static_cast<long>(p.P.rows()),
                  100.0 * flip / static_cast<double>(p.P.rows()), at, at ? 100.0 * at_flip / static_cast<double>(at) : 0.0);
      all += p.P.rows(), all_flip += flip, all_contact += at, all_contact_flip += at_flip;
    }
    char line[512];
    std::snprintf(line, sizeof line, "| %s | %g | %zu | %.2f %% | %ld | %.2f %% |", name.c_str(), c.sigma, cloud.parts.size(),
                  100.0 * all_flip / static_cast<double>(all), all_contact, all_contact ? 100.0 * all_contact_flip / static_cast<double>(all_contact) : 0.0);
    totals.push_back(line);
  }
  std::printf("\n| assembly | sigma | parts | flipped | points at contacts | flipped there |\n|---|---:|---:|---:|---:|---:|\n");
  for (const auto& t : totals) std::printf("%s\n", t.c_str());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "kx_bench_normals: %s\n", e.what());
  return 1;
}
