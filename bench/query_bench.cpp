// kx_bench_query: the time of one collision query of a trial motion on a part pair of about N triangles.
//
//   kx_bench_query [--triangles N] [--kinds LIST] [--seeds S] [--workdir DIR]
//
// For each kind and seeds 1..S: the two-part mechanism is generated in a random pose at the resolution that
// gives it about N triangles (default 100000), written as binary STL and read back as `kinex extract` reads
// it, and its geometry built on the CPU (the penetration queries run there whatever the contact backend).
// The trial motions are the extractor's: the child slid both ways along the joint's axis and two directions
// across it by the trial step (four tolerances), and turned both ways about the same three directions
// through the axis point by the angle that moves its farthest point that far, at the trial motions' reach.
// Each motion is asked what a trial asks (fit/src/read.cpp, Extractor::probe): whether it goes deeper than
// the tolerance, and where it does, the depth (a search that stops at the first sample past the
// tolerance); that pair is one trial query. Apart from it, the largest increase with no stop (a limit's
// touching pose, every trial's depth under `kinex explain`), on a second geometry of the same parts. The
// first query builds the pair's baselines and is reported on its own; then the 12 motions: median and
// largest, milliseconds a query.
#include "args.h"
#include "kx/fit/extract.h"
#include "kx/fit/geometry.h"
#include "kx/gpu/geometry.h"
#include "kx/mesh/io.h"
#include "kx/synth/synth.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return 1000 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

long triangles(const kx::Assembly& a) {
  long n = 0;
  for (const auto& p : a.parts) n += static_cast<long>(p.F.rows());
  return n;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  long target = 100000;
  int seeds = 3;
  std::vector<std::string> kinds{"revolute", "cylindrical", "dshaft", "channel"};
  fs::path work = fs::temp_directory_path() / "kx_bench_query";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--triangles" && i + 1 < argc) target = std::atol(argv[++i]);
    else if (a == "--seeds" && i + 1 < argc) seeds = std::atoi(argv[++i]);
    else if (a == "--workdir" && i + 1 < argc) work = argv[++i];
    else if (a == "--kinds" && i + 1 < argc) kinds = kx::bench::comma_list(argv[++i]);
    else {
      std::fprintf(stderr, "usage: kx_bench_query [--triangles N] [--kinds LIST] [--seeds S] [--workdir DIR]\n");
      return 2;
    }
  }
  if (target < 1000 || seeds < 1) {
    std::fprintf(stderr, "kx_bench_query: --triangles must be at least 1000 and --seeds at least 1\n");
    return 2;
  }
  fs::create_directories(work);
  const double step_tolerances = kx::fit::ExtractOptions{}.step_tolerances;
  std::printf("| kind | seed | triangles | first query ms (baselines built) | blocked trials | trial query: median ms | max ms | largest increase: median ms | max ms |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  std::vector<double> all;
  for (const std::string& kind : kinds)
    for (int seed = 1; seed <= seeds; ++seed) {
      kx::synth::Options o;
      o.seed = static_cast<std::uint64_t>(seed);
      // Triangles grow about as the square of the resolution: two rounds find the one for the target.
      for (int round = 0; round < 2; ++round) {
        const long n = triangles(kx::synth::make(kind, o).assembly);
        o.resolution = std::clamp(o.resolution * std::sqrt(static_cast<double>(target) / static_cast<double>(std::max(n, 1L))), 1e-4, 100.0);
      }
      const kx::synth::Scene s = kx::synth::make(kind, o);
      if (s.truth.joints.empty()) {
        std::fprintf(stderr, "%s: no joint in the truth\n", kind.c_str());
        return 1;
      }
      const fs::path dir = work / (kind + "-" + std::to_string(seed));
      fs::remove_all(dir);
      kx::synth::write_scene(s, dir.string());
      const kx::Assembly a = kx::read_assembly(dir.string(), {});
      const auto g = kx::gpu::mesh_geometry(a, kx::gpu::Backend::Cpu);
      const kx::ModelJoint& j = s.truth.joints.front();
      int child = -1, parent = -1;
      for (int i = 0; i < g->part_count(); ++i) {
        if (g->part(i).name == j.child) child = i;
        if (g->part(i).name == j.parent) parent = i;
      }
      if (child < 0 || parent < 0) {
        std::fprintf(stderr, "%s seed %d: the joint's parts are not in the assembly\n", kind.c_str(), seed);
        return 1;
      }
      const double tol = g->default_tolerance(), step = step_tolerances * tol;
      g->set_reach(4 * step);
      const Eigen::Vector3d d = j.direction.normalized(), p = j.point, u = d.unitOrthogonal(), v = d.cross(u);
      const kx::Part& cp = a.parts[static_cast<std::size_t>(child)];
      double rmax = 0;
      for (Eigen::Index r = 0; r < cp.V.rows(); ++r) {
        const Eigen::Vector3d x = cp.V.row(r).transpose() - p;
        rmax = std::max(rmax, x.norm());  // farthest from the point: bounds every turn about it
      }
      struct Motion {
        Eigen::Matrix3d R;
        Eigen::Vector3d t;
      };
      std::vector<Motion> motions;
      for (const Eigen::Vector3d& dir3 : {d, u, v})
        for (const int sign : {+1, -1}) {
          motions.push_back({Eigen::Matrix3d::Identity(), sign * step * dir3});
          const Eigen::Matrix3d R = Eigen::AngleAxisd(sign * step / std::max(rmax, step), dir3).toRotationMatrix();
          motions.push_back({R, p - R * p});
        }
      const std::vector<int> against{parent};
      auto t0 = std::chrono::steady_clock::now();
      g->penetration_increase(child, motions.front().R, motions.front().t, against);
      const double first = ms_since(t0);
      // The largest increase on a geometry of its own: what one query leaves of its samples' bounds makes
      // the next one at the same pose cheaper.
      const auto g2 = kx::gpu::mesh_geometry(a, kx::gpu::Backend::Cpu);
      g2->set_reach(4 * step);
      g2->penetration_increase(child, motions.front().R, motions.front().t, against);
      std::vector<double> trial, largest;
      int blocked = 0;
      for (const Motion& m : motions) {
        t0 = std::chrono::steady_clock::now();
        if (g->penetrates(child, m.R, m.t, against, tol)) {
          g->penetration_increase(child, m.R, m.t, against, tol);
          ++blocked;
        }
        trial.push_back(ms_since(t0));
        t0 = std::chrono::steady_clock::now();
        g2->penetration_increase(child, m.R, m.t, against);
        largest.push_back(ms_since(t0));
      }
      all.insert(all.end(), trial.begin(), trial.end());
      std::printf("| %s | %d | %ld | %.1f | %d of %zu | %.3f | %.3f | %.2f | %.2f |\n", kind.c_str(), seed, triangles(a), first, blocked, motions.size(),
                  median(trial), *std::max_element(trial.begin(), trial.end()), median(largest), *std::max_element(largest.begin(), largest.end()));
      std::fflush(stdout);
    }
  const double worst = all.empty() ? 0 : *std::max_element(all.begin(), all.end());
  std::printf("\ntrial queries after the first: %zu, median %.3f ms, largest %.3f ms; target at most 1 ms a query: %s\n", all.size(), median(all),
              worst, worst <= 1.0 ? "met" : "NOT met");
  return 0;
}
