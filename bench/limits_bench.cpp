// kx_bench_limits: joint limits swept by kinex against the generator's analytic limits, and against a fixed
// 0.4-degree grid (the step exporters that sweep use) on the same turn joints.
//
//   kx_bench_limits [--seeds N] [--kinds LIST] [--workdir DIR]
//
// For each kind and seeds 1..N: the mechanism is generated in a random pose and written as binary STL, read
// back as `kinex extract` reads it, and extracted twice on the CPU backend (with limits and without: the
// difference is the sweeps' cost). Each swept limit is compared with the truth's (a reversed axis swaps
// and negates the sides). The grid peer turns the child from the pose as given in 0.4-degree steps, each
// way, until the collision rule blocks it (penetration deeper than the tolerance), and reports the last
// free grid angle; its error and its queries are counted on the same joints.
#include "args.h"
#include "kx/fit/extract.h"
#include "kx/gpu/geometry.h"
#include "kx/fit/geometry.h"
#include "kx/mesh/io.h"
#include "kx/model/model.h"
#include "kx/synth/synth.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct Row {
  std::string kind;
  int joints = 0, limits = 0;
  double worst = 0;  // degrees for turns, mm for slides
  bool turn = false;
  long queries = 0, max_queries = 0;
  double seconds = 0;
  int grid_limits = 0;
  double grid_worst = 0;
  long grid_queries = 0;
};

std::optional<double> side(const std::optional<kx::Limits>& l, bool upper) {
  if (!l) return std::nullopt;
  return upper ? l->upper : l->lower;
}

double secs_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  int seeds = 20;
  std::vector<std::string> kinds{"lever", "hinge", "cylindrical", "dshaft", "channel"};
  fs::path work = fs::temp_directory_path() / "kx_bench_limits";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seeds" && i + 1 < argc) seeds = std::atoi(argv[++i]);
    else if (a == "--workdir" && i + 1 < argc) work = argv[++i];
    else if (a == "--kinds" && i + 1 < argc) kinds = kx::bench::comma_list(argv[++i]);
    else {
      std::fprintf(stderr, "usage: kx_bench_limits [--seeds N] [--kinds LIST] [--workdir DIR]\n");
      return 2;
    }
  }
  fs::create_directories(work);
  std::vector<Row> rows;
  const double kDeg = 180 / std::numbers::pi;
  for (const std::string& kind : kinds) {
    Row row;
    row.kind = kind;
    for (int seed = 1; seed <= seeds; ++seed) {
      kx::synth::Options o;
      o.seed = static_cast<std::uint64_t>(seed);
      const kx::synth::Scene s = kx::synth::make(kind, o);
      const fs::path dir = work / (kind + "-" + std::to_string(seed));
      fs::remove_all(dir);
      kx::synth::write_scene(s, dir.string());
      const kx::Assembly a = kx::read_assembly(dir.string(), {});
      kx::fit::ExtractOptions opt;
      auto t0 = std::chrono::steady_clock::now();
      const kx::fit::ExtractResult r = kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
      const double with = secs_since(t0);
      opt.limits = false;
      t0 = std::chrono::steady_clock::now();
      kx::gpu::extract(a, opt, kx::gpu::Backend::Cpu);
      row.seconds += with - secs_since(t0);
      std::map<std::string, int> queries;  // of the sweeps that ended at a limit, by joint and side
      for (const auto& sw : r.sweeps)
        if (sw.limited) {
          row.queries += sw.queries;
          row.max_queries = std::max<long>(row.max_queries, sw.queries);
        }
      for (const kx::ModelJoint& tj : s.truth.joints) {
        const kx::ModelJoint* j = nullptr;
        for (const auto& x : r.model.joints)
          if (x.parent == tj.parent && x.child == tj.child) j = &x;
        if (!j) {
          std::fprintf(stderr, "%s seed %d: joint %s not found\n", kind.c_str(), seed, tj.name.c_str());
          continue;
        }
        ++row.joints;
        const bool reversed = j->direction.dot(tj.direction) < 0;
        for (const bool turn : {false, true}) {
          const std::optional<kx::Limits>& want = turn ? tj.turn_limits : tj.limits;
          const std::optional<kx::Limits>& got = turn ? j->turn_limits : j->limits;
          const bool is_turn = turn || tj.type == kx::JointType::Revolute;
          if (!want) continue;
          for (const bool upper : {false, true}) {
            std::optional<double> w = side(want, reversed ? !upper : upper);
            if (w && reversed) w = -*w;
            const std::optional<double> g = side(got, upper);
            if (!w) continue;
            row.turn |= is_turn;
            ++row.limits;
            const double e = g ? std::abs(*g - *w) * (is_turn ? kDeg : 1.0) : INFINITY;
            if (!g) std::fprintf(stderr, "%s seed %d: %s %s limit missing\n", kind.c_str(), seed, j->name.c_str(), upper ? "upper" : "lower");
            row.worst = std::max(row.worst, e);
          }
        }
        // The grid peer on turn limits (revolute joints): 0.4-degree steps from the pose as given.
        if (tj.type != kx::JointType::Revolute || !tj.limits) continue;
        const auto g = kx::gpu::mesh_geometry(a, kx::gpu::Backend::Cpu);
        std::vector<int> moving, obstacles;
        for (int i = 0; i < g->part_count(); ++i) (g->part(i).name == tj.child ? moving : obstacles).push_back(i);
        g->set_reach(a.parts.empty() ? 1.0 : 2 * kx::bounds(a).diagonal());
        const double tol = r.model.tolerance, step = 0.4 / kDeg;
        const Eigen::Vector3d d = j->direction.normalized(), p = j->point;
        for (const int sign : {+1, -1}) {
          std::optional<double> w = side(tj.limits, reversed ? sign < 0 : sign > 0);
          if (!w) continue;
          if (reversed) w = -*w;
          double last_free = 0;
          for (int k = 1; k * step < 2 * std::numbers::pi; ++k) {
            const Eigen::Matrix3d R = Eigen::AngleAxisd(sign * k * step, d).toRotationMatrix();
            ++row.grid_queries;
            double inc = 0;
            for (int m : moving) inc = std::max(inc, g->penetration_increase(m, R, p - R * p, obstacles, tol));
            if (inc > tol) break;
            last_free = k * step;
          }
          ++row.grid_limits;
          row.grid_worst = std::max(row.grid_worst, std::abs(sign * last_free - *w) * kDeg);
        }
      }
      std::fprintf(stderr, "%s seed %d: %zu sweeps, %.3f s\n", kind.c_str(), seed, r.sweeps.size(), with);
    }
    rows.push_back(row);
  }
  std::printf("| kind | joints | limits | worst limit error | queries per limit (mean) | (max) | time per limit ms | 0.4° grid: worst error | grid queries per limit |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Row& r : rows) {
    const char* unit = r.turn ? "°" : " mm";
    char grid_err[64] = "-", grid_q[64] = "-";
    if (r.grid_limits) {
      std::snprintf(grid_err, sizeof grid_err, "%.3g°", r.grid_worst);
      std::snprintf(grid_q, sizeof grid_q, "%.1f", static_cast<double>(r.grid_queries) / r.grid_limits);
    }
    std::printf("| %s | %d | %d | %.3g%s | %.1f | %ld | %.1f | %s | %s |\n", r.kind.c_str(), r.joints, r.limits, r.worst, unit,
                r.limits ? static_cast<double>(r.queries) / r.limits : 0.0, r.max_queries, r.limits ? 1000 * r.seconds / r.limits : 0.0,
                grid_err, grid_q);
  }
  return 0;
}
