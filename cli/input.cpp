#include "input.h"

#include "kx/cloud/cloud.h"
#include "kx/cloud/geometry.h"
#include "kx/gpu/contacts.h"
#include "kx/mesh/io.h"

#include <chrono>
#include <cstdio>
#include <iostream>

namespace kx::cli {

Extracted extract_input(const std::string& input, const std::string& units, const fit::ExtractOptions& opt, bool meshes) {
  Extracted x;
  if (cloud::is_cloud_input(input)) {
    if (meshes) throw UsageError(input + ": point clouds carry no meshes for the links of a URDF, MJCF, SDF or HTML page; write json");
    x.cloud = true;
    const auto t0 = std::chrono::steady_clock::now();
    cloud::CloudAssembly c = cloud::read_cloud_assembly(input);
    c.units = units.empty() ? "mm" : units;
    for (const auto& w : c.warnings) std::cerr << "warning: " << w << "\n";
    cloud::CloudStats stats;
    const auto g = cloud::cloud_geometry(c, &stats);  // its k-d trees and normals count as reading
    x.read_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "%zu clouds; point spacing %.4g %s, noise %.3g %s\n", c.parts.size(), stats.spacing, c.units.c_str(), stats.noise,
                 c.units.c_str());
    x.result = fit::extract(*g, opt);
  } else {
    const gpu::BackendWarmup warmup(opt.backend);  // waits for the set-up on every way out, errors included
    const auto t0 = std::chrono::steady_clock::now();
    x.mesh = read_assembly(input, {units, opt.tolerance});  // a STEP file is tessellated at the tolerance
    x.read_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (const auto& w : x.mesh.warnings) std::cerr << "warning: " << w << "\n";
    x.result = fit::extract(x.mesh, opt);
  }
  for (const auto& w : x.result.warnings) std::cerr << "warning: " << w << "\n";
  return x;
}

std::string phase_times(const Extracted& x, double write_seconds) {
  std::vector<std::pair<std::string, double>> all{{"read", x.read_seconds}};
  all.insert(all.end(), x.result.phases.begin(), x.result.phases.end());
  all.emplace_back("write", write_seconds);
  std::string s;
  char buf[64];
  for (const auto& [name, secs] : all) {
    std::snprintf(buf, sizeof buf, "%.3g", secs);
    s += (s.empty() ? "" : ", ") + name + " " + buf;
  }
  return s;
}

}  // namespace kx::cli
