// The registry of input sources: point clouds first (a PLY without faces is a cloud), meshes last.
// A new kind of input is a source here: how it recognises a path and how it opens it as a geometry.
#include "kx/input/input.h"

#include "kx/cloud/cloud.h"
#include "kx/cloud/geometry.h"
#include "kx/core/reading.h"
#include "kx/gpu/geometry.h"
#include "kx/mesh/io.h"

#include <chrono>
#include <cstdio>

namespace kx::input {
namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

bool any_path(const std::string&) { return true; }

bool mesh_assembly_file(const std::string& path) { return mesh_format(path) != nullptr; }

Opened open_meshes(const std::string& path, const Options& opt) {
  Opened o;
  o.source = "meshes";
  const gpu::BackendWarmup warmup(opt.backend);  // the backend starts while the files are read; waited for on every way out
  const auto t0 = std::chrono::steady_clock::now();
  auto a = std::make_shared<Assembly>(read_assembly(path, {opt.units, opt.tolerance}));  // STEP: tessellated at the tolerance
  o.phases.emplace_back("read", since(t0));
  o.warnings = a->warnings;
  const auto t1 = std::chrono::steady_clock::now();
  o.geometry = gpu::mesh_geometry(*a, opt.backend);
  o.phases.emplace_back("trees", since(t1));
  o.mesh = std::move(a);
  return o;
}

bool cloud_file(const std::string& path) { return lower_ext(path) == ".pcd"; }

Opened open_clouds(const std::string& path, const Options& opt) {
  if (opt.meshes) throw UsageError(path + ": point clouds carry no meshes for the links of a URDF, MJCF, SDF or HTML page; write json");
  Opened o;
  o.source = "point clouds";
  const auto t0 = std::chrono::steady_clock::now();
  auto c = std::make_shared<cloud::CloudAssembly>(cloud::read_cloud_assembly(path));
  c->units = opt.units.empty() ? "mm" : opt.units;
  o.warnings = c->warnings;
  cloud::CloudStats stats;
  o.geometry = cloud::cloud_geometry(*c, &stats);  // its k-d trees and normals count as reading
  o.phases.emplace_back("read", since(t0));
  char line[160];
  std::snprintf(line, sizeof line, "%zu clouds; point spacing %.4g %s, noise %.3g %s", c->parts.size(), stats.spacing,
                c->units.c_str(), stats.noise, c->units.c_str());
  o.summary = line;
  o.data = std::move(c);
  return o;
}

}  // namespace

const std::vector<Source>& sources() {
  static const std::vector<Source> all{
      {"point clouds", "per-part point clouds: PCD files, PLY files without faces, or a folder of them", &cloud::is_cloud_input,
       &cloud_file, &open_clouds},
      {"meshes", "a folder of part meshes (" + mesh_extensions(true) + "), one of them, or a STEP file", &any_path,
       &mesh_assembly_file, &open_meshes},
  };
  return all;
}

const Source& source_of(const std::string& path) {
  for (const Source& s : sources())
    if (s.accepts(path)) return s;
  return sources().back();
}

Opened open(const std::string& path, const Options& opt) { return source_of(path).open(path, opt); }

bool is_assembly_file(const std::string& path) {
  for (const Source& s : sources())
    if (s.assembly_file(path)) return true;
  return false;
}

}  // namespace kx::input
